"""The public path of :mod:`terramj.vehicle.estimation`."""

from terramj.vehicle.estimation import *  # noqa: F403
