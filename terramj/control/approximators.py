"""Adaptive function approximators: a fixed basis phi(z) and adapted output weights W.

d_hat = W^T phi(z) estimates the lumped disturbance of the two inner channels (E35). The
weights follow the Lyapunov law of E39-E40, W' = Theta (phi s^T - nu |s| W) (our sign
convention: s = e + lambda int e, so d_hat grows where s > 0), with the e-modification term
nu (against drift under bounded disturbances) and a projection onto ||W||_F <= w_max.

Bases (all on normalized inputs z = state / scale). Each basis vector is normalized (sum of
|phi_j| = 1, a partition of unity for the RBF): the adaptation rate Theta ||phi||^2 then stays
below Theta whatever the number of neurons, so Theta = 1 (the reference's value) is a rate in
1/s, not one multiplied by the network size (with the raw 81-neuron basis it was about 5/s,
fast enough to set the speed loop oscillating).
  * :class:`GaussianRBF` (E34): phi_j = exp(-||z - C_j||^2 / (2 sigma^2)), centres on a
    regular grid covering the operating range, sigma = the grid spacing. Centres and widths
    stay fixed (E36-E38's gradient training is not used: the grid already covers the range,
    and fixed centres keep the Lyapunov argument of E42-E45 intact).
  * :class:`MexicanHatWavelets`: psi(u) = (1 - ||u||^2) exp(-||u||^2 / 2) translated on the
    same kind of grid with dilation d (the Gaussian-wavelet network of Nguyen et al. 2019).
  * :class:`IntervalType2Fuzzy`: Gaussian memberships with uncertain means [m - delta, m +
    delta] on each input, product t-norm, firing intervals [f_lower, f_upper] per rule,
    Nie-Tan type reduction xi_k = (f_lower_k + f_upper_k) / sum(f_lower + f_upper); the
    adapted consequents are W (Taghavifar & Rakheja 2019).

Each basis and the update run in one compiled call a control step (``_rbf``, ``_wavelets``,
``_fuzzy``, ``_update``): numpy's expressions in
numpy's order (a row's sum of squares left to right from its first term, a basis vector's
sum pairwise as numpy sums, W^T phi and the norms through the same BLAS routines), so the
same bits (tests/test_control_arithmetic.py compares them with numpy's expressions).
"""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np

from terramj.util.small import norm as vector_norm
from terramj.util.small import np_maximum, np_minimum, py_max

__all__ = ["GaussianRBF", "MexicanHatWavelets", "IntervalType2Fuzzy", "AdaptiveWeights"]


def _grid(levels: int, dims: int) -> np.ndarray:
    axis = np.linspace(-1.0, 1.0, levels)
    return np.array(list(itertools.product(axis, repeat=dims)))


@numba.njit(cache=True, nogil=True)
def _pairwise_block(a, start, n) -> float:
    """numpy's sum of ``a[start:start + n]``, n <= 128: in order from -0.0 below 8
    elements, else eight running sums combined pairwise, then the rest."""
    if n < 8:
        total = -0.0
        for i in range(start, start + n):
            total += a[i]
        return total
    r = a[start : start + 8].copy()
    i = 8
    while i < n - n % 8:
        for k in range(8):
            r[k] += a[start + i + k]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        total += a[start + i]
        i += 1
    return total


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(a) -> float:
    """``a.sum()`` of a contiguous float array as numpy sums it: blocks of at most 128
    elements (:func:`_pairwise_block`), above that the sum of two halves, the first a
    multiple of 8 (numpy's recursion, kept on a stack of its own)."""
    n = a.shape[0]
    if n <= 128:
        return _pairwise_block(a, 0, n)
    depth = 64
    starts, sizes = np.empty(depth, np.int64), np.empty(depth, np.int64)
    stage, left = np.zeros(depth, np.int64), np.empty(depth)
    starts[0], sizes[0], stage[0] = 0, n, 0
    top, value = 0, 0.0
    while top >= 0:
        size = sizes[top]
        half = size // 2
        half -= half % 8
        if size <= 128 or stage[top] == 2:
            value = _pairwise_block(a, starts[top], size) if size <= 128 else left[top] + value
            top -= 1
            if top >= 0 and stage[top] == 1:
                left[top], stage[top] = value, 2
                top += 1  # the right half
                h = sizes[top - 1] // 2
                h -= h % 8
                starts[top], sizes[top], stage[top] = starts[top - 1] + h, sizes[top - 1] - h, 0
        else:  # stage 0: the left half first
            stage[top] = 1
            top += 1
            starts[top], sizes[top], stage[top] = starts[top - 1], half, 0
    return value


