"""Online estimators on synthetic data with known parameters, and in the closed loop."""

import math

import numpy as np
import pytest

from terramj.control import Measurement
from terramj.physics.soil import PRESETS
from terramj.physics.terramechanics import static_sinkage, wheel_forces
from terramj.vehicle.estimation import DisturbanceEstimator, SoilEstimator, wheel_loads
from terramj.vehicle.rover import ROVER


def _synthetic(soil, slip, speed=2.0, force=(0.0, 0.0)):
    """Steady straight driving: consistent sinkage, wheel speeds, motor torques, IMU."""
    m0 = Measurement(
        t=0.0,
        position=np.zeros(2),
        heading=0.0,
        velocity=np.array([speed, 0.0]),
        yaw_rate=0.0,
        wheel_speed=np.zeros(4),
        motor_torque=np.zeros(2),
        sinkage=np.zeros(4),
        acceleration=np.zeros(2),
    )
    loads = wheel_loads(m0)
    slips = np.array([slip, slip, -0.04, -0.04])
    h = np.array([static_sinkage(soil, ROVER.wheel, w, s) for w, s in zip(loads, slips)])
    f = wheel_forces(soil, ROVER.wheel, h, slips)
    rim = np.where(slips >= 0, speed / (1 - slips), speed * (1 + slips))
    accel = (f.fx.sum() + force[0]) / ROVER.mass, (f.fy.sum() + force[1]) / ROVER.mass
    return Measurement(
        t=0.0,
        position=np.zeros(2),
        heading=0.0,
        velocity=np.array([speed, 0.0]),
        yaw_rate=0.0,
        wheel_speed=rim / ROVER.wheel_radius,
        motor_torque=f.torque[:2] / ROVER.gear_ratio,
        sinkage=h,
        acceleration=np.array(accel),
    )


@pytest.mark.parametrize("n,c", [(1.1, 204.0), (0.8, 1500.0), (1.5, 800.0)])
def test_soil_estimator_recovers_n_and_c_on_synthetic_data(n, c):
    truth = PRESETS["seed_sand"].replace(n=n, c=c)
    est = SoilEstimator(truth.replace(n=1.0, c=500.0))  # the survey prior: n, c unknown
    for k in range(300):
        est.update(_synthetic(truth, slip=0.2 + 0.2 * np.sin(0.05 * k)))
    assert est.n == pytest.approx(n, rel=0.01)
    assert est.c == pytest.approx(c, rel=0.1)


def test_disturbance_estimator_recovers_a_known_force():
    soil = PRESETS["seed_sand"]
    est = SoilEstimator(soil)
    est.theta[:] = (soil.n, soil.c)
    dist = DisturbanceEstimator(est)
    force = np.array([0.0, 120.0])
    for _ in range(100):
        out = dist.update(_synthetic(soil, 0.3, force=force))
    np.testing.assert_allclose(out, force, atol=1.0)


@pytest.mark.slow
def test_estimates_in_the_closed_loop(closed_loop):
    est = closed_loop.metrics["estimates"]
    assert est["n"]["final"] == pytest.approx(est["n"]["true"], rel=0.05)
    # n converges within 5 s of the start: within 5 % from then on, but for brief
    # excursions while the push shoves the rover about (at most 1 % of the samples)
    log = closed_loop.log
    off = np.abs(log["n_hat"] / est["n"]["true"] - 1) > 0.05
    after = log["t"] >= 5.0
    assert off[after].mean() < 0.01
    # the README: within +-10 % of the peak force on 97.5-97.6 % of the samples (seeds 0-4)
    assert est["disturbance_band_fraction"] >= 0.95


# --- the compiled per-step arithmetic against numpy's expressions (a second method) -----
def _numpy_kinematics(m, rover=ROVER, v0=0.1):
    """wheel_kinematics as numpy expressions on the four wheels (as it was written)."""
    from terramj.physics.stresses import slip_terms
    from terramj.vehicle.sensing import wheel_centre_velocity

    v = wheel_centre_velocity(m, rover)
    steer = np.concatenate((np.zeros(2), m.steer))
    c, s = np.cos(steer), np.sin(steer)
    v_long = c * v[0] + s * v[1]
    v_lat = -s * v[0] + c * v[1]
    rim = rover.wheel_radius * m.wheel_speed
    direction = np.where(rim + v_long >= 0, 1.0, -1.0)
    slip_velocity, reference = slip_terms(rim, v_long)
    slip = np.clip(direction * slip_velocity / np.maximum(reference, v0), -1.0, 1 - 1e-9)
    # atan2 element by element, the C library's (numpy's own on processors without AVX-512)
    alpha = np.vectorize(math.atan2, otypes=[np.float64])(v_lat, np.maximum(np.abs(v_long), v0))
    return slip, alpha, steer, direction


