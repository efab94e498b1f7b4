"""Chaotic maps for chaos-enhanced APSO (Gandomi, Yun, Yang, Talatahari 2013).

Each map sends x in (0, 1) to the next value in (0, 1). Floating point can drive a chaotic
orbit onto a fixed point or a short cycle (the tent map collapses onto 0 after about 50 exact
doublings, the logistic map can land on 0 or 3/4); :class:`ChaoticSequence` detects a value
that leaves (eps, 1 - eps) or repeats and re-seeds it by an irrational rotation, so the
sequence stays inside (0, 1) and keeps moving.
"""

from __future__ import annotations

import math

import numpy as np

from terramj.util.names import unknown_name

__all__ = ["MAPS", "ChaoticSequence"]


def logistic(x):
    return 4.0 * x * (1.0 - x)


def sinusoidal(x):
    return 2.3 * x * x * np.sin(np.pi * x)


def tent(x):
    return np.where(x < 0.7, x / 0.7, (10.0 / 3.0) * (1.0 - x))


def chebyshev(x):
    # cos(4 acos(y)) on y in [-1, 1], mapped to and from (0, 1)
    y = np.cos(4.0 * np.arccos(np.clip(2.0 * x - 1.0, -1.0, 1.0)))
    return 0.5 * (y + 1.0)


def sine(x):
    return np.sin(np.pi * x)


def circle(x):
    return np.mod(x + 0.2 - (0.5 / (2.0 * np.pi)) * np.sin(2.0 * np.pi * x), 1.0)


def gauss(x):
    # Gauss/mouse map: 1/x mod 1
    return np.mod(1.0 / np.maximum(x, 1e-12), 1.0)


MAPS = {
    "logistic": logistic,
    "sinusoidal": sinusoidal,
    "tent": tent,
    "chebyshev": chebyshev,
    "sine": sine,
    "circle": circle,
    "gauss": gauss,
}

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


class ChaoticSequence:
    """Iterates a chaotic map from ``x0``; ``next()`` returns values in (0, 1)."""

    def __init__(self, name: str = "logistic", x0: float = 0.7, eps: float = 1e-9):
        if name not in MAPS:
            raise ValueError(unknown_name("chaotic map", name, MAPS, "maps"))
        if not 0.0 < x0 < 1.0:
            raise ValueError(f"x0 must be in (0, 1), got {x0!r}")
        self.name, self.map, self.eps = name, MAPS[name], eps
        self.x = float(x0)
        self._history = [self.x]

    def next(self) -> float:
        x = float(self.map(self.x))
        recent = self._history[-8:]
        if not (self.eps < x < 1.0 - self.eps) or any(abs(x - h) < 1e-12 for h in recent):
            x = (self.x + _GOLDEN) % 1.0 or 0.5  # re-seed off the fixed point / short cycle
            x = min(max(x, 2 * self.eps), 1.0 - 2 * self.eps)
        self.x = x
        self._history = recent + [x]
        return x

    def take(self, n: int) -> np.ndarray:
        return np.array([self.next() for _ in range(n)])