@numba.njit(cache=True, nogil=True, inline="always")
def _squared_distances(z, centres, scale, out):
    """``np.sum(((z[None, :] - centres) / scale) ** 2, axis=1)`` (scale None: undivided)."""
    for j in range(centres.shape[0]):
        total = 0.0
        for i in range(z.shape[0]):
            d = z[i] - centres[j, i]
            if scale is not None:
                d = d / scale
            total = d * d if i == 0 else total + d * d
        out[j] = total


@numba.njit(cache=True, nogil=True)
def _rbf(z, centres, two_sigma2):
    """:class:`GaussianRBF` at z: exp(-d2 / (2 sigma^2)) over its sum."""
    phi = np.empty(centres.shape[0])
    _squared_distances(z, centres, None, phi)
    for j in range(phi.shape[0]):
        phi[j] = math.exp(-phi[j] / two_sigma2)
    total = py_max(_pairwise_sum(phi), 1e-12)
    for j in range(phi.shape[0]):
        phi[j] = phi[j] / total
    return phi


@numba.njit(cache=True, nogil=True)
def _wavelets(z, centres, dilation):
    """:class:`MexicanHatWavelets` at z: (1 - u2) exp(-u2 / 2) over the sum of |psi|."""
    psi = np.empty(centres.shape[0])
    _squared_distances(z, centres, dilation, psi)
    size = np.empty(psi.shape[0])
    for j in range(psi.shape[0]):
        u2 = psi[j]
        psi[j] = (1.0 - u2) * math.exp(-0.5 * u2)
        size[j] = abs(psi[j])
    total = py_max(_pairwise_sum(size), 1e-12)
    for j in range(psi.shape[0]):
        psi[j] = psi[j] / total
    return psi


@numba.njit(cache=True, nogil=True)
def _fuzzy(z, lo_mean, hi_mean, width, rules):
    """:class:`IntervalType2Fuzzy` at z: its memberships, each rule's product of them (in
    order over the inputs), the sum of the upper and lower strengths over its total."""
    dims, sets = z.shape[0], lo_mean.shape[0]
    upper, lower = np.empty((dims, sets)), np.empty((dims, sets))
    for i in range(dims):
        x = np_minimum(np_maximum(z[i], -1.5), 1.5)
        for k in range(sets):
            d_lo, d_hi = (x - lo_mean[k]) / width, (x - hi_mean[k]) / width
            g_lo, g_hi = math.exp(-0.5 * (d_lo * d_lo)), math.exp(-0.5 * (d_hi * d_hi))
            inside = x >= lo_mean[k] and x <= hi_mean[k]
            upper[i, k] = 1.0 if inside else np_maximum(g_lo, g_hi)
            lower[i, k] = np_minimum(g_lo, g_hi)
    strength = np.empty(rules.shape[0])
    for r in range(rules.shape[0]):
        f_up, f_lo = upper[0, rules[r, 0]], lower[0, rules[r, 0]]
        for i in range(1, dims):
            f_up = f_up * upper[i, rules[r, i]]
            f_lo = f_lo * lower[i, rules[r, i]]
        strength[r] = f_up + f_lo
    total = py_max(_pairwise_sum(strength), 1e-12)
    for r in range(strength.shape[0]):
        strength[r] = strength[r] / total
    return strength


