"""The public path of :mod:`terramj.benchmark.conditions`."""

from terramj.benchmark.conditions import *  # noqa: F403
