"""External disturbance on the rover: a push of a given magnitude, direction, point and profile.

:class:`Disturbance` (docs/model.md, D1): a force of peak ``amplitude`` (N) along
``direction_deg`` (in the body frame, 90 = toward the rover's left, or in the world frame,
counter-clockwise from +x), applied at ``point`` (forward, left, up from the rover's C.G.
frame, m; default the chassis body's centre of mass), with a time profile:

  * ``"decaying_cosine"`` (the reference's): A exp(-(t - t_on)/tau) cos(2 pi f (t - t_on)),
    written as sin(2 pi f (t - t_on) + phase) with phase pi/2: it starts at its peak,
    swings sign every 1/(2f) s and decays;
  * ``"constant"``: A from t_on on;
  * ``"step"``: A from t_on for ``decay`` s, then nothing.

Named scenarios (:data:`DISTURBANCES`): ``"reference"``, the reference's 150 N lateral
decaying cosine at the chassis (tau 5 s, 0.1 Hz, from t = 2 s); ``"default"``, the same
profile at 25 N, under half of what the traction envelope says the rover resists on
seed_sand (``terramj.vehicle.mobility.envelope``: 58 N at 2 m/s holding its heading); ``"none"``.
Applied through ``data.xfrc_applied`` on the chassis body: the force at its centre of
mass plus the moment (p - com) x F of a point elsewhere.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from terramj.util.names import check_name
from terramj.vehicle.rover import ROVER

__all__ = [
    "Disturbance",
    "HarmonicDisturbance",
    "NO_DISTURBANCE",
    "DISTURBANCES",
    "PROFILES",
    "FRAMES",
    "get",
]

PROFILES = ("decaying_cosine", "constant", "step")
FRAMES = ("body", "world")


@dataclasses.dataclass(frozen=True)
class Disturbance:
    amplitude: float = 150.0  # N
    decay: float = 5.0  # tau (s) of the decaying cosine; duration of the step
    frequency: float = 0.1  # Hz
    onset: float = 2.0  # s
    phase: float = math.pi / 2
    direction_deg: float = 90.0
    frame: str = "body"
    point: tuple | None = None  # (forward, left, up) from the C.G. frame, m
    profile: str = "decaying_cosine"

    def __post_init__(self):
        for name in ("amplitude", "decay", "frequency", "onset"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Disturbance.{name} must be finite and >= 0, got {value!r}")
        if self.decay == 0:
            raise ValueError("Disturbance.decay must be > 0")
        if not (math.isfinite(self.phase) and math.isfinite(self.direction_deg)):
            raise ValueError("Disturbance.phase and direction_deg must be finite")
        if self.frame not in FRAMES:
            raise ValueError(
                f"Disturbance.frame must be one of {', '.join(FRAMES)}, got {self.frame!r}"
            )
        if self.profile not in PROFILES:
            raise ValueError(
                f"Disturbance.profile must be one of {', '.join(PROFILES)}, got {self.profile!r}"
            )
        point = ROVER.chassis_com if self.point is None else self.point
        try:
            point = tuple(float(v) for v in point)
        except (TypeError, ValueError):
            raise ValueError(
                f"Disturbance.point must be (forward, left, up) in m, got {self.point!r}"
            ) from None
        if len(point) != 3 or not all(math.isfinite(v) for v in point):
            raise ValueError(f"Disturbance.point must be 3 finite numbers, got {self.point!r}")
        object.__setattr__(self, "point", point)

    def magnitude(self, t) -> np.ndarray:
        """Signed force along the direction, N (scalar or array t)."""
        if isinstance(t, float):  # the loop's call: the C library's exp and sin on a scalar
            tau = t - self.onset  # (numpy's AVX-512 exp differs from it in the last bit)
            return float(self._profile(tau, math.exp, math.sin)) if tau >= 0 else 0.0
        tau = np.asarray(t, dtype=np.float64) - self.onset
        return np.where(tau >= 0, self._profile(np.maximum(tau, 0)), 0.0)

    def _profile(self, tau, exp=np.exp, sin=np.sin):
        """The profile's force (N) at ``tau`` >= 0 s after the onset (scalar or array)."""
        if self.profile == "decaying_cosine":
            return (
                self.amplitude
                * exp(-tau / self.decay)
                * sin(2 * np.pi * self.frequency * tau + self.phase)
            )
        if self.profile == "constant":
            return np.full(np.shape(tau), self.amplitude)
        return np.where(tau < self.decay, self.amplitude, 0.0)

    def body_force(self, t: float, heading: float) -> np.ndarray:
        """(forward, left) force in the rover's frame at ``heading`` (rad), N."""
        angle = math.radians(self.direction_deg)
        if self.frame == "world":
            angle -= heading
        f = float(self.magnitude(t))
        return np.array([math.cos(angle) * f, math.sin(angle) * f])

    def lateral_force(self, t: float, heading: float = 0.0) -> float:
        """The body-lateral (left) component, N: what the disturbance estimator recovers."""
        return float(self.body_force(t, heading)[1])

    def world_force(self, t: float, heading: float) -> np.ndarray:
        """The force in the world frame (x, y, 0) for the rover at ``heading``."""
        fx, fy = self.body_force(t, heading)
        c, s = math.cos(heading), math.sin(heading)
        return np.array([c * fx - s * fy, s * fx + c * fy, 0.0])

    def apply(self, data, chassis: int, t: float, heading: float) -> None:
        """Write the push into ``data.xfrc_applied[chassis]``: the force, and the moment of
        its point about the chassis body's centre of mass (the rows' reference point)."""
        fx, fy, fz = self.world_force(t, heading)
        ax, ay, az = data.xmat[chassis].reshape(3, 3) @ self._offset
        data.xfrc_applied[chassis] = (
            fx,
            fy,
            fz,
            ay * fz - az * fy,  # arm x force
            az * fx - ax * fz,
            ax * fy - ay * fx,
        )

    @functools.cached_property
    def _offset(self) -> np.ndarray:
        """The point from the chassis body's centre of mass, chassis frame, m."""
        return np.asarray(self.point) - np.asarray(ROVER.chassis_com)


#: The former name, kept: the reference's profile is the default.
HarmonicDisturbance = Disturbance
NO_DISTURBANCE = Disturbance(amplitude=0.0)
DISTURBANCES = {
    "default": Disturbance(amplitude=25.0),
    "reference": Disturbance(),
    "none": NO_DISTURBANCE,
}


def get(disturbance) -> Disturbance:
    """A :class:`Disturbance` from a name of :data:`DISTURBANCES` or a Disturbance."""
    if isinstance(disturbance, Disturbance):
        return disturbance
    return DISTURBANCES[check_name("disturbance", disturbance, DISTURBANCES)]
