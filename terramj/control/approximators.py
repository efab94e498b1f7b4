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
"""

from __future__ import annotations

import itertools

import numpy as np

from terramj.util.small import norm as vector_norm

__all__ = ["GaussianRBF", "MexicanHatWavelets", "IntervalType2Fuzzy", "AdaptiveWeights"]


def _grid(levels: int, dims: int) -> np.ndarray:
    axis = np.linspace(-1.0, 1.0, levels)
    return np.array(list(itertools.product(axis, repeat=dims)))


class GaussianRBF:
    def __init__(self, dims: int, levels: int = 3):
        self.centres = _grid(levels, dims)
        self.sigma = 2.0 / (levels - 1)
        self.size = len(self.centres)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        d2 = np.sum((z[None, :] - self.centres) ** 2, axis=1)
        phi = np.exp(-d2 / (2.0 * self.sigma**2))
        return phi / max(phi.sum(), 1e-12)


class MexicanHatWavelets:
    def __init__(self, dims: int, levels: int = 3, dilation: float = 1.0):
        self.centres = _grid(levels, dims)
        self.dilation = dilation * 2.0 / (levels - 1)
        self.size = len(self.centres)

    def __call__(self, z: np.ndarray) -> np.ndarray:
        u2 = np.sum(((z[None, :] - self.centres) / self.dilation) ** 2, axis=1)
        psi = (1.0 - u2) * np.exp(-0.5 * u2)
        return psi / max(np.abs(psi).sum(), 1e-12)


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
        z = np.clip(z, -1.5, 1.5)
        upper, lower = self.memberships(z)
        dims = np.arange(len(z))
        f_up = np.prod(upper[dims, self.rules], axis=1)
        f_lo = np.prod(lower[dims, self.rules], axis=1)
        total = np.sum(f_up + f_lo)
        return (f_up + f_lo) / max(total, 1e-12)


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
        self.W += dt * self.theta * (np.outer(phi, s) - self.nu * vector_norm(s) * self.W)
        norm = vector_norm(self.W)
        if norm > self.w_max:
            self.W *= self.w_max / norm

    @property
    def norm(self) -> float:
        return vector_norm(self.W)
