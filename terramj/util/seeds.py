"""Seeds: the one check every entry point makes of a seed (numpy's RandomState takes
integers in [0, 2**32)), and the one derivation of a component's seed from a world's."""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["SEED_LIMIT", "check_seed", "derive"]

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


def derive(seed: int, component: str) -> int:
    """The seed (in [0, 2**31)) of ``component`` (e.g. "terrain") of the world seeded by
    ``seed``: a function of the two alone, so every entry point that derives it from the
    same seed builds the same component, independent of the others."""
    state = np.random.SeedSequence([check_seed(seed), zlib.crc32(component.encode())])
    return int(state.generate_state(1)[0] >> 1)
