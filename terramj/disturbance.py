"""External disturbance on the rover: an exponentially decaying, slowly varying harmonic force.

The reference scenario (docs/model.md): "an exponentially decaying, slowly varying
harmonic force of 150 N peak applied at the C.G.". Profile (N), along the rover's lateral axis (body y):

    F(t) = A exp(-(t - t_on)/tau) sin(2 pi f (t - t_on) + pi/2)   for t >= t_on, else 0,

with A = 150 N, tau = 5 s, f = 0.1 Hz, t_on = 2 s: it starts at its 150 N peak, swings
sign every 5 s and decays. Lateral, because on loose sand the rover's soil can resist about
300 N sideways but only about 30 N of net traction: a 150 N push along the track would simply
drag it. Applied through ``data.xfrc_applied`` on the chassis body (at its centre of mass).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["HarmonicDisturbance", "NO_DISTURBANCE"]


@dataclasses.dataclass(frozen=True)
class HarmonicDisturbance:
    amplitude: float = 150.0   # N
    decay: float = 5.0         # tau, s
    frequency: float = 0.1     # Hz
    onset: float = 2.0         # s
    phase: float = math.pi / 2

    def __post_init__(self):
        for name in ("amplitude", "decay", "frequency", "onset"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"HarmonicDisturbance.{name} must be finite and >= 0, got {value!r}")
        if self.decay == 0:
            raise ValueError("HarmonicDisturbance.decay must be > 0")

    def lateral_force(self, t) -> np.ndarray:
        """F(t) along the body y axis, N (scalar or array t)."""
        t = np.asarray(t, dtype=np.float64)
        tau = t - self.onset
        value = (self.amplitude * np.exp(-np.maximum(tau, 0) / self.decay)
                 * np.sin(2 * np.pi * self.frequency * tau + self.phase))
        return np.where(tau >= 0, value, 0.0)

    def world_force(self, t: float, heading: float) -> np.ndarray:
        """The force in the world frame (x, y, 0) for the rover at ``heading``."""
        f = float(self.lateral_force(t))
        return np.array([-math.sin(heading) * f, math.cos(heading) * f, 0.0])


NO_DISTURBANCE = HarmonicDisturbance(amplitude=0.0)
