"""The controller protocol shared by every path-following controller.

A controller is reset with a time-parameterized reference (the planned path: positions at
times, for the tracking point d_o ahead of the C.G.) and the rover parameters, then maps a
:class:`Measurement` to the two rear motor commands in [-1, 1] at a fixed control rate
(50 Hz by default; physics runs at 500 Hz). Motor limits are respected: the commanded motor
torque is converted to an action through the DC motor line (stall torque, back EMF) of
:class:`terramj.vehicle.rover.RoverParams` and clipped to [-1, 1].

Structure (docs/model.md K2-K8; E32-E45):
  * outer kinematic loop on the tracking point P = G + d_o [cos psi, sin psi] (E18-E19): the
    point's velocity is fully actuated. With E15 without skid (v_y = d r), as E25's A has it,
    P' = M(psi) [v_x, r], M = [[cos psi, -(d + d_o) sin psi], [sin psi, (d + d_o) cos psi]].
    The desired P'_d = p_ref' + k_p (p_ref - P) is inverted for the desired forward speed
    and yaw rate (the measured v_y is not fed back: it would close a fast loop through the
    lateral skid);
  * inner loop on (v_x, r) through E25: v_x' = a_v + b_v u1 + f_v, r' = a_r + b_r u2 + f_r,
    u1 = T_l + T_r, u2 = T_r - T_l, with f the lumped soil, slip and external disturbance.
    Subclasses supply the inner law.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from terramj.control.gains import Gain
from terramj.planning.trajectory import Reference
from terramj.util.small import maximum, minimum
from terramj.util.small import norm as vector_norm
from terramj.vehicle.rover import ROVER, RoverParams
from terramj.vehicle.sensing import Measurement

# Measurement (vehicle.sensing) and Reference (planning.trajectory) are re-exported: the
# controller protocol is written in them
__all__ = ["Measurement", "Reference", "Controller", "KinematicPI", "TractionLimit", "Escape"]


@dataclasses.dataclass(frozen=True)
class Escape:
    """K11's numbers: a rover slower than ``speed`` (m/s, forward) for ``after`` s while its
    motors are asked for at least ``effort`` of their range (the mean |action|) and its
    outer loop for ``deficit`` m/s more than it moves (a start from rest on a ramping
    reference asks for little more) is stuck steering; its steering share fades to none
    over ``fade`` s (held, not restored, while it creeps below ``resume``), and comes back
    whole once it moves at ``resume`` m/s."""

    speed: float = 0.2
    after: float = 1.0
    fade: float = 1.0
    resume: float = 0.5
    effort: float = 0.25
    deficit: float = 0.5  # m/s the outer loop asks for above the speed it gets

    def share(self, slow_time: float) -> float:
        """The share of the steering demand kept after ``slow_time`` s stuck (1: all)."""
        return min(max(1.0 - (slow_time - self.after) / self.fade, 0.0), 1.0)


@dataclasses.dataclass(frozen=True)
class TractionLimit:
    """K1's numbers: useful peak slip s*, the wheel torque (N m) that holds it at the wheel's
    static load, the wheel-speed gain (N m per rad/s) and the speed v0 (m/s) below which
    omega* is taken at v0 (a standing start may spin the wheel up to s* at v0).

    The default (no soil known) holds slip 0.6 by feedback alone."""

    peak_slip: float = 0.6
    hold_torque: float = 0.0
    gain: float = 4.0
    min_speed: float = 0.3

    @classmethod
    def for_soil(cls, soil, rover: RoverParams = ROVER) -> TractionLimit:
        from terramj.physics.soil import get as get_soil

        return _traction_limit(cls, get_soil(soil), rover)  # once per process for a soil


@functools.lru_cache(maxsize=64)
def _traction_limit(cls, soil, rover: RoverParams) -> TractionLimit:
    """:meth:`TractionLimit.for_soil` of a soil (2 ms: the wheel model's root searches)."""
    from terramj.physics.terramechanics import contact_at_load
    from terramj.vehicle.mobility import useful_slip

    rear = rover.static_wheel_load[1]
    s_star = useful_slip(soil, rover.wheel, rear)
    hold = contact_at_load(soil, rover.wheel, rear, s_star).torque
    return cls(peak_slip=s_star, hold_torque=max(hold, 0.0))


#: K11's numbers, shared by every controller.
ESCAPE = Escape()
#: K12: the forward speed (m/s) from which allocation no longer counter-drives the wheels.
PIVOT_SPEED = 0.2


class Controller:
    """Base class: outer tracking-point loop, motor conversion, shared state."""

    #: The documented gains ``terramj tune`` searches, with their ranges (docs/model.md T2).
    GAINS: tuple[Gain, ...] = ()
    #: K2's position gain (1/s) of the shared outer loop (the range holds the tuned optimum:
    #: docs/model.md T2).
    POSITION_GAIN = Gain("k_position", 0.4, 15.0)

    def __init__(
        self,
        rover: RoverParams = ROVER,
        rate_hz: float = 50.0,
        k_position=1.2,
        max_speed=6.0,
        max_yaw_rate=2.0,
        catch_up_speed=1.0,
        derivative_filter=0.1,
        max_error=2.0,
        soil="seed_sand",
    ):
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self.rover = rover
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.k_position = float(k_position)
        self.max_speed = float(max_speed)
        self.max_yaw_rate = float(max_yaw_rate)
        self.catch_up_speed = float(catch_up_speed)  # m/s above the reference speed
        # K1 for the survey soil (default: seed_sand, the default soil of every scenario);
        # soil=None: slip held at 0.6 by wheel-speed feedback alone
        self.traction = TractionLimit() if soil is None else TractionLimit.for_soil(soil, rover)
        self.max_error = float(max_error)
        self.escape = ESCAPE  # K11: progress before heading when stuck steering (None: off)
        self.pivot_speed = PIVOT_SPEED  # K12: counter-driving for steering below it (None: off)
        self.pivot_clear = True  # K12's clearance check: the loop sets it each control step
        self.saturated = False  # the last command was cut by the motor or slip limits
        self.derivative_filter = float(derivative_filter)  # s, time constant of y_d'
        self.reference = None

    # --- protocol ----------------------------------------------------------------------
    def reset(self, reference: Reference, rover: RoverParams | None = None) -> None:
        self.reference = reference
        if rover is not None:
            self.rover = rover
        self._previous_desired = None
        self._desired_rate = np.zeros(2)
        self.desired = np.zeros(2)  # last desired (v_x, r)
        self.saturated = False
        self.slow_time, self._effort = 0.0, 0.0  # K11: s stuck, the last mean |action|
        self.reset_inner()

    def __call__(self, m: Measurement) -> np.ndarray:
        """Normalized rear motor commands [left, right] in [-1, 1]."""
        if self.reference is None:
            raise RuntimeError("call reset(reference) before using the controller")
        desired = self.desired_speed_and_yaw_rate(m)
        self.desired = desired
        rate = self._desired_derivative(desired)
        wanted = self.inner(m, desired, rate)
        torque = self.limit_slip(self.allocate(self.escaped(wanted, m), m), m)
        t0, t1 = float(torque[0]), float(torque[1])
        self.saturated = abs(t0 - float(wanted[0])) > 1e-9 or abs(t1 - float(wanted[1])) > 1e-9
        rover = self.rover
        a0 = minimum(maximum(rover.motor_action(t0, float(m.wheel_speed[0])), -1.0), 1.0)
        a1 = minimum(maximum(rover.motor_action(t1, float(m.wheel_speed[1])), -1.0), 1.0)
        self._effort = 0.5 * (abs(a0) + abs(a1))
        return np.array([a0, a1])

    def escaped(self, torque: np.ndarray, m: Measurement) -> np.ndarray:
        """K11, progress before heading: (T_l, T_r) with the steering part u2 = T_r - T_l
        faded (``Escape.share``) while the rover is stuck steering (slower than
        ``escape.speed`` for ``escape.after`` s with the motors and the outer loop asking
        it to move: ``Escape``); the common part u1 is kept. A wheel in soft soil that the
        steering asks for all the torque digs in at slip 1 while the other stands: both
        wheels pushing move the rover, and the heading is won back once it moves
        (``escape.resume``). Unchanged (the same array) while the rover moves or is not
        asked to, and always with ``escape`` None."""
        e = self.escape
        if e is None:
            return torque
        speed = float(m.velocity[0])
        if speed >= e.resume:
            self.slow_time = 0.0
        elif (
            abs(speed) < e.speed
            and self._effort >= e.effort
            and self._asked_speed() - speed >= e.deficit
        ):
            self.slow_time += self.dt
        elif self.slow_time < e.after:  # not stuck (yet): a slow start or a yield
            self.slow_time = 0.0
        share = e.share(self.slow_time)
        if share >= 1.0:
            return torque
        u1, u2 = torque[0] + torque[1], torque[1] - torque[0]
        # the common part rises to both motors' full forward torque as the steering fades:
        # both wheels push as hard as K1's traction control lets them
        u1 = max(u1, (1.0 - share) * 2.0 * self.rover.motor_stall_torque)
        return self.split(u1, share * u2)

    def _asked_speed(self) -> float:
        """K11's forward speed asked for (m/s): the outer loop's, or, while that asks to go
        forward, the schedule's where a governed clock holds it back for a rover that lags
        (``schedule_speed``), whichever is more (an outer loop that asks to reverse is left
        to do so)."""
        asked = float(self.desired[0])
        schedule_speed = getattr(self.reference, "schedule_speed", None)
        if schedule_speed is None or asked <= 0.0:
            return asked
        return max(asked, schedule_speed())

    def set_soil(self, soil) -> None:
        """The soil the traction control assumes (the survey soil, then the online estimate):
        its useful peak slip and the wheel torque that holds it (docs/model.md, K1). A soil
        the wheel model cannot balance at the wheel's load (an estimate on which it sinks to
        the axle) leaves the limit in force (or, at the first call, raises ValueError)."""
        try:
            self.traction = TractionLimit.for_soil(soil, self.rover)
        except ValueError:
            if getattr(self, "traction", None) is None:
                raise

    def limit_slip(self, torque: np.ndarray, m: Measurement) -> np.ndarray:
        """Traction control: a driving wheel's torque is capped so its slip stays at the peak.

        K1: the cap is the torque the soil takes at the useful peak slip s* (from the wheel
        model at the wheel's share of the load), plus a wheel-speed feedback
        k (omega* - omega) with omega* = max(v, v0) / (R (1 - s*)), the spin rate of slip s*
        at the wheel centre's speed v. A wheel spinning faster than omega* gets less than the
        holding torque and slows to s*; one below it may take more and spin up. Braking
        torque is not limited.
        """
        c0, c1, d0, d1 = self._traction_caps(m)
        t0, t1 = float(torque[0]), float(torque[1])
        return np.array(
            [
                d0 * minimum(abs(t0), c0) if t0 * d0 > 0 else t0,
                d1 * minimum(abs(t1), c1) if t1 * d1 > 0 else t1,
            ]
        )

    def traction_cap(self, m: Measurement) -> tuple[np.ndarray, np.ndarray]:
        """K1's cap on each driven wheel's driving torque (N m at the motor) and the wheel's
        travel direction (+1 forward, -1 backward), from the measurement."""
        c0, c1, d0, d1 = self._traction_caps(m)
        return np.array([c0, c1]), np.array([d0, d1])

    def _traction_caps(self, m: Measurement) -> tuple[float, float, float, float]:
        """:meth:`traction_cap`'s (cap_l, cap_r, direction_l, direction_r) as floats: the
        two driven wheels' numpy expressions written out, the same operations."""
        tc, rover = self.traction, self.rover
        vx, r, e = float(m.velocity[0]), float(m.yaw_rate), rover.half_track
        w0, w1 = float(m.wheel_speed[0]), float(m.wheel_speed[1])
        v0, v1 = vx - r * e, vx + r * e  # the rear wheel centres' forward speed (r x p)
        d0 = 1.0 if w0 >= 0.0 else -1.0
        d1 = 1.0 if w1 >= 0.0 else -1.0
        rim_star = rover.wheel_radius * (1.0 - tc.peak_slip)
        omega0 = maximum(d0 * v0, tc.min_speed) / rim_star
        omega1 = maximum(d1 * v1, tc.min_speed) / rim_star
        cap0 = tc.hold_torque + tc.gain * (omega0 - d0 * w0)
        cap1 = tc.hold_torque + tc.gain * (omega1 - d1 * w1)
        gear = rover.gear_ratio
        return maximum(cap0, 0.0) / gear, maximum(cap1, 0.0) / gear, d0, d1

    def pivot_share(self, m: Measurement) -> float:
        """K12: how far allocation may counter-drive the wheels for steering, 0 (not at all)
        at |v_x| >= ``pivot_speed`` m/s, forward or backward (or with ``pivot_speed`` None),
        rising linearly to 1 (a pivot: the wheels at full torque in opposite directions) at
        rest; 0 while ``pivot_clear`` is False (the loop's clearance check: a turn on the spot
        would sweep the footprint onto an obstacle)."""
        if self.pivot_speed is None or not self.pivot_clear:
            return 0.0
        return min(max(1.0 - abs(float(m.velocity[0])) / self.pivot_speed, 0.0), 1.0)

    def allocate(self, torque: np.ndarray, m: Measurement) -> np.ndarray:
        """Fit (T_l, T_r) into the motors' limits at their speeds, yaw first.

        Each motor can give T in [-T_s, T_s] - k_e eta omega. The differential part
        u2 = T_r - T_l (steering) is kept as far as the limits allow, up to one stall torque
        (one wheel at full torque, the other at none, not reversed) when the rover moves and
        up to two at rest (K12, ``pivot_share``: a rover standing beside its path turns on
        the spot), then the common part u1 takes what is left: with both motors saturated,
        the rover turns rather than speeds up.
        """
        rover = self.rover
        left = rover.motor_torque_range(float(m.wheel_speed[0]))  # (lowest, highest)
        right = rover.motor_torque_range(float(m.wheel_speed[1]))
        lo, hi = (left[0], right[0]), (left[1], right[1])  # each bound for (T_l, T_r)
        u1, u2 = torque[0] + torque[1], torque[1] - torque[0]
        # T_l = (u1 - u2)/2 in [lo_l, hi_l], T_r = (u1 + u2)/2 in [lo_r, hi_r]
        cap = rover.motor_stall_torque * (1.0 + self.pivot_share(m))
        u2_lo = max(lo[1] - hi[0], -cap)
        u2_hi = min(hi[1] - lo[0], cap)
        u2 = float(min(max(u2, u2_lo), u2_hi))
        u1_lo = max(2 * lo[0] + u2, 2 * lo[1] - u2)
        u1_hi = min(2 * hi[0] + u2, 2 * hi[1] - u2)
        u1 = float(min(max(u1, u1_lo), max(u1_lo, u1_hi)))
        return self.split(u1, u2)

    # --- outer loop --------------------------------------------------------------------
    def tracking_error(self, m: Measurement) -> np.ndarray:
        return self.reference.position(m.t) - m.tracking_point(self.rover.tracking_offset)

    def _bounded_error(self, m: Measurement) -> np.ndarray:
        """Tracking error saturated at ``max_error`` m and where its correction k_p e would
        exceed ``catch_up_speed`` (K2): far behind its reference, the rover heads for it
        instead of turning hard at every small change of direction, and a high position
        gain does not ask the yaw-rate limit for a few decimetres of error (a limit cycle
        at 3 m/s, tuning/README.md)."""
        e = self.tracking_error(m)
        norm = vector_norm(e)
        k = self.k_position
        bound = min(self.max_error, self.catch_up_speed / k) if k > 0.0 else self.max_error
        return e if norm <= bound else e * (bound / norm)

    def desired_speed_and_yaw_rate(self, m: Measurement) -> np.ndarray:
        """(v_x, r) that drive the tracking point onto the reference (E18-E19 inverted)."""
        v_ref = self.reference.velocity(m.t)
        p_dot = v_ref + self.k_position * self._bounded_error(m)
        c, s = math.cos(m.heading), math.sin(m.heading)
        vx = c * p_dot[0] + s * p_dot[1]
        # E25's reading of E18-E19 with E15 (v_y = d r, no skid): P'_lat = (d + d_o) r
        r = (-s * p_dot[0] + c * p_dot[1]) / (self.rover.rear_axle + self.rover.tracking_offset)
        vmax = min(self.max_speed, vector_norm(v_ref) + self.catch_up_speed)
        return np.array(
            [min(max(vx, -vmax), vmax), min(max(r, -self.max_yaw_rate), self.max_yaw_rate)]
        )

    def _desired_derivative(self, desired: np.ndarray) -> np.ndarray:
        if self._previous_desired is not None:
            raw = (desired - self._previous_desired) / self.dt
            a = self.dt / (self.derivative_filter + self.dt)
            self._desired_rate = (1 - a) * self._desired_rate + a * raw
        self._previous_desired = desired.copy()
        return self._desired_rate

    # --- inner loop --------------------------------------------------------------------
    def reset_inner(self) -> None:
        """Reset the inner loop's state (integrators, adaptive weights)."""

    def inner(self, m: Measurement, desired: np.ndarray, desired_rate: np.ndarray) -> np.ndarray:
        """Motor torques (T_l, T_r), N m, for desired (v_x, r) and their derivatives."""
        raise NotImplementedError

    @staticmethod
    def split(u1: float, u2: float) -> np.ndarray:
        """(T_l, T_r) from u1 = T_l + T_r and u2 = T_r - T_l."""
        return np.array([0.5 * (u1 - u2), 0.5 * (u1 + u2)])

    def diagnostics(self) -> dict:
        """Internal signals for logs (sliding variables, weight norms, ...)."""
        return {}


class KinematicPI(Controller):
    """A kinematic outer law (subclasses: ``desired_speed_and_yaw_rate``) over PI loops on
    (v_x, r) through E25's b with the desired rates fed forward, no adaptation (K7):
    u = b^-1 (y_d' - a(y) + k_p e + k_i int e), integration held while the command saturates
    (anti-windup)."""

    def __init__(self, kp=(4.0, 6.0), ki=(4.0, 6.0), **outer):
        super().__init__(**outer)
        self.kp = np.asarray(kp, dtype=np.float64)
        self.ki = np.asarray(ki, dtype=np.float64)
        self._kp = tuple(float(x) for x in np.broadcast_to(self.kp, 2))  # per channel, once
        self._ki = tuple(float(x) for x in np.broadcast_to(self.ki, 2))

    def reset_inner(self):
        self.integral = np.zeros(2)

    def limited(self, v: float, r: float) -> np.ndarray:
        """(v_x, r) of an outer law within the speed and yaw-rate limits."""
        return np.array(
            [
                min(max(v, -self.max_speed), self.max_speed),
                min(max(r, -self.max_yaw_rate), self.max_yaw_rate),
            ]
        )

    def inner(self, m, desired, desired_rate):
        """K7 per channel in floats (numpy's expressions on the two channels written out:
        the same operations, so the same bits)."""
        vx, r = float(m.velocity[0]), float(m.yaw_rate)
        e = (float(desired[0]) - vx, float(desired[1]) - r)
        integral = self.integral
        if not self.saturated:  # conditional integration (anti-windup)
            integral[0] += e[0] * self.dt
            integral[1] += e[1] * self.dt
        a = self.rover.drift(vx, r)
        kp, ki = self._kp, self._ki
        nu = [
            float(desired_rate[i]) - a[i] + kp[i] * e[i] + ki[i] * float(integral[i])
            for i in range(2)
        ]
        return self.split(nu[0] / self.rover.b_speed, nu[1] / self.rover.b_yaw)

    def diagnostics(self):
        return {"i_v": float(self.integral[0]), "i_r": float(self.integral[1])}
