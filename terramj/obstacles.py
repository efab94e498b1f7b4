"""The public path of :mod:`terramj.world.obstacles`."""

from terramj.world.obstacles import *  # noqa: F403
