"""The public path of :mod:`terramj.world.disturbance`."""

from terramj.world.disturbance import *  # noqa: F403
