"""Adaptive integral sliding-mode inner loops: EISMC + RBF, IT2 fuzzy SMC, Gaussian-wavelet NN.

All three act on the inner channels y = (v_x, r) with the E25 model (docs/model.md,
control):

    y' = a(y) + b * u + f,   a = (m d r^2 R^2/D2, -m d v_x r R^2/D1),  b = (b_v, b_r),

u = (u1, u2) = (T_l + T_r, T_r - T_l), f the lumped unknown (soil, slip, disturbance).

Sliding surface (E32 repaired). The printed E32 is identically zero, so terramj uses the
standard integral sliding surface per channel, s = e + lambda * int e dt, e = y - y_d. Its
zero dynamics e' = -lambda e are stable, and s(0) = 0 (no reaching phase at start).

Control (E41): u = b^-1 (y_d' - a(y) - lambda e - d_hat + rho(s)), where d_hat = W^T phi(z)
is the approximator's estimate of f (its weights adapted by E39-E40, see approximators.py)
and rho the reaching law:
  * EISMC (E33, exponential reaching law): rho = -sigma1 N exp(-sigma2 |s|) sat(s/phi)
    - sigma3 N s exp(sigma1 min(|s|, s_cap)) / sigma4 - k s, with N = ||xi_tilde||_inf over
    the inner channels, the larger of the normalized errors (speed /1 m/s, yaw rate /1 rad/s).
    (With the tracking point's error in N as well, a rover far behind its reference switched
    the full reaching gain on its yaw channel and oscillated.)
    Guards: sat(s/phi) with boundary layer phi instead of sign (chattering); |s| capped at
    s_cap inside the exponential, which otherwise grows without bound and, at a 50 Hz rate,
    overshoots; k s keeps the surface attractive when N is small (E33 alone vanishes with the
    errors). Defaults sigma1..4 = 1.3, 0.9, 0.05, 1.1, Theta = 1.
  * IT2 fuzzy SMC and GWNN: the constant-plus-proportional reaching law of their papers'
    family, rho = -K sat(s/phi) - k s.
"""

from __future__ import annotations

import math

import numpy as np

from terramj.control.approximators import (
    AdaptiveWeights,
    GaussianRBF,
    IntervalType2Fuzzy,
    MexicanHatWavelets,
)
from terramj.control.base import Controller
from terramj.control.gains import Gain
from terramj.util.small import maximum, minimum
from terramj.vehicle.sensing import Measurement

__all__ = ["AdaptiveSlidingMode", "EISMCRBF", "Type2FuzzySMC", "GWNNController"]

_SPEED_SCALE = 1.0  # m/s: normalizes e_v
_YAW_SCALE = 1.0  # rad/s: normalizes e_r
_STATE_RANGE = np.array([1.0, 1.0, 6.0, 2.0])  # |e_v|, |e_r|, v_x, r for the basis inputs


def _sat(x: float) -> float:
    """sat(x) = x clipped to [-1, 1] (as ``np.clip``: numpy's maximum, then its minimum)."""
    return minimum(maximum(x, -1.0), 1.0)


class AdaptiveSlidingMode(Controller):
    """Integral sliding-mode inner loop with an adaptive approximator (subclasses: law, basis)."""

    GAINS = (
        Controller.POSITION_GAIN,
        Gain("lam", 0.5, 6.0, pair=True),
        Gain("k", 0.5, 20.0, pair=True),
        Gain("theta", 0.1, 10.0, log=True),
    )

    def __init__(
        self,
        approximator: AdaptiveWeights,
        lam=(2.0, 2.0),
        k=(2.0, 2.0),
        boundary=(0.3, 0.3),
        **outer,
    ):
        super().__init__(**outer)
        self.approximator = approximator
        self.lam = np.asarray(lam, dtype=np.float64)
        self.k = np.asarray(k, dtype=np.float64)
        self.boundary = np.asarray(boundary, dtype=np.float64)
        self._lam = tuple(float(x) for x in np.broadcast_to(self.lam, 2))
        self._k = tuple(float(x) for x in np.broadcast_to(self.k, 2))
        self._boundary = tuple(float(x) for x in np.broadcast_to(self.boundary, 2))

    def reset_inner(self):
        self.integral = np.zeros(2)
        self.s = np.zeros(2)
        self.d_hat = np.zeros(2)
        self.approximator.reset()

    def basis_input(self, m: Measurement, e: tuple) -> np.ndarray:
        """The approximator's input z: (e_v, e_r, v_x - 3 m/s, r) over their ranges."""
        z = (e[0], e[1], float(m.velocity[0]) - 3.0, float(m.yaw_rate))
        return np.array([z[i] / float(_STATE_RANGE[i]) for i in range(4)])

    def reaching(self, s: tuple, m: Measurement, e: tuple) -> tuple:
        """rho(s) per channel: floats (s_v, s_r) and (e_v, e_r) to (rho_v, rho_r)."""
        raise NotImplementedError

    def inner(self, m, desired, desired_rate):
        """E41 per channel, in floats (numpy's expressions on the two channels written out:
        the same operations, so the same bits)."""
        vx, r = float(m.velocity[0]), float(m.yaw_rate)
        e = (vx - float(desired[0]), r - float(desired[1]))
        lam, integral, dt = self._lam, self.integral, self.dt
        if not self.saturated:  # conditional integration (anti-windup)
            integral[0] += e[0] * dt
            integral[1] += e[1] * dt
        s = (e[0] + lam[0] * float(integral[0]), e[1] + lam[1] * float(integral[1]))
        self.s[0], self.s[1] = s
        self.d_hat, phi = self.approximator.output(self.basis_input(m, e))
        a = self.rover.drift(vx, r)
        b = (self.rover.b_speed, self.rover.b_yaw)
        rho = self.reaching(s, m, e)
        u = [
            (float(desired_rate[i]) - a[i] - lam[i] * e[i] - float(self.d_hat[i]) + rho[i]) / b[i]
            for i in range(2)
        ]
        if not self.saturated:
            self.approximator.update(phi, self.s, dt)
        return self.split(u[0], u[1])

    def diagnostics(self):
        return {
            "s_v": float(self.s[0]),
            "s_r": float(self.s[1]),
            "d_hat_v": float(self.d_hat[0]),
            "d_hat_r": float(self.d_hat[1]),
            "weight_norm": self.approximator.norm,
        }


