"""The public path of :mod:`terramj.physics.terramechanics`."""

from terramj.physics.terramechanics import *  # noqa: F403
