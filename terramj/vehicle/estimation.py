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

import numba
import numpy as np

from terramj.physics.soil import PARAM_FIELDS, Soil
from terramj.physics.terramechanics import DEFAULT_POINTS, forces_into, gauss_legendre
from terramj.util.small import clip, np_maximum, np_minimum, py_max, py_min
from terramj.vehicle.rover import GRAVITY, ROVER, RoverParams
from terramj.vehicle.sensing import wheel_kinematics

__all__ = ["SoilEstimator", "DisturbanceEstimator", "wheel_loads", "CG_HEIGHT"]

CG_HEIGHT = (
    ROVER.cg_height
)  # m above the ground (RoverParams; tests/test_rover.py ties it to the MJCF)


def wheel_loads(m, rover: RoverParams = ROVER) -> np.ndarray:
    """Quasi-static wheel loads (N) with longitudinal and lateral load transfer."""
    front, rear = rover.static_wheel_load
    out = np.empty(4)
    _loads_into(
        out,
        m.acceleration[0],
        m.acceleration[1],
        rover.mass,
        rover.front_axle + rover.rear_axle,
        rover.half_track,
        rover.front_axle,
        rover.rear_axle,
        front,
        rear,
        rover.mass * GRAVITY,
    )
    return out


@numba.njit(cache=True, nogil=True)
def _loads_into(
    out, ax, ay, mass, wheelbase, half_track, front_axle, rear_axle, front, rear, weight
):
    dx = mass * ax * CG_HEIGHT / wheelbase / 2  # per wheel
    dy_front = mass * ay * CG_HEIGHT / (2 * half_track) * rear_axle / wheelbase
    dy_rear = mass * ay * CG_HEIGHT / (2 * half_track) * front_axle / wheelbase
    out[0] = rear + dx - dy_rear
    out[1] = rear + dx + dy_rear
    out[2] = front - dx - dy_front
    out[3] = front - dx + dy_front
    floor = 0.05 * weight / 4
    for i in range(4):
        out[i] = np_maximum(out[i], floor)


_N, _C = PARAM_FIELDS.index("n"), PARAM_FIELDS.index("c")


class _WheelModel:
    """The buffers of the estimators' wheel-kernel calls: the prior soil's rows (n and c
    written per call), the forces out, the quadrature and the wheel (``forces_into``, the
    same kernel and quadrature as ``wheel_forces`` without its per-call validation:
    sinkage, slip and slip angle come clipped to the model's range)."""

    def __init__(self, prior: Soil, rover: RoverParams, variants: int, wheels: int = 4):
        self.rows = np.repeat(prior.params(), variants * wheels, axis=0)
        self.out = np.empty((variants * wheels, 4))
        self.x, self.w = gauss_legendre(DEFAULT_POINTS)
        self.radius, self.width = rover.wheel.radius, rover.wheel.width
        #: the kernel step's last arguments: rows, out, x, w, radius, width
        self.buffers = (self.rows, self.out, self.x, self.w, self.radius, self.width)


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
        # the residuals at theta and at its two finite-difference steps, in one evaluation,
        # and the filter's step: one compiled call
        model = self._model
        self.theta, self.P = _filter_step(
            self.theta,
            self.P,
            self.Q,
            self._offsets,
            self._steps,
            h,
            slip,
            loads,
            torque_meas,
            bool(use_torque),
            self._Rm[bool(use_torque)],
            self.torque_scale,
            *model.buffers,
        )


@numba.njit(cache=True, nogil=True)
def _filter_step(
    theta,
    P,
    Q,
    offsets,
    steps,
    h,
    slip,
    loads,
    torque_meas,
    use_torque,
    Rm,
    scale,
    rows,
    out,
    x,
    w,
    radius,
    width,
):
    """X1's damped Gauss-Newton step of (theta, P): the residuals of the vertical balance (and
    the axle torques, ``use_torque``) at theta and at its two finite-difference steps (the
    wheel kernel on the 3 x 4 wheels), their Jacobian, the gain and the update. numpy's
    expressions of the same shapes (their matrix products and solve call the same BLAS and
    LAPACK routines), so the same bits."""
    thetas = theta + offsets
    k, wheels = thetas.shape[0], h.shape[0]
    for v in range(k):
        for i in range(wheels):
            rows[v * wheels + i, _N] = thetas[v, 0]
            rows[v * wheels + i, _C] = np_maximum(thetas[v, 1], 0.0)
    n = k * wheels
    sinkage, slips, angles = np.empty(n), np.empty(n), np.zeros(n)
    for v in range(k):
        sinkage[v * wheels : (v + 1) * wheels] = h
        slips[v * wheels : (v + 1) * wheels] = slip
    forces_into(out, sinkage, slips, angles, rows, radius, width, x, w)
    f = out.reshape(k, wheels, 4)
    cols = wheels + (2 if use_torque else 0)
    r = np.empty((k, cols))
    for v in range(k):
        for i in range(wheels):
            r[v, i] = (f[v, i, 2] - loads[i]) / loads[i]
        if use_torque:
            for j in range(2):
                r[v, wheels + j] = (f[v, j, 3] - torque_meas[j]) / scale
    r0 = r[0]
    J = ((r[1:] - r0) / steps.reshape(-1, 1)).T
    P = P + Q
    S = J @ P @ J.T + Rm
    K = P @ J.T @ np.linalg.solve(S, np.eye(cols))
    delta = -K @ r0
    delta[0] = py_min(py_max(delta[0], -0.1), 0.1)
    theta = theta + delta
    theta[0] = py_min(py_max(theta[0], 0.2), 3.0)
    theta[1] = py_min(py_max(theta[1], 0.0), 2e4)
    return theta, (np.eye(2) - K @ J) @ P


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
        model = self._model
        _disturbance_step(
            self.force,
            self.alpha,
            self.soil.theta,
            h,
            slip,
            alpha,
            steer,
            direction,
            rover.mass,
            np.asarray(m.acceleration, dtype=np.float64),
            *model.buffers,
        )
        return self.force.copy()


@numba.njit(cache=True, nogil=True)
def _disturbance_step(
    force,
    gain,
    theta,
    h,
    slip,
    alpha,
    steer,
    direction,
    mass,
    accel,
    rows,
    out,
    x,
    w,
    radius,
    width,
):
    """X3's filtered force (in place): the soil forces of each wheel at theta = (n, c),
    turned by its steering angle and summed, subtracted from m a_meas."""
    wheels = h.shape[0]
    for i in range(wheels):
        rows[i, _N] = theta[0]
        rows[i, _C] = np_maximum(theta[1], 0.0)
    angles = np.empty(wheels)
    for i in range(wheels):
        angles[i] = np_minimum(np_maximum(alpha[i], -1.5), 1.5)
    forces_into(out, h, slip, angles, rows, radius, width, x, w)
    along = 0.0  # numpy's sum of four: in order, from 0.0
    across = 0.0
    for i in range(wheels):
        fx, fy = direction[i] * out[i, 0], out[i, 1]
        c, s = np.cos(steer[i]), np.sin(steer[i])
        along += c * fx - s * fy
        across += s * fx + c * fy
    force[0] += gain * (mass * accel[0] - along - force[0])
    force[1] += gain * (mass * accel[1] - across - force[1])
