"""The public path of :mod:`terramj.physics.soil`."""

from terramj.physics.soil import *  # noqa: F403
