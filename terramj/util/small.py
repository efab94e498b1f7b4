"""numpy's results on the closed loop's small vectors without its per-call overhead: the
same floating-point operations, so the same bits (a control step calls these dozens of
times on 2- to 6-element arrays, where numpy's wrappers cost more than the arithmetic), and
numpy's choices on floats for compiled kernels that must give numpy's bits."""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["norm", "clip", "maximum", "minimum", "np_maximum", "np_minimum"]


def norm(v) -> float:
    """``float(np.linalg.norm(v))`` of a float array (any shape: the Frobenius norm): numpy
    computes it as sqrt(x . x) of the flattened array too."""
    x = np.ravel(v)
    return math.sqrt(x.dot(x))


def clip(x: np.ndarray, lo, hi) -> np.ndarray:
    """``np.clip(x, lo, hi)`` (lo <= hi) as np.minimum(np.maximum(x, lo), hi), which is what it
    computes, without its argument handling."""
    return np.minimum(np.maximum(x, lo), hi)


def maximum(a, b):
    """``np.maximum`` of two floats as numpy's ufunc chooses: nan if either is nan, the
    larger, and b on a tie (so ``np.maximum(-0.0, 0.0)`` is 0.0 and ``(0.0, -0.0)`` -0.0)."""
    return a if (a > b or a != a) else b


def minimum(a, b):
    """``np.minimum`` of two floats as numpy's ufunc chooses: nan if either is nan, the
    smaller, and b on a tie."""
    return a if (a < b or a != a) else b


#: :func:`maximum` and :func:`minimum` for compiled kernels (inlined where called)
np_maximum = numba.njit(inline="always")(maximum)
np_minimum = numba.njit(inline="always")(minimum)
