"""Online estimation from what the rover measures: soil n and c, and the external disturbance
(docs/model.md X1-X3).

Inputs are ``Measurement`` fields only: motor torques, wheel spin rates,
body velocity, yaw rate, IMU acceleration, caster steering angles and wheel sinkage. The soil
model's form is known (Bekker / Wong-Reece, ``terramechanics``), and so are its moduli kc and
kphi, friction angle phi and shear modulus K. They come from a prior soil survey, such as a
bevameter test: this is the one assumption. The sinkage exponent n and the cohesion c start
from generic guesses and are estimated.

:class:`SoilEstimator`: a damped Gauss-Newton filter (an extended Kalman filter with a random
walk on theta = (n, c)) on the residuals of each wheel's

  * vertical balance: fz(h_i, S_i; n, c) = W_i, with W_i the quasi-static wheel load from the
    rover's geometry and the measured acceleration (load transfer, C.G. height 0.316 m);
  * axle torque, on the driven wheels: torque(h_i, S_i; n, c) = eta T_i - I_w omega_i',
    with T_i the motor torque and omega_i' a filtered finite difference of the wheel speed.

The Jacobian comes from finite differences of ``wheel_forces``, and each update moves n by at
most 0.1 (the pressure depends exponentially on n). Cohesion is weakly observable: on
seed_sand, c = 204 Pa is about 3 % of the shear strength c + sigma tan(phi) under a wheel.

:class:`DisturbanceEstimator`: the external force at the C.G. is what the measured
acceleration leaves unexplained by the soil forces, predicted by the same model with the
current (n, c) at each wheel's measured sinkage, slip and slip angle:
F_hat = m a_meas - sum_i R(delta_i) f_i, in the body frame, low-pass filtered (0.2 s).
"""

from __future__ import annotations

import numpy as np

from terramj.physics.soil import PARAM_FIELDS, Soil
from terramj.physics.terramechanics import DEFAULT_POINTS, forces_into, gauss_legendre
from terramj.util.small import clip
from terramj.vehicle.rover import GRAVITY, ROVER, RoverParams
from terramj.vehicle.sensing import wheel_kinematics

__all__ = ["SoilEstimator", "DisturbanceEstimator", "wheel_loads", "CG_HEIGHT"]

CG_HEIGHT = (
    ROVER.cg_height
)  # m above the ground (RoverParams; tests/test_rover.py ties it to the MJCF)


def wheel_loads(m, rover: RoverParams = ROVER) -> np.ndarray:
    """Quasi-static wheel loads (N) with longitudinal and lateral load transfer."""
    front, rear = rover.static_wheel_load
    wheelbase = rover.front_axle + rover.rear_axle
    weight = rover.mass * GRAVITY
    dx = rover.mass * m.acceleration[0] * CG_HEIGHT / wheelbase / 2  # per wheel
    dy_front = (
        rover.mass
        * m.acceleration[1]
        * CG_HEIGHT
        / (2 * rover.half_track)
        * rover.rear_axle
        / wheelbase
    )
    dy_rear = (
        rover.mass
        * m.acceleration[1]
        * CG_HEIGHT
        / (2 * rover.half_track)
        * rover.front_axle
        / wheelbase
    )
    loads = np.array(
        [rear + dx - dy_rear, rear + dx + dy_rear, front - dx - dy_front, front - dx + dy_front]
    )
    return np.maximum(loads, 0.05 * weight / 4)  # np.clip's lower bound


_N, _C = PARAM_FIELDS.index("n"), PARAM_FIELDS.index("c")


class _WheelModel:
    """``wheel_forces`` of the prior soil at several (n, c) in one kernel call: the estimators'
    per-step evaluations (the same kernel and quadrature, without the per-call validation:
    sinkage, slip and slip angle come clipped to the model's range)."""

    def __init__(self, prior: Soil, rover: RoverParams, variants: int, wheels: int = 4):
        self.rows = np.repeat(prior.params(), variants * wheels, axis=0)
        self.out = np.empty((variants * wheels, 4))
        self.inputs = np.empty((3, variants, wheels))  # sinkage, slip, slip angle per variant
        self.x, self.w = gauss_legendre(DEFAULT_POINTS)
        self.variants, self.wheels = variants, wheels
        self.radius, self.width = rover.wheel.radius, rover.wheel.width

    def forces(self, thetas, sinkage, slip, slip_angle) -> np.ndarray:
        """(variants, wheels, 4) of (fx, fy, fz, torque) for each theta = (n, c) row."""
        k, w = self.variants, self.wheels
        thetas = np.asarray(thetas, dtype=np.float64).reshape(k, 2)
        rows = self.rows.reshape(k, w, -1)
        rows[:, :, _N] = thetas[:, :1]
        rows[:, :, _C] = np.maximum(thetas[:, 1:], 0.0)
        inputs = self.inputs
        inputs[0], inputs[1], inputs[2] = sinkage, slip, slip_angle
        forces_into(
            self.out,
            inputs[0].reshape(-1),
            inputs[1].reshape(-1),
            inputs[2].reshape(-1),
            self.rows,
            self.radius,
            self.width,
            self.x,
            self.w,
        )
        return self.out.reshape(k, self.wheels, 4)


