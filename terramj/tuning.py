"""The public path of :mod:`terramj.benchmark.tuning`."""

from terramj.benchmark.tuning import *  # noqa: F403