@numba.njit(cache=True, nogil=True)
def _update(W, phi, s, rate, nu, w_max):
    """:meth:`AdaptiveWeights.update` in place: W += rate (phi s^T - nu |s| W), then scaled
    onto ||W|| <= w_max."""
    q = nu * math.sqrt(np.dot(s, s))
    for i in range(W.shape[0]):
        for j in range(W.shape[1]):
            W[i, j] += rate * (phi[i] * s[j] - q * W[i, j])
    x = W.ravel()
    norm = math.sqrt(np.dot(x, x))
    if norm > w_max:
        factor = w_max / norm
        for i in range(W.shape[0]):
            for j in range(W.shape[1]):
                W[i, j] *= factor


class GaussianRBF:
    def __init__(self, dims: int, levels: int = 3):
        self.centres = _grid(levels, dims)
        self.sigma = 2.0 / (levels - 1)
        self.size = len(self.centres)
        self._two_sigma2 = 2.0 * self.sigma**2

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """phi(z), E34: exp(-||z - C_j||^2 / (2 sigma^2)), normalized to a unit sum."""
        return _rbf(np.asarray(z, dtype=np.float64), self.centres, self._two_sigma2)


class MexicanHatWavelets:
    def __init__(self, dims: int, levels: int = 3, dilation: float = 1.0):
        self.centres = _grid(levels, dims)
        self.dilation = dilation * 2.0 / (levels - 1)
        self.size = len(self.centres)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """psi(z): (1 - u^2) exp(-u^2 / 2), u = (z - C_j) / d, normalized to a unit sum of |psi|."""
        return _wavelets(np.asarray(z, dtype=np.float64), self.centres, float(self.dilation))


class IntervalType2Fuzzy:
    def __init__(self, dims: int, sets: int = 5, width: float = 0.35, mean_spread: float = 0.1):
        self.means = np.linspace(-1.0, 1.0, sets)
        self.width = width
        self.spread = mean_spread
        self.rules = np.array(list(itertools.product(range(sets), repeat=dims)))
        self.size = len(self.rules)

    def memberships(self, x: np.ndarray):
        """Upper and lower membership grades (dims, sets) of inputs x (dims,)."""
        lo_mean, hi_mean = self.means - self.spread, self.means + self.spread
        g_lo = np.exp(-0.5 * ((x[:, None] - lo_mean) / self.width) ** 2)
        g_hi = np.exp(-0.5 * ((x[:, None] - hi_mean) / self.width) ** 2)
        inside = (x[:, None] >= lo_mean) & (x[:, None] <= hi_mean)
        upper = np.where(inside, 1.0, np.maximum(g_lo, g_hi))
        lower = np.minimum(g_lo, g_hi)
        return upper, lower

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """xi(z): the rules' Nie-Tan firing strengths, z clipped to [-1.5, 1.5]."""
        return _fuzzy(
            np.asarray(z, dtype=np.float64),
            self.means - self.spread,
            self.means + self.spread,
            float(self.width),
            self.rules,
        )


class AdaptiveWeights:
    """W (size x outputs) adapted by W' = Theta (phi s^T - nu |s| W), projected on
    ||W|| <= w_max."""

    def __init__(
        self, basis, outputs: int = 2, theta: float = 1.0, nu: float = 0.05, w_max: float = 20.0
    ):
        self.basis = basis
        self.theta, self.nu, self.w_max = float(theta), float(nu), float(w_max)
        self.W = np.zeros((basis.size, outputs))

    def reset(self):
        self.W[:] = 0.0

    def output(self, z: np.ndarray):
        phi = self.basis(z)
        return self.W.T @ phi, phi

    def update(self, phi: np.ndarray, s: np.ndarray, dt: float) -> None:
        """E39-E40 over one step dt (s): W += dt Theta (phi s^T - nu ||s|| W), projected."""
        _update(self.W, phi, np.asarray(s, dtype=np.float64), dt * self.theta, self.nu, self.w_max)

    @property
    def norm(self) -> float:
        return vector_norm(self.W)
