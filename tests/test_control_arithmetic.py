"""The inner loops' compiled bases and float arithmetic against numpy's expressions of the
same equations (docs/model.md K5-K7), to the last bit: the closed loop's results must not
change where they replace numpy. The exponential in numpy's expressions is the C library's
(``_exp``): numpy's own vectorized exp differs from it in the last bit on processors with
AVX-512, where the compiled code, like numpy elsewhere, calls the C library."""

import math

import numpy as np
import pytest

from terramj import tasks
from terramj.control import Reference, make
from terramj.control.approximators import (
    AdaptiveWeights,
    GaussianRBF,
    IntervalType2Fuzzy,
    MexicanHatWavelets,
    _pairwise_sum,
)
from terramj.control.sliding import _STATE_RANGE, EISMCRBF, Type2FuzzySMC
from terramj.util.small import norm as vector_norm
from terramj.vehicle.rover import ROVER
from terramj.vehicle.sensing import measure


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


#: exp element by element, the C library's (numpy's own on processors without AVX-512).
_exp = np.vectorize(math.exp, otypes=[np.float64])


# numpy's expressions of K6's bases and E39-E40's update ----------------------------------
def _rbf(b, z):
    d2 = np.sum((z[None, :] - b.centres) ** 2, axis=1)
    phi = _exp(-d2 / (2.0 * b.sigma**2))
    return phi / max(phi.sum(), 1e-12)


def _wavelets(b, z):
    u2 = np.sum(((z[None, :] - b.centres) / b.dilation) ** 2, axis=1)
    psi = (1.0 - u2) * _exp(-0.5 * u2)
    return psi / max(np.abs(psi).sum(), 1e-12)


def _fuzzy(b, z):
    z = np.clip(z, -1.5, 1.5)
    lo_mean, hi_mean = b.means - b.spread, b.means + b.spread  # the memberships, K6
    g_lo = _exp(-0.5 * ((z[:, None] - lo_mean) / b.width) ** 2)
    g_hi = _exp(-0.5 * ((z[:, None] - hi_mean) / b.width) ** 2)
    inside = (z[:, None] >= lo_mean) & (z[:, None] <= hi_mean)
    upper, lower = np.where(inside, 1.0, np.maximum(g_lo, g_hi)), np.minimum(g_lo, g_hi)
    dims = np.arange(len(z))
    f_up = np.prod(upper[dims, b.rules], axis=1)
    f_lo = np.prod(lower[dims, b.rules], axis=1)
    return (f_up + f_lo) / max(np.sum(f_up + f_lo), 1e-12)


def _update(weights, W, phi, s, dt):
    W = W + dt * weights.theta * (np.outer(phi, s) - weights.nu * vector_norm(s) * W)
    norm = vector_norm(W)
    return W * (weights.w_max / norm) if norm > weights.w_max else W


def test_pairwise_sum_is_numpy_s_sum_at_every_length():
    rng = np.random.default_rng(0)
    for n in [*range(1, 300), 511, 512, 513, 1000, 4097]:
        for _ in range(5):
            a = rng.uniform(0.0, 1.0, n) * rng.uniform(0.0, 9.0, n)
            assert _pairwise_sum(a) == a.sum(), n


