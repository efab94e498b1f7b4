"""Seeds: the one check every entry point makes of a seed (numpy's RandomState takes
integers in [0, 2**32)), and the one rule for a scenario's terrain seed."""

from __future__ import annotations

import zlib

import numpy as np

__all__ = ["SEED_LIMIT", "check_seed", "terrain_seed"]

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


def terrain_seed(given, world_seed: int) -> int:
    """The seed of a scenario's procedural terrain: the scenario's own seed where it was
    given as an integer (``terramj run --seed N`` builds ``Heightfield.procedural(N)``),
    else (a RandomState, or None) one derived from its world's seed."""
    if given is not None and not isinstance(given, np.random.RandomState):
        return check_seed(given, "random")
    state = np.random.SeedSequence([check_seed(world_seed), zlib.crc32(b"terrain")])
    return int(state.generate_state(1)[0] >> 1)