class SoilEstimator:
    """Online (n, c) estimate; ``prior``: the survey soil (kc, kphi, phi, K, a0, a1 are used)."""

    def __init__(
        self,
        prior: Soil,
        n0: float = 0.8,
        c0: float = 1000.0,
        rover: RoverParams = ROVER,
        dt: float = 0.02,
        torque_scale: float = 2.0,
        load_noise: float = 0.03,
        torque_noise: float = 1.0,
        walk=(1e-4, 1e2),
        min_speed: float = 0.3,
    ):
        self.prior, self.rover, self.dt = prior, rover, dt
        self.theta = np.array([n0, c0], dtype=np.float64)
        self.P = np.diag([0.5**2, 2000.0**2])
        self.Q = np.diag(walk)
        self.torque_scale = torque_scale
        self.R_load, self.R_torque = load_noise**2, (torque_noise / torque_scale) ** 2
        self.min_speed = min_speed
        self._last_speed = None
        self._accel = np.zeros(2)
        self._model = _WheelModel(prior, rover, variants=3)  # theta and its two steps
        # the finite-difference steps of (n, c), theta's offsets for the three evaluations,
        # and the measurement covariances with and without the torque rows
        self._steps = np.array([1e-4, 1.0])
        self._offsets = np.vstack([np.zeros(2), np.diag(self._steps)])
        self._Rm = {
            use: np.diag([self.R_load] * 4 + ([self.R_torque] * 2 if use else []))
            for use in (False, True)
        }
        self._eye = {k: np.eye(k) for k in (2, 4, 6)}
        self.kinematics = (None, None)  # (measurement, wheel_kinematics of it): the last

    @property
    def n(self) -> float:
        return float(self.theta[0])

    @property
    def c(self) -> float:
        return float(self.theta[1])

    def update(self, m) -> None:
        rover = self.rover
        speed = m.wheel_speed[:2]
        if self._last_speed is not None:
            raw = (speed - self._last_speed) / self.dt
            self._accel += (self.dt / (0.1 + self.dt)) * (raw - self._accel)
        self._last_speed = speed.copy()
        h = clip(m.sinkage, 0.0, 0.95 * rover.wheel_radius)
        if (h <= 0.0).any():
            return
        kinematics = wheel_kinematics(m, rover)
        self.kinematics = (m, kinematics)
        slip, _, _, direction = kinematics
        loads = wheel_loads(m, rover)
        use_torque = abs(m.velocity[0]) > self.min_speed
        torque_meas = direction[:2] * (
            rover.gear_ratio * m.motor_torque - rover.wheel_inertia * self._accel
        )
        # the residuals at theta and at its two finite-difference steps, in one evaluation
        steps = self._steps
        thetas = self.theta + self._offsets
        f = self._model.forces(thetas, h, slip, 0.0)
        r = (f[:, :, 2] - loads) / loads
        if use_torque:
            r = np.concatenate((r, (f[:, :2, 3] - torque_meas) / self.torque_scale), axis=1)
        r0 = r[0]
        J = ((r[1:] - r0) / steps[:, None]).T
        Rm = self._Rm[bool(use_torque)]
        P = self.P + self.Q
        S = J @ P @ J.T + Rm
        K = P @ J.T @ np.linalg.solve(S, self._eye[len(r0)])
        delta = -K @ r0
        delta[0] = min(max(float(delta[0]), -0.1), 0.1)
        self.theta = self.theta + delta
        self.theta[0] = min(max(float(self.theta[0]), 0.2), 3.0)
        self.theta[1] = min(max(float(self.theta[1]), 0.0), 2e4)
        self.P = (self._eye[2] - K @ J) @ P


class DisturbanceEstimator:
    """External force at the C.G. (body frame, N) from acceleration minus predicted soil forces."""

    def __init__(
        self,
        soil_estimator: SoilEstimator,
        rover: RoverParams = ROVER,
        dt: float = 0.02,
        time_constant: float = 0.2,
    ):
        self.soil, self.rover, self.dt = soil_estimator, rover, dt
        self.alpha = dt / (time_constant + dt)
        self.force = np.zeros(2)
        self._model = _WheelModel(soil_estimator.prior, rover, variants=1)

    def update(self, m) -> np.ndarray:
        rover = self.rover
        h = clip(m.sinkage, 0.0, 0.95 * rover.wheel_radius)
        seen, kinematics = self.soil.kinematics  # the soil estimator's of this measurement
        if seen is not m or self.soil.rover is not rover:
            kinematics = wheel_kinematics(m, rover)
        slip, alpha, steer, direction = kinematics
        theta = (self.soil.n, self.soil.c)
        f = self._model.forces(theta, h, slip, clip(alpha, -1.5, 1.5))[0]
        fx, fy = direction * f[:, 0], f[:, 1]
        c, s = np.cos(steer), np.sin(steer)
        total = np.array([np.sum(c * fx - s * fy), np.sum(s * fx + c * fy)])
        raw = rover.mass * np.asarray(m.acceleration) - total
        self.force += self.alpha * (raw - self.force)
        return self.force.copy()
