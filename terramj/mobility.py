"""The public path of :mod:`terramj.vehicle.mobility`."""

from terramj.vehicle.mobility import *  # noqa: F403