@pytest.mark.parametrize(
    "basis,numpy_form",
    [
        (GaussianRBF(4, 3), _rbf),
        (GaussianRBF(4, 4), _rbf),  # 256 neurons: numpy's sum splits in halves
        (GaussianRBF(2, 3), _rbf),
        (MexicanHatWavelets(4, 3), _wavelets),
        (MexicanHatWavelets(3, 4, dilation=0.7), _wavelets),
        (IntervalType2Fuzzy(2, 5), _fuzzy),
        (IntervalType2Fuzzy(3, 5), _fuzzy),
        (IntervalType2Fuzzy(2, 2), _fuzzy),  # 4 rules: numpy sums them in order
    ],
)
def test_each_basis_gives_numpy_s_bits(basis, numpy_form):
    rng = np.random.default_rng(1)
    dims = basis.centres.shape[1] if hasattr(basis, "centres") else basis.rules.shape[1]
    edges = [-1.5, 1.5, 0.0, -0.0, 1.0, -0.9, 1e-300, 40.0]  # the clip, ties, far away
    for k in range(1500):
        z = rng.normal(size=dims) * rng.choice([0.01, 0.5, 2.0, 10.0])
        if k < 4 * len(edges):
            z[k % dims] = edges[k // 4]
        assert _same(basis(z), numpy_form(basis, z)), z


def test_the_weight_update_and_its_projection_give_numpy_s_bits():
    rng = np.random.default_rng(2)
    for k in range(2000):
        weights = AdaptiveWeights(GaussianRBF(4, 3), theta=rng.uniform(0.1, 10.0))
        weights.w_max = [0.5, 20.0][k % 2]  # every other one projected
        weights.W[:] = rng.normal(size=weights.W.shape) * rng.uniform(0.0, 1.0)
        phi = rng.uniform(0.0, 1.0, 81)
        phi /= phi.sum()
        s = rng.normal(size=2) * rng.choice([0.01, 1.0, 100.0])
        expected = _update(weights, weights.W.copy(), phi, s, 0.02)
        weights.update(phi, s, 0.02)
        assert _same(weights.W, expected)


# numpy's expressions of K5 (E41 with E33 or the constant-plus-proportional law) and K7 --
def _sliding_inner(c, m, desired, desired_rate, state):
    """E41 as numpy arrays, with the controller's gains and its own copy of the state."""
    y = np.array([m.velocity[0], m.yaw_rate])
    e = y - desired
    if not c.saturated:
        state["integral"] += e * c.dt
    s = e + c.lam * state["integral"]
    if isinstance(c, Type2FuzzySMC):
        z = np.array([s[0], s[1]])
    else:
        z = np.array([e[0], e[1], m.velocity[0] - 3.0, m.yaw_rate]) / _STATE_RANGE
    basis = c.approximator.basis
    phi = {GaussianRBF: _rbf, MexicanHatWavelets: _wavelets, IntervalType2Fuzzy: _fuzzy}[
        type(basis)
    ](basis, z)
    d_hat = state["W"].T @ phi
    sat = np.clip(s / c.boundary, -1.0, 1.0)
    if isinstance(c, EISMCRBF):
        s1, s2, s3, s4 = c.sigma
        n_inf = max(abs(e[0]), abs(e[1]))
        a = np.abs(s)
        rho = (
            -s1 * n_inf * _exp(-s2 * a) * sat
            - s3 * n_inf * s * _exp(s1 * np.minimum(a, c.s_cap)) / s4
            - c.k * s
        )
    else:
        rho = -c.gain * sat - c.k * s
    a = np.array(c.rover.drift(m.velocity[0], m.yaw_rate))
    nu = desired_rate - a - c.lam * e - d_hat + rho
    u = nu / np.array([c.rover.b_speed, c.rover.b_yaw])
    if not c.saturated:
        state["W"] = _update(c.approximator, state["W"], phi, s, c.dt)
    return np.array([0.5 * (u[0] - u[1]), 0.5 * (u[0] + u[1])]), s


def _kinematic_inner(c, m, desired, desired_rate, state):
    """K7 as numpy arrays."""
    e = desired - np.array([m.velocity[0], m.yaw_rate])
    if not c.saturated:
        state["integral"] += e * c.dt
    a = np.array(c.rover.drift(m.velocity[0], m.yaw_rate))
    nu = desired_rate - a + c.kp * e + c.ki * state["integral"]
    u1, u2 = nu[0] / c.rover.b_speed, nu[1] / c.rover.b_yaw
    return np.array([0.5 * (u1 - u2), 0.5 * (u1 + u2)]), None


@pytest.mark.parametrize("name", ["eismc_rbf", "type2_fuzzy", "gwnn", "stanley", "kanayama"])
def test_the_inner_loop_gives_numpy_s_bits_on_a_driven_rover(name):
    """The controller drives the rover along a curve under a push; at every control step
    its inner loop's torques and sliding variables equal numpy's expressions of the same
    law with the same state, to the last bit (and the motors saturate on the way, so the
    anti-windup branch is taken too)."""
    env = tasks.load("rover", "drive", task_kwargs={"random": 3, "time_limit": 30.0})
    env.reset()
    physics = env.physics
    m = measure(physics)
    p0, psi = m.tracking_point(ROVER.tracking_offset), m.heading
    a = np.linspace(0.0, 3.0, 121)
    centre = p0 + 8.0 * np.array([-math.sin(psi), math.cos(psi)])
    path = np.stack([centre[0] + 8.0 * np.sin(psi + a), centre[1] - 8.0 * np.cos(psi + a)], 1)
    controller = make(name)
    controller.reset(Reference.from_path(path, 2.5, 0.5))
    sliding = hasattr(controller, "approximator")
    numpy_form = _sliding_inner if sliding else _kinematic_inner
    chassis = physics.model.name2id("chassis", "body")
    seen_saturated = 0
    for k in range(int(12.0 / controller.dt)):
        m = measure(physics)
        before = [controller.integral.copy()]
        if sliding:
            before.append(controller.approximator.W.copy())
        state = {"integral": before[0].copy(), "W": before[-1].copy()}
        desired = controller.desired_speed_and_yaw_rate(m)
        rate = controller._desired_rate.copy()
        expected, s = numpy_form(controller, m, desired, rate, state)
        got = controller.inner(m, desired, rate)
        assert _same(got, expected), k
        assert _same(controller.integral, state["integral"]), k
        if sliding:
            assert _same(controller.s, s) and _same(controller.approximator.W, state["W"]), k
            controller.approximator.W[:] = before[1]
        controller.integral[:] = before[0]  # then the whole step, as the loop runs it
        seen_saturated += controller.saturated
        physics.data.xfrc_applied[chassis, :3] = [0.0, 60.0 * math.sin(0.25 * k * 0.02), 0.0]
        env.step(controller(m))
    assert seen_saturated > 0


# numpy's expressions of K10's QP data (terramj.control.mpc before mpc_problem) -----------
def _np_targets(p_ref, heading, h, N):
    d = np.diff(p_ref, axis=0)
    step_len = np.linalg.norm(d, axis=1)
    psi_ref = np.empty(N + 1)
    last = heading
    for k in range(N + 1):
        if step_len[k] > 1e-6:
            last = heading + math.remainder(math.atan2(d[k, 1], d[k, 0]) - heading, 2 * math.pi)
        psi_ref[k] = last
    psi_ref = np.unwrap(psi_ref)
    target = np.zeros((N, 5))
    target[:, :2] = p_ref[1 : N + 1]
    target[:, 2] = psi_ref[1 : N + 1]
    target[:, 3] = (step_len[: N + 1] / h)[1 : N + 1]
    return target


def _np_linearization_points(z0, origin, times, heading, t_prev, z_prev, N, h):
    zbar = np.repeat(z0[None, :], N, axis=0)
    tp = t_prev + h * np.arange(N + 1)
    for j in range(5):
        zbar[:, j] = np.interp(times[:N], tp, z_prev[:, j])
    zbar[:, :2] -= origin
    zbar[0] = z0
    zbar[:, 2] = heading + np.unwrap(
        np.remainder(zbar[:, 2] - heading + math.pi, 2 * math.pi) - math.pi
    )
    return zbar


def _np_drift_and_jacobian(z, rover):
    D = rover.rear_axle + rover.tracking_offset
    k = rover.mass * rover.rear_axle * rover.wheel_radius**2
    psi, v, r = z[:, 2], z[:, 3], z[:, 4]
    c, s = np.cos(psi), np.sin(psi)
    a_v, a_r = rover.drift(v, r)
    f = np.stack([c * v - D * s * r, s * v + D * c * r, r, a_v, a_r], axis=1)
    J = np.zeros((len(z), 5, 5))
    J[:, 0, 2], J[:, 0, 3], J[:, 0, 4] = -s * v - D * c * r, c, -D * s
    J[:, 1, 2], J[:, 1, 3], J[:, 1, 4] = c * v - D * s * r, s, D * c
    J[:, 2, 4] = 1.0
    J[:, 3, 4] = 2 * k * r / rover.d2
    J[:, 4, 3], J[:, 4, 4] = -k * r / rover.d1, -k * v / rover.d1
    return f, J


def test_ieee_remainder_is_math_remainder():
    from terramj.control.mpc_problem import ieee_remainder

    rng = np.random.default_rng(4)
    y = 2 * math.pi
    x = [*rng.uniform(-60.0, 60.0, 20000), *(k * y / 2 for k in range(-9, 10)), 0.0, -0.0]
    x += [math.nextafter(y / 2, 0.0), math.nextafter(y / 2, 9.0), 1e-300, -1e-300]
    assert _same([ieee_remainder(v, y) for v in x], [math.remainder(v, y) for v in x])
    assert _same([ieee_remainder(v, 1.5) for v in x], [math.remainder(v, 1.5) for v in x])


def test_the_mpc_s_qp_data_give_numpy_s_bits():
    """K10's targets, linearization points, drift and Jacobian on random horizons (straight
    stretches, turns past +-pi, standing still, a reference ahead of the last prediction's
    times and behind them) equal numpy's expressions to the last bit."""
    from terramj.control import mpc_problem as problem

    rng = np.random.default_rng(5)
    N, h, rover = 15, 0.1, ROVER
    D = rover.rear_axle + rover.tracking_offset
    k_drift = rover.mass * rover.rear_axle * rover.wheel_radius**2
    for trial in range(600):
        heading = rng.uniform(-12.0, 12.0)
        turn = np.cumsum(rng.normal(0.0, [0.01, 0.3, 1.0][trial % 3], N + 2)) + heading
        step = rng.uniform(0.0, 0.4) * (trial % 7 != 0)  # every 7th stands still
        p_ref = np.cumsum(step * np.stack([np.cos(turn), np.sin(turn)], 1), axis=0)
        p_ref += rng.normal(0.0, 1.0, 2)
        assert _same(problem.targets(p_ref, heading, h, N), _np_targets(p_ref, heading, h, N)), (
            trial
        )
        z0 = np.array([0.0, 0.0, heading, rng.uniform(-1, 3), rng.normal()])
        z_prev = rng.normal(0.0, 2.0, (N + 1, 5))
        z_prev[:, 2] += heading + np.cumsum(rng.normal(0.0, 1.5, N + 1))
        t_now = rng.uniform(0.0, 50.0)
        times = t_now + h * np.arange(N + 2)
        t_prev = t_now - rng.choice([0.02, 0.0, 0.35, 2.0, -0.05])
        origin = rng.normal(0.0, 5.0, 2)
        args = (z0, origin, times, heading, t_prev, z_prev, N, h)
        zbar = problem.linearization_points(*args)
        assert _same(zbar, _np_linearization_points(*args)), trial
        f, J = problem.drift_and_jacobian(zbar, D, k_drift, rover.d1, rover.d2)
        f_np, J_np = _np_drift_and_jacobian(zbar, rover)
        assert _same(f, f_np) and _same(J, J_np), trial


def _np_constraints(c, m, J, offset, cap, direction):
    from terramj.vehicle.sensing import wheel_centre_velocity

    rover, N, h = c.rover, c.horizon, c.step
    Ts = rover.motor_stall_torque
    omega0 = m.wheel_speed[:2]
    v_wheel = wheel_centre_velocity(m, rover)[0, :2]
    rim = rover.wheel_radius * omega0
    slip = np.clip(1.0 - v_wheel / np.where(np.abs(rim) > 1e-6, rim, 1e-6), 0.0, 0.8)
    kemf = rover.motor_back_emf * rover.gear_ratio
    emf_gain = kemf / (rover.wheel_radius * (1.0 - slip))
    values = c._fixed.copy()
    ka, ja, ca = c._a_index.T
    values[c._a_entries] = -((ja == ca) + h * J[ka, ja, ca])
    values[c._emf_entries] = emf_gain[c._emf_wheel] * c._emf_factor
    values[c._dir_entries] = direction[c._dir_wheel]
    lo, hi = c._lo.copy(), c._hi.copy()
    lo[: N * 5] = hi[: N * 5] = offset.ravel()
    base = N * 5
    differential = Ts * (1.0 + c.pivot_share(m))
    lo[base : base + 2] = -Ts - kemf * omega0
    hi[base : base + 2] = Ts - kemf * omega0
    lo[base + 2 :: 5], hi[base + 2 :: 5] = -differential, differential
    hi[base + 3 :: 5], hi[base + 4 :: 5] = cap[0], cap[1]
    return values, lo, hi


def test_the_mpc_s_constraints_give_numpy_s_bits():
    """The constraint values and the rows' bounds at random measurements (wheels at rest,
    spinning, locked and turning backward; at rest and moving) equal numpy's expressions."""
    from terramj.vehicle.sensing import Measurement

    rng = np.random.default_rng(6)
    c = make("mpc")
    for trial in range(500):
        spin = rng.normal(0.0, 20.0, 4) * rng.choice([0.0, 1e-7, 1.0], 4)
        m = Measurement(
            t=0.0,
            position=np.zeros(2),
            heading=0.0,
            velocity=rng.normal(0.0, 1.0, 2) * (trial % 5 != 0),
            yaw_rate=rng.normal(),
            wheel_speed=spin,
            motor_torque=np.zeros(2),
            sinkage=np.zeros(4),
            acceleration=np.zeros(2),
        )
        J = rng.normal(0.0, 3.0, (c.horizon, 5, 5))
        offset = rng.normal(0.0, 1.0, (c.horizon, 5))
        cap, direction = c.traction_cap(m)
        got = c._constraints(m, J, offset, cap, direction)
        expected = _np_constraints(c, m, J, offset, cap, direction)
        assert all(_same(a, b) for a, b in zip(got, expected, strict=True)), trial


def test_the_path_followers_searches_give_numpys_indices():
    """``geometric.nearest_sample`` and ``first_beyond`` against the numpy expressions they
    replace, on random paths with repeated samples (ties: the first), windows cut at both
    ends, and a nan (numpy's argmin returns the first nan)."""
    from terramj.control.geometric import first_beyond, nearest_sample

    rng = np.random.default_rng(7)
    for trial in range(200):
        n = int(rng.integers(2, 300))
        pts = np.round(rng.uniform(-5, 5, (n, 2)), 1)  # on a 0.1 grid: exact ties happen
        if trial % 3 == 0:
            pts[rng.integers(0, n, n // 3)] = pts[rng.integers(0, n)]
        x, y = (float(v) for v in np.round(rng.uniform(-5, 5, 2), 1))
        lo = int(rng.integers(0, n))
        hi = int(rng.integers(lo + 1, n + 1))
        expected = lo + int(np.argmin(np.linalg.norm(pts[lo:hi] - (x, y), axis=1)))
        assert nearest_sample(pts, x, y, lo, hi) == expected
        distance = float(rng.uniform(0, 8))
        ahead = pts[lo:]
        far = np.flatnonzero(np.linalg.norm(ahead - (x, y), axis=1) >= distance)
        goal = lo + int(far[0]) if far.size else n - 1
        assert first_beyond(pts, lo, x, y, distance) == goal
    pts = np.array([[0.0, 0.0], [np.nan, 1.0], [0.0, 0.5]])
    assert nearest_sample(pts, 0.0, 0.4, 0, 3) == int(
        np.argmin(np.linalg.norm(pts - (0, 0.4), axis=1))
    )
