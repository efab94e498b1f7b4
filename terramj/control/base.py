"""The controller protocol shared by every path-following controller.

A controller is reset with a time-parameterized reference (the planned path: positions at
times, for the tracking point d_o ahead of the C.G.) and the rover parameters, then maps a
:class:`Measurement` to the two rear motor commands in [-1, 1] at a fixed control rate
(50 Hz by default; physics runs at 1 kHz). Motor limits are respected: the commanded motor
torque is converted to an action through the DC motor line (stall torque, back EMF) of
:class:`terramj.rover.RoverParams` and clipped to [-1, 1].

Structure (docs/model.md, control E32-E45):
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
import math

import numpy as np

from terramj.rover import ROVER, RoverParams

#: Below this speed (m/s) the slip estimated from encoders and velocity is regularized
#: (linear in the slip velocity), as a sensor-side estimate must be at rest.
DEFAULT_SLIP_SPEED = 0.1

__all__ = [
    "Measurement",
    "Reference",
    "Controller",
    "TractionLimit",
    "speed_profile",
    "wheel_kinematics",
]


@dataclasses.dataclass
class Measurement:
    """What a real rover measures at one control step (SI units, z-up yaw convention)."""

    t: float  # s
    position: np.ndarray  # (2,) C.G. in the world, m (GPS)
    heading: float  # psi, rad
    velocity: np.ndarray  # (2,) (v_x, v_y) in the body frame, m/s
    yaw_rate: float  # r, rad/s (gyro)
    wheel_speed: np.ndarray  # (4,) spin rates rear_l, rear_r, front_l, front_r, rad/s
    motor_torque: np.ndarray  # (2,) motor torques applied over the last step, N m
    sinkage: np.ndarray  # (4,) wheel sinkage, m
    acceleration: np.ndarray  # (2,) horizontal body-frame acceleration (IMU), m/s^2
    steer: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))  # casters, rad

    def tracking_point(self, offset: float) -> np.ndarray:
        return self.position + offset * np.array([math.cos(self.heading), math.sin(self.heading)])


def _wheel_positions(rover: RoverParams) -> np.ndarray:
    """(4, 2) wheel centres in the body frame: rear_l, rear_r, front_l, front_r."""
    e = rover.half_track
    return np.array(
        [
            [-rover.rear_axle, e],
            [-rover.rear_axle, -e],
            [rover.front_axle, e],
            [rover.front_axle, -e],
        ]
    )


def _wheel_centre_velocity(m, rover: RoverParams) -> np.ndarray:
    """(2, 4) body-frame velocity of each wheel centre: body velocity + r x position."""
    pos = _wheel_positions(rover)
    return np.array(
        [m.velocity[0] - m.yaw_rate * pos[:, 1], m.velocity[1] + m.yaw_rate * pos[:, 0]]
    )


def wheel_kinematics(m, rover: RoverParams = ROVER, v0: float = DEFAULT_SLIP_SPEED):
    """Slip (E6, regularized as in the coupling) and slip angle (E5) of each wheel.

    Wheel-centre velocity = body velocity + r x position, in each wheel's own frame (casters
    turned by their steering angle); rim speed R omega from the wheel encoders.
    """
    v = _wheel_centre_velocity(m, rover)
    steer = np.concatenate([[0.0, 0.0], m.steer])
    c, s = np.cos(steer), np.sin(steer)
    v_long = c * v[0] + s * v[1]
    v_lat = -s * v[0] + c * v[1]
    rim = rover.wheel_radius * m.wheel_speed
    direction = np.where(rim + v_long >= 0, 1.0, -1.0)
    vl, rm = direction * v_long, direction * rim
    slip = np.clip((rm - vl) / np.maximum(np.maximum(np.abs(rm), np.abs(vl)), v0), -1.0, 1 - 1e-9)
    alpha = np.arctan2(v_lat, np.maximum(np.abs(v_long), v0))
    return slip, alpha, steer, direction


def speed_profile(ds, limit, start_speed: float, accel: float, brake: float) -> np.ndarray:
    """The forward-backward pass (docs/model.md R2): speeds (m/s) at samples ``ds`` (m) apart
    that stay under ``limit`` (one per sample), start at ``start_speed`` (at most the first
    limit) and change by at most ``accel`` forward and ``brake`` backward (m/s^2):
    v_i^2 <= v_(i-1)^2 + 2 accel ds and v_i^2 <= v_(i+1)^2 + 2 brake ds."""
    v = np.array(limit, dtype=np.float64)
    v[0] = min(v[0], start_speed)
    for i in range(1, len(v)):  # accelerate
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * accel * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):  # brake
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * brake * ds[i]))
    return v


class Reference:
    """A polyline traversed on a time schedule: ``waypoints`` (N, 2) m at ``times`` (N,) s.

    A schedule timed by a speed profile (:func:`terramj.trajectory.timed_reference`) also
    carries ``speed``, the scheduled speed at each waypoint, and ``speed_limit``, the path's
    own limit there (curvature and nominal speed, without the acceleration phases: what a
    governor may catch up to); both m/s, None otherwise.
    """

    def __init__(self, waypoints, times, speed=None, speed_limit=None):
        self.waypoints = np.asarray(waypoints, dtype=np.float64)
        self.times = np.asarray(times, dtype=np.float64)
        if self.waypoints.ndim != 2 or self.waypoints.shape[1] != 2 or len(self.waypoints) < 2:
            raise ValueError("waypoints must be an (N >= 2) x 2 array")
        if self.times.shape != (len(self.waypoints),) or np.any(np.diff(self.times) <= 0):
            raise ValueError("times must be increasing, one per waypoint")
        self.speed = None if speed is None else np.asarray(speed, dtype=np.float64)
        self.speed_limit = (
            None if speed_limit is None else np.asarray(speed_limit, dtype=np.float64)
        )

    @classmethod
    def from_path(
        cls,
        waypoints,
        speed: float,
        accel: float = 0.5,
        t0: float = 0.0,
        start_speed: float = 0.0,
        corner_gain: float = 2.0,
        samples_per_m: float = 2.0,
    ) -> Reference:
        """Retime a polyline with an acceleration-limited speed profile.

        Starts at ``start_speed``, accelerates and decelerates at ``accel`` (m/s^2) toward
        ``speed``, and slows at each corner of turning angle dtheta (rad) to
        speed / (1 + corner_gain dtheta); it ends at rest. The planner's schedule assumes
        the nominal speed from t0 on; a rover at rest, or one at a sharp corner on loose sand,
        cannot follow that, so the closed loop follows this schedule instead.
        """
        if not (speed > 0 and accel > 0 and start_speed >= 0):
            raise ValueError("speed and accel must be > 0 and start_speed >= 0")
        pts = np.asarray(waypoints, dtype=np.float64)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 1e-9])
        pts = pts[keep]
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        n = max(int(arc[-1] * samples_per_m), 2)
        s = np.unique(np.concatenate([arc, np.linspace(0.0, arc[-1], n)]))
        limit = np.full(s.shape, float(speed))
        heading = np.arctan2(np.diff(pts[:, 1]), np.diff(pts[:, 0]))
        for k in range(1, len(pts) - 1):
            turn = abs(math.remainder(heading[k] - heading[k - 1], 2 * math.pi))
            limit[np.searchsorted(s, arc[k])] = speed / (1.0 + corner_gain * turn)
        limit[-1] = 0.0
        v = np.maximum(
            speed_profile(np.diff(s), limit, min(start_speed, speed), accel, accel), 0.05
        )
        dt = np.diff(s) / (0.5 * (v[1:] + v[:-1]))
        times = t0 + np.concatenate([[0.0], np.cumsum(dt)])
        xy = np.stack([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])], axis=1)
        return cls(xy, times)

    @property
    def end_time(self) -> float:
        return float(self.times[-1])

    def position(self, t):
        t = np.asarray(t, dtype=np.float64)
        return np.stack(
            [
                np.interp(t, self.times, self.waypoints[:, 0]),
                np.interp(t, self.times, self.waypoints[:, 1]),
            ],
            axis=-1,
        )

    def velocity(self, t: float) -> np.ndarray:
        if t < self.times[0] or t >= self.times[-1]:
            return np.zeros(2)
        k = int(np.searchsorted(self.times, t, side="right") - 1)
        return (self.waypoints[k + 1] - self.waypoints[k]) / (self.times[k + 1] - self.times[k])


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
        from terramj.mobility import useful_slip
        from terramj.soil import get as get_soil
        from terramj.terramechanics import contact_at_load

        soil = get_soil(soil)
        rear = rover.static_wheel_load[1]
        s_star = useful_slip(soil, rover.wheel, rear)
        hold = contact_at_load(soil, rover.wheel, rear, s_star).torque
        return cls(peak_slip=s_star, hold_torque=max(hold, 0.0))


class Controller:
    """Base class: outer tracking-point loop, motor conversion, shared state."""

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
        self.reset_inner()

    def __call__(self, m: Measurement) -> np.ndarray:
        """Normalized rear motor commands [left, right] in [-1, 1]."""
        if self.reference is None:
            raise RuntimeError("call reset(reference) before using the controller")
        desired = self.desired_speed_and_yaw_rate(m)
        self.desired = desired
        rate = self._desired_derivative(desired)
        wanted = self.inner(m, desired, rate)
        torque = self.limit_slip(self.allocate(wanted, m), m)
        self.saturated = bool(np.any(np.abs(torque - wanted) > 1e-9))
        rover = self.rover
        action = np.array(
            [
                rover.motor_action(torque[0], m.wheel_speed[0]),
                rover.motor_action(torque[1], m.wheel_speed[1]),
            ]
        )
        return np.clip(action, -1.0, 1.0)

    def set_soil(self, soil) -> None:
        """The soil the traction control assumes (the survey soil, then the online estimate):
        its useful peak slip and the wheel torque that holds it (docs/model.md, K1)."""
        self.traction = TractionLimit.for_soil(soil, self.rover)

    def limit_slip(self, torque: np.ndarray, m: Measurement) -> np.ndarray:
        """Traction control: a driving wheel's torque is capped so its slip stays at the peak.

        K1: the cap is the torque the soil takes at the useful peak slip s* (from the wheel
        model at the wheel's share of the load), plus a wheel-speed feedback
        k (omega* - omega) with omega* = max(v, v0) / (R (1 - s*)), the spin rate of slip s*
        at the wheel centre's speed v. A wheel spinning faster than omega* gets less than the
        holding torque and slows to s*; one below it may take more and spin up. Braking
        torque is not limited.
        """
        tc = self.traction
        rover = self.rover
        v = _wheel_centre_velocity(m, rover)[0, :2]  # the driven wheels, forward
        direction = np.where(m.wheel_speed[:2] >= 0.0, 1.0, -1.0)
        speed = np.maximum(direction * v, tc.min_speed)
        omega_star = speed / (rover.wheel_radius * (1.0 - tc.peak_slip))
        cap = tc.hold_torque + tc.gain * (omega_star - direction * m.wheel_speed[:2])
        cap = np.maximum(cap, 0.0) / rover.gear_ratio  # at the motor
        driving = torque * direction > 0
        return np.where(driving, direction * np.minimum(np.abs(torque), cap), torque)

    def allocate(self, torque: np.ndarray, m: Measurement) -> np.ndarray:
        """Fit (T_l, T_r) into the motors' limits at their speeds, yaw first.

        Each motor can give T in [-T_s, T_s] - k_e eta omega. The differential part
        u2 = T_r - T_l (steering) is kept as far as the limits allow, up to one stall torque
        (one wheel at full torque, the other at none, not reversed), then the common part u1
        takes what is left: with both motors saturated, the rover turns rather than speeds up.
        """
        rover = self.rover
        lo, hi = rover.motor_torque_range(m.wheel_speed[:2])
        u1, u2 = torque[0] + torque[1], torque[1] - torque[0]
        # T_l = (u1 - u2)/2 in [lo_l, hi_l], T_r = (u1 + u2)/2 in [lo_r, hi_r]
        u2_lo = max(lo[1] - hi[0], -rover.motor_stall_torque)
        u2_hi = min(hi[1] - lo[0], rover.motor_stall_torque)
        u2 = float(np.clip(u2, u2_lo, u2_hi))
        u1_lo = max(2 * lo[0] + u2, 2 * lo[1] - u2)
        u1_hi = min(2 * hi[0] + u2, 2 * hi[1] - u2)
        u1 = float(np.clip(u1, u1_lo, max(u1_lo, u1_hi)))
        return self.split(u1, u2)

    # --- outer loop --------------------------------------------------------------------
    def tracking_error(self, m: Measurement) -> np.ndarray:
        return self.reference.position(m.t) - m.tracking_point(self.rover.tracking_offset)

    def _bounded_error(self, m: Measurement) -> np.ndarray:
        """Tracking error saturated at ``max_error`` m: far behind its reference, the rover
        heads for it instead of turning hard at every small change of direction."""
        e = self.tracking_error(m)
        norm = float(np.linalg.norm(e))
        return e if norm <= self.max_error else e * (self.max_error / norm)

    def desired_speed_and_yaw_rate(self, m: Measurement) -> np.ndarray:
        """(v_x, r) that drive the tracking point onto the reference (E18-E19 inverted)."""
        v_ref = self.reference.velocity(m.t)
        p_dot = v_ref + self.k_position * self._bounded_error(m)
        c, s = math.cos(m.heading), math.sin(m.heading)
        vx = c * p_dot[0] + s * p_dot[1]
        # E25's reading of E18-E19 with E15 (v_y = d r, no skid): P'_lat = (d + d_o) r
        r = (-s * p_dot[0] + c * p_dot[1]) / (self.rover.rear_axle + self.rover.tracking_offset)
        vmax = min(self.max_speed, float(np.linalg.norm(v_ref)) + self.catch_up_speed)
        return np.array(
            [np.clip(vx, -vmax, vmax), np.clip(r, -self.max_yaw_rate, self.max_yaw_rate)]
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
