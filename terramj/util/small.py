"""numpy's results on the closed loop's small vectors without its per-call overhead: the
same floating-point operations, so the same bits (a control step calls these dozens of
times on 2- to 6-element arrays, where numpy's wrappers cost more than the arithmetic), and
numpy's choices on floats for compiled kernels that must give numpy's bits."""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "norm",
    "clip",
    "maximum",
    "minimum",
    "np_maximum",
    "np_minimum",
    "py_max",
    "py_min",
    "unwrap",
    "interp_pair",
    "segment_velocity",
]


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


@numba.njit(inline="always")
def py_max(a, b):
    """Python's ``max(a, b)`` of two floats for compiled kernels: a unless b > a."""
    return b if b > a else a


@numba.njit(inline="always")
def py_min(a, b):
    """Python's ``min(a, b)`` of two floats for compiled kernels: a unless b < a."""
    return b if b < a else a


@numba.njit(cache=True, nogil=True)
def _remainder(a: float, b: float) -> float:
    """``np.remainder(a, b)`` of floats, b > 0, as numpy computes it (its divmod): fmod, moved
    into [0, b) where its sign differs from b's, +0.0 where it is zero."""
    mod = np.fmod(a, b)  # exact (no rounding): any correct fmod gives its bits
    if mod != 0.0:
        if mod < 0.0:
            mod += b
    else:
        mod = 0.0
    return mod


@numba.njit(cache=True, nogil=True)
def _unwrap(p, out):
    high = 2.0 * math.pi / 2.0  # numpy's period / 2: the interval's bound and discont
    total = 0.0
    out[0] = p[0]
    for i in range(1, p.shape[0]):
        dd = p[i] - p[i - 1]
        ddmod = _remainder(dd - -high, 2.0 * math.pi) + -high
        if ddmod == -high and dd > 0.0:
            ddmod = high
        correct = ddmod - dd
        if abs(dd) < high:
            correct = 0.0
        total = correct if i == 1 else total + correct  # cumsum: its first is the first
        out[i] = p[i] + total


def unwrap(p) -> np.ndarray:
    """``np.unwrap(p)`` of a 1-D float array (period 2 pi, discont pi): numpy's operations
    element by element (the difference, its remainder, the boundary's choice, the correction
    where |difference| >= pi, their running sum added), compiled."""
    p = np.ascontiguousarray(p, dtype=np.float64)
    out = np.empty_like(p)
    if p.size:
        _unwrap(p, out)
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _interp(x, xp, fp, j):
    """numpy's ``interp`` of one point in the interval j of its search (-1: left of xp, n:
    right of it): its cases and its formula, the other end's where the first gives nan."""
    n = xp.shape[0]
    if j == -1:
        return fp[0]
    if j == n:
        return fp[n - 1]
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    r = slope * (x - xp[j]) + fp[j]
    if r != r:
        r = slope * (x - xp[j + 1]) + fp[j + 1]
        if r != r and fp[j] == fp[j + 1]:
            r = fp[j]
    return r


@numba.njit(cache=True, nogil=True)
def interp_pair(x, xp, fx, fy):
    """``np.array([np.interp(x, xp, fx), np.interp(x, xp, fy)])`` for a float x and an
    increasing xp of two or more points (a timed path's position): numpy's search and
    formula, one call."""
    out = np.empty(2)
    if x != x:
        out[0] = x
        out[1] = x
        return out
    n = xp.shape[0]
    if x > xp[n - 1]:
        j = n
    elif x < xp[0]:
        j = -1
    else:
        j = np.searchsorted(xp, x, side="right") - 1
    out[0] = _interp(x, xp, fx, j)
    out[1] = _interp(x, xp, fy, j)
    return out


@numba.njit(cache=True, nogil=True)
def segment_velocity(x, xp, fx, fy):
    """The velocity (2,) of a point moving along (fx, fy) on the increasing times xp at time
    x: its segment's difference over the segment's duration, zero before xp[0] and from
    xp[-1] on, nan at nan (numpy's expression ``(w[k + 1] - w[k]) / (xp[k + 1] - xp[k])``, the same
    operations)."""
    out = np.zeros(2)
    n = xp.shape[0]
    if x != x:  # no time, no velocity (as no position)
        out[:] = x
        return out
    if x < xp[0] or x >= xp[n - 1]:
        return out
    k = np.searchsorted(xp, x, side="right") - 1
    dt = xp[k + 1] - xp[k]
    out[0] = (fx[k + 1] - fx[k]) / dt
    out[1] = (fy[k + 1] - fy[k]) / dt
    return out
