"""Memo: the bounded per-process caches of what a run builds from its configuration alone
(a first plan, a compiled scene, a first schedule), which the runs of a benchmark share."""

from __future__ import annotations

__all__ = ["recall"]


def recall(cache: dict, key, make, size: int):
    """``cache[key]``, made by ``make()`` the first time (the oldest entry dropped to keep at
    most ``size``); ``make()`` every time for a key that cannot be hashed or is None."""
    try:
        hit = None if key is None else cache.get(key)
    except TypeError:
        return make()
    if hit is None:
        hit = make()
        if key is not None:
            if len(cache) >= size:
                cache.pop(next(iter(cache)))
            cache[key] = hit
    return hit
