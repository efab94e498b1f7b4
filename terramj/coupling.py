"""The public path of :mod:`terramj.physics.coupling`."""

from terramj.physics.coupling import *  # noqa: F403