def _numpy_filter_step(est, h, slip, loads, torque_meas, use_torque):
    """X1's step as numpy expressions (as it was written): (theta, P) after it."""
    from terramj.physics.soil import PARAM_FIELDS
    from terramj.physics.terramechanics import DEFAULT_POINTS, forces_into, gauss_legendre

    thetas = est.theta + est._offsets
    rows = np.repeat(est.prior.params(), 12, axis=0).reshape(3, 4, -1)
    rows[:, :, PARAM_FIELDS.index("n")] = thetas[:, :1]
    rows[:, :, PARAM_FIELDS.index("c")] = np.maximum(thetas[:, 1:], 0.0)
    inputs = np.empty((3, 3, 4))
    inputs[0], inputs[1], inputs[2] = h, slip, 0.0
    out = np.empty((12, 4))
    wheel = est.rover.wheel
    x, w = gauss_legendre(DEFAULT_POINTS)
    forces_into(out, *inputs.reshape(3, -1), rows.reshape(12, -1), wheel.radius, wheel.width, x, w)
    f = out.reshape(3, 4, 4)
    r = (f[:, :, 2] - loads) / loads
    if use_torque:
        r = np.concatenate((r, (f[:, :2, 3] - torque_meas) / est.torque_scale), axis=1)
    r0 = r[0]
    J = ((r[1:] - r0) / est._steps[:, None]).T
    P = est.P + est.Q
    S = J @ P @ J.T + est._Rm[bool(use_torque)]
    K = P @ J.T @ np.linalg.solve(S, np.eye(len(r0)))
    delta = -K @ r0
    delta[0] = min(max(float(delta[0]), -0.1), 0.1)
    theta = est.theta + delta
    theta[0] = min(max(float(theta[0]), 0.2), 3.0)
    theta[1] = min(max(float(theta[1]), 0.0), 2e4)
    return theta, (np.eye(2) - K @ J) @ P


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b))


def test_compiled_kinematics_and_loads_give_numpy_s_bits():
    """The compiled wheel kinematics and wheel loads equal numpy's expressions to the last
    bit (the sign of zero included) on random measurements, at rest among them."""
    from types import SimpleNamespace

    from terramj.vehicle.sensing import wheel_kinematics

    rng = np.random.default_rng(0)
    for k in range(3000):
        scale = (1e-3, 0.1, 1.0, 3.0)[k % 4]
        m = SimpleNamespace(
            velocity=rng.normal(size=2) * scale,
            yaw_rate=float(rng.normal() * scale) if k % 9 else 0.0,
            wheel_speed=rng.normal(size=4) * scale * 5 if k % 7 else np.zeros(4),
            steer=rng.normal(size=2),
            acceleration=rng.normal(size=2) * scale * 10,
        )
        for got, want in zip(wheel_kinematics(m), _numpy_kinematics(m)):
            assert _same_bits(got, want)
        front, rear = ROVER.static_wheel_load
        base = ROVER.front_axle + ROVER.rear_axle
        dx = ROVER.mass * m.acceleration[0] * ROVER.cg_height / base / 2
        dy = ROVER.mass * m.acceleration[1] * ROVER.cg_height / (2 * ROVER.half_track)
        dyf, dyr = dy * ROVER.rear_axle / base, dy * ROVER.front_axle / base
        want = [rear + dx - dyr, rear + dx + dyr, front - dx - dyf, front - dx + dyf]
        want = np.maximum(want, 0.05 * (ROVER.mass * 9.81) / 4)
        assert _same_bits(wheel_loads(m), want)


@pytest.mark.parametrize("use_torque", [False, True])
def test_compiled_filter_step_gives_numpy_s_bits(use_torque):
    """X1's compiled step (the wheel kernel on 3 x 4 wheels, the Jacobian, the gain, the
    update of theta and P) equals numpy's expressions to the last bit, along 40 steps on
    measurements of a drive on LETE sand."""
    from terramj.vehicle.estimation import _filter_step

    soil = PRESETS["lete_sand"]
    est = SoilEstimator(soil)
    rng = np.random.default_rng(1)
    for _ in range(40):
        h = rng.uniform(0.005, 0.06, 4)
        slip = rng.uniform(-0.3, 0.8, 4)
        loads = rng.uniform(50.0, 150.0, 4)
        torque = rng.uniform(-5.0, 15.0, 2)
        want = _numpy_filter_step(est, h, slip, loads, torque, use_torque)
        model = est._model
        got = _filter_step(
            est.theta, est.P, est.Q, est._offsets, est._steps, h, slip, loads, torque,
            use_torque, est._Rm[use_torque], est.torque_scale, model.rows, model.out,
            model.x, model.w, model.radius, model.width,
        )  # fmt: skip
        assert _same_bits(got[0], want[0]) and _same_bits(got[1], want[1])
        est.theta, est.P = got
    assert est.theta[0] != 0.8  # the filter moved: the comparison covered real steps


def test_numpy_s_choices_on_floats_in_python_and_compiled_code():
    """``util.small.maximum``/``minimum`` (the controllers' scalar arithmetic) and their
    compiled forms ``np_maximum``/``np_minimum`` (the kernels') choose as numpy's ufuncs do
    on ties of signed zeros, nan and ordinary values."""
    import numba

    from terramj.util.small import maximum, minimum, np_maximum, np_minimum

    compiled = numba.njit(lambda a, b: (np_maximum(a, b), np_minimum(a, b)))
    values = (-0.0, 0.0, 1.0, -2.5, np.inf, -np.inf, np.nan)
    for a in values:
        for b in values:
            want = np.maximum(a, b), np.minimum(a, b)
            for got in (compiled(a, b), (maximum(a, b), minimum(a, b))):
                assert _same_bits(got[0], want[0]) and _same_bits(got[1], want[1])
