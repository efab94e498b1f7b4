"""Seeds: the one check every entry point makes of a seed (numpy's RandomState takes
integers in [0, 2**32))."""

from __future__ import annotations

import numpy as np

__all__ = ["SEED_LIMIT", "check_seed"]

SEED_LIMIT = 2**32


def check_seed(value, field: str = "seed") -> int:
    """``value`` as an int if it is an integer in [0, SEED_LIMIT), else ``ValueError`` naming
    ``field``."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, np.integer))
        or not 0 <= value < SEED_LIMIT
    ):
        raise ValueError(f"{field} must be an integer in [0, 2**32), got {value!r}")
    return int(value)