def _constant_plus_proportional(law, s) -> list:
    """-K sat(s / phi) - k s per channel (``law.gain`` K, ``law.k`` k, ``law.boundary`` phi)."""
    gain = law._gain
    return [-gain[i] * _sat(s[i] / law._boundary[i]) - law._k[i] * s[i] for i in range(2)]


class EISMCRBF(AdaptiveSlidingMode):
    """Exponential integral sliding mode (E32, E33, E41) with an adaptive RBF network (E34-E40)."""

    GAINS = (*AdaptiveSlidingMode.GAINS, Gain("sigma1", 0.3, 3.0))

    def __init__(
        self,
        sigma1=1.3,
        sigma2=0.9,
        sigma3=0.05,
        sigma4=1.1,
        theta=1.0,
        s_cap=2.0,
        levels=3,
        **kwargs,
    ):
        self.sigma = (float(sigma1), float(sigma2), float(sigma3), float(sigma4))
        self.s_cap = float(s_cap)
        super().__init__(AdaptiveWeights(GaussianRBF(4, levels), theta=theta), **kwargs)

    def reaching(self, s, m, e):
        s1, s2, s3, s4 = self.sigma
        n_inf = max(abs(e[0]) / _SPEED_SCALE, abs(e[1]) / _YAW_SCALE)
        rho = []
        for i in range(2):
            a = abs(s[i])
            rho.append(
                -s1 * n_inf * math.exp(-s2 * a) * _sat(s[i] / self._boundary[i])
                - s3 * n_inf * s[i] * math.exp(s1 * minimum(a, self.s_cap)) / s4
                - self._k[i] * s[i]
            )
        return rho


class Type2FuzzySMC(AdaptiveSlidingMode):
    """Adaptive interval type-2 fuzzy sliding mode (Taghavifar & Rakheja 2019 family).

    Inputs of the fuzzy system: the two sliding variables (normalized); 5 IT2 sets each,
    25 rules, Nie-Tan type reduction, consequents adapted by the Lyapunov law.
    """

    GAINS = (*AdaptiveSlidingMode.GAINS, Gain("gain", 0.1, 2.0, pair=True))

    def __init__(self, gain=(0.5, 0.5), theta=1.0, sets=5, **kwargs):
        self.gain = np.asarray(gain, dtype=np.float64)
        self._gain = tuple(float(x) for x in np.broadcast_to(self.gain, 2))  # per channel
        super().__init__(AdaptiveWeights(IntervalType2Fuzzy(2, sets), theta=theta), **kwargs)

    def basis_input(self, m, e):
        return np.array([float(self.s[0]) / _SPEED_SCALE, float(self.s[1]) / _YAW_SCALE])

    def reaching(self, s, m, e):
        return _constant_plus_proportional(self, s)


class GWNNController(AdaptiveSlidingMode):
    """Adaptive Gaussian-wavelet neural network with a robust term (Nguyen et al. 2019 family)."""

    #: The shared ranges, widened where its budget-96 tuning in them bound (docs/model.md
    #: T2): lam (0.60 of [0.5, 6]) and k (0.72 of [0.5, 20]) sat within 2 % of their lower
    #: ends, now log-scaled from 0.1; k_position (14.7 of [0.4, 15]) 2.0 % below its top.
    GAINS = (
        Gain("k_position", 0.4, 25.0),
        Gain("lam", 0.1, 6.0, log=True, pair=True),
        Gain("k", 0.1, 20.0, log=True, pair=True),
        Gain("theta", 0.1, 10.0, log=True),
        Gain("gain", 0.1, 2.0, pair=True),
    )

    def __init__(self, gain=(0.5, 0.5), theta=1.0, levels=3, **kwargs):
        self.gain = np.asarray(gain, dtype=np.float64)
        self._gain = tuple(float(x) for x in np.broadcast_to(self.gain, 2))  # per channel
        super().__init__(AdaptiveWeights(MexicanHatWavelets(4, levels), theta=theta), **kwargs)

    def reaching(self, s, m, e):
        return _constant_plus_proportional(self, s)
