"""The public path of :mod:`terramj.physics.terrain`."""

from terramj.physics.terrain import *  # noqa: F403
