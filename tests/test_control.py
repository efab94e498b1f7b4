"""Controllers: tracking on seed_sand, the nominal sliding dynamics, bounded adaptation."""

import math

import numpy as np
import pytest

from terramj import tasks
from terramj.control import CONTROLLERS, Measurement, Reference, make
from terramj.vehicle.rover import ROVER
from terramj.vehicle.sensing import measure
from terramj.world.disturbance import HarmonicDisturbance

NAMES = list(CONTROLLERS)


def _track(name, shape, seconds=30.0, disturbance=None):
    env = tasks.load("rover", "drive", task_kwargs={"random": 0, "time_limit": seconds + 1})
    env.reset()
    physics = env.physics
    m = measure(physics)
    p0, psi = m.tracking_point(ROVER.tracking_offset), m.heading
    if shape == "line":
        speed = 2.0
        s = np.linspace(0.0, 70.0, 36)
        path = p0 + np.outer(s, [math.cos(psi), math.sin(psi)])
    else:
        speed, radius = 1.5, 15.0
        a = np.linspace(0.0, 4.0, 201)
        centre = p0 + radius * np.array([-math.sin(psi), math.cos(psi)])
        path = np.stack(
            [centre[0] + radius * np.sin(psi + a), centre[1] - radius * np.cos(psi + a)], axis=1
        )
    reference = Reference.from_path(path, speed, 0.5)
    controller = make(name)
    controller.reset(reference)
    chassis = physics.model.name2id("chassis", "body")
    errors, weights = [], []
    for _ in range(int(seconds / env.control_timestep())):
        m = measure(physics)
        action = controller(m)
        assert np.all(np.abs(action) <= 1.0)
        if disturbance is not None:
            physics.data.xfrc_applied[chassis, :3] = disturbance.world_force(m.t, m.heading)
        env.step(action)
        m = measure(physics)
        errors.append(reference.position(m.t) - m.tracking_point(ROVER.tracking_offset))
        weights.append(controller.diagnostics().get("weight_norm", 0.0))
    return np.array(errors), np.array(weights), controller


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("shape,limit", [("line", 0.05), ("circle", 0.10)])
def test_tracks_a_line_and_a_circle_on_seed_sand(name, shape, limit):
    """Stated rms (after the first 5 s): line at 2 m/s <= 5 cm, circle R 15 m at 1.5 m/s
    <= 10 cm."""
    errors, _, _ = _track(name, shape)
    rms = np.sqrt(np.mean(errors[250:] ** 2, axis=0))
    assert np.all(rms <= limit), rms
    assert np.linalg.norm(errors[-1]) < 0.15


def test_eismc_weights_stay_bounded_under_the_disturbance():
    errors, weights, controller = _track(
        "eismc_rbf", "line", seconds=60.0, disturbance=HarmonicDisturbance()
    )
    assert np.all(np.isfinite(weights))
    assert weights.max() < 0.9 * controller.approximator.w_max  # never pinned at the bound
    assert np.all(np.isfinite(errors))


def _nominal_step(controller, state, t, desired_speed, dt):
    """One control period of the E25 nominal model (no soil, no disturbance)."""
    vx, r = state
    m = Measurement(
        t=t,
        position=np.zeros(2),
        heading=0.0,
        velocity=np.array([vx, 0.0]),
        yaw_rate=r,
        wheel_speed=np.zeros(4),
        motor_torque=np.zeros(2),
        sinkage=np.zeros(4),
        acceleration=np.zeros(2),
    )
    desired = np.array([desired_speed(t), 0.3 * math.sin(0.5 * t)])
    rate = controller._desired_derivative(desired)
    torque = controller.inner(m, desired, rate)
    u1, u2 = torque.sum(), torque[1] - torque[0]
    a_v, a_r = ROVER.drift(vx, r)
    return np.array([vx + dt * (a_v + ROVER.b_speed * u1), r + dt * (a_r + ROVER.b_yaw * u2)])


@pytest.mark.parametrize("name", ["eismc_rbf", "type2_fuzzy", "gwnn"])
def test_sliding_variable_converges_on_the_nominal_model(name):
    controller = make(name)
    controller.reset(Reference([[0, 0], [1, 0]], [0, 1]))
    state, dt = np.array([0.0, 0.0]), controller.dt
    s_history = []
    for k in range(int(20.0 / dt)):
        state = _nominal_step(
            controller, state, k * dt, lambda t: 1.0 + 0.5 * math.sin(0.3 * t), dt
        )
        s_history.append(np.abs(controller.s).max())
    s_history = np.array(s_history)
    assert s_history[-100:].max() < 0.02  # s -> 0 on the nominal model
    assert s_history[-100:].max() < 0.1 * s_history[:50].max()


def test_unknown_controller_lists_the_valid_names():
    with pytest.raises(ValueError, match="eismc_rbf"):
        make("pid")


def test_allocation_respects_motor_limits_and_keeps_steering():
    controller = make("kanayama")
    m = Measurement(
        t=0.0,
        position=np.zeros(2),
        heading=0.0,
        velocity=np.array([1.0, 0.0]),
        yaw_rate=0.0,
        wheel_speed=np.array([20.0, 20.0, 4.0, 4.0]),
        motor_torque=np.zeros(2),
        sinkage=np.zeros(4),
        acceleration=np.zeros(2),
    )
    torque = controller.allocate(np.array([3.0, 3.4]), m)  # both far beyond the limits
    emf = ROVER.motor_back_emf * ROVER.gear_ratio * 20.0
    assert np.all(torque <= ROVER.motor_stall_torque - emf + 1e-12)
    assert torque[1] - torque[0] == pytest.approx(0.4)  # the differential survives


def _at(position, heading, speed=1.0, t=0.0):
    return Measurement(
        t=t,
        position=np.asarray(position, dtype=np.float64),
        heading=heading,
        velocity=np.array([speed, 0.0]),
        yaw_rate=0.0,
        wheel_speed=np.zeros(4),
        motor_torque=np.zeros(2),
        sinkage=np.zeros(4),
        acceleration=np.zeros(2),
    )


def test_pure_pursuit_curvature_on_a_circle_is_one_over_the_radius():
    """Rear axle on a circle of radius R, heading along it: every goal point on the circle
    gives kappa = 2 sin(alpha) / d = 1 / R (the chord's closed form)."""
    radius, v = 12.0, 1.5
    a = np.linspace(0.0, 2.0, 400)
    path = np.stack([radius * np.sin(a), radius * (1 - np.cos(a))], axis=1)  # left turn
    controller = make("pure_pursuit")
    # the schedule puts the reference point on the tracking point at t = 0
    d, d_o = ROVER.rear_axle, ROVER.tracking_offset
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    controller.reset(Reference(path, (arc - (d + d_o)) / v))
    desired = controller.desired_speed_and_yaw_rate(_at((d, 0.0), 0.0))
    assert desired[0] == pytest.approx(v, rel=0.02)
    assert desired[1] / desired[0] == pytest.approx(1.0 / radius, rel=1e-6)


def test_stanley_steers_a_lateral_offset_back_by_its_closed_form():
    """Straight path along +x, heading along it, front axle e to the left: delta =
    atan(-k e / (v_s + v)) and r = v tan(delta) / L = -v k e / ((v_s + v) L)."""
    v, e = 2.0, 0.3
    controller = make("stanley")
    path = np.array([[-50.0, 0.0], [50.0, 0.0]])
    d_o = ROVER.tracking_offset
    controller.reset(Reference(path, [-(50.0 + d_o) / v, (50.0 - d_o) / v]))
    desired = controller.desired_speed_and_yaw_rate(_at((0.0, e), 0.0, speed=v))
    wheelbase = ROVER.front_axle + ROVER.rear_axle
    expected = (
        -desired[0] * controller.k_cross * e / ((controller.soft_speed + desired[0]) * wheelbase)
    )
    assert desired[0] == pytest.approx(v)
    assert desired[1] == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("k_position,offset", [(1.2, 0.2), (1.2, 1.5), (14.0, 0.3), (14.0, 5.0)])
def test_k2_bounds_the_correction_by_the_catch_up_speed(k_position, offset):
    """K2 against its closed form: the reference at rest ahead on the heading's left, the
    rover at rest facing +x: P'_d = k_p e, e saturated at min(2 m, 1 m/s / k_p), so
    (v_x, r)_d = (P'_x, P'_y / (d + d_o)) within the speed and yaw-rate limits: a small
    error keeps k_p e, a large one asks the catch-up speed along it, never more."""
    controller = make("eismc_rbf", k_position=k_position)
    d, d_o = ROVER.rear_axle, ROVER.tracking_offset
    target = np.array([d_o + offset * 0.6, offset * 0.8])  # |e| = offset from the point
    controller.reset(Reference(np.array([target, target + [1e-9, 0.0]]), [0.0, 1e9]))
    desired = controller.desired_speed_and_yaw_rate(_at((0.0, 0.0), 0.0, speed=0.0))
    e = target - np.array([d_o, 0.0])
    bound = min(2.0, 1.0 / k_position)
    p_dot = k_position * (e if offset <= bound else e * bound / offset)
    vmax = float(np.linalg.norm(controller.reference.velocity(0.0))) + 1.0
    expected_v = min(max(p_dot[0], -vmax), vmax)
    expected_r = min(max(p_dot[1] / (d + d_o), -2.0), 2.0)
    assert desired[0] == pytest.approx(expected_v, rel=1e-9, abs=1e-9)
    assert desired[1] == pytest.approx(expected_r, rel=1e-9, abs=1e-9)
    # the correction's speed, from the commands: never more than the catch-up speed
    assert math.hypot(desired[0], desired[1] * (d + d_o)) <= 1.0 + 1e-9


def test_k11_fades_the_steering_of_a_rover_stuck_steering_and_gives_it_back_once_it_moves():
    """K11 against its closed form: slower than 0.2 m/s under effort while the outer loop
    asks for 0.5 m/s more, the steering share is 1 for the first second, then falls
    linearly to 0 over the next, and the common part u1 rises to (1 - share) 2 T_s where it
    was less; creeping below 0.5 m/s holds it; moving at 0.5 m/s restores it. A rover that
    moves, waits (motors idle) or starts on a ramping reference (little asked) gets its
    torques back as they were; one whose governed clock waits for it while its schedule
    asks for 2 m/s is stuck as one whose outer loop asks for it, unless its outer loop asks
    it to reverse."""
    from terramj.control.base import ESCAPE

    controller = make("kanayama")
    dt, Ts = controller.dt, controller.rover.motor_stall_torque
    wanted = np.array([-0.3, 0.5])  # u1 = 0.2, u2 = 0.8
    moving = controller.escaped(wanted, _at((0, 0), 0.0, speed=1.0))
    assert moving is wanted
    controller._effort, controller.desired = 0.0, np.array([2.0, 0.0])  # idle: a yield
    for _ in range(200):
        assert controller.escaped(wanted, _at((0, 0), 0.0, speed=0.0)) is wanted
    controller._effort, controller.desired = 0.6, np.array([0.4, 0.0])  # a start from rest
    for _ in range(200):
        assert controller.escaped(wanted, _at((0, 0), 0.0, speed=0.05)) is wanted
    controller.desired = np.array([2.0, 0.0])  # asked for 2 m/s, held at 0.05
    shares = []
    for k in range(1, 151):
        t = controller.escaped(wanted, _at((0, 0), 0.0, speed=0.05))
        shares.append((t[1] - t[0]) / 0.8)
        expected = min(max(1.0 - (k * dt - ESCAPE.after) / ESCAPE.fade, 0.0), 1.0)
        assert shares[-1] == pytest.approx(expected, abs=1e-9)
        assert t[0] + t[1] == pytest.approx(max(0.2, (1.0 - expected) * 2.0 * Ts), abs=1e-12)
    assert shares[40] == pytest.approx(1.0) and shares[-1] == 0.0
    creeping = controller.escaped(wanted, _at((0, 0), 0.0, speed=0.3))  # held at none
    assert creeping[1] - creeping[0] == pytest.approx(0.0)
    assert controller.escaped(wanted, _at((0, 0), 0.0, speed=0.5)) is wanted
    # a governed clock that waits: the outer loop asks for 0.1 m/s, the schedule for 2
    from terramj.planning.trajectory import GovernedReference

    held = GovernedReference(Reference([[0.0, 0.0], [100.0, 0.0]], [0.0, 50.0]))
    controller.reference, controller.desired = held, np.array([0.1, 0.0])
    assert held.schedule_speed() == pytest.approx(2.0)
    for _ in range(int(round((ESCAPE.after + ESCAPE.fade) / dt)) + 1):
        t = controller.escaped(wanted, _at((0, 0), 0.0, speed=0.05))
    assert t[1] - t[0] == pytest.approx(0.0) and t[0] + t[1] == pytest.approx(2.0 * Ts)
    controller.slow_time, controller.desired = 0.0, np.array([-0.5, 0.0])  # asks to reverse
    for _ in range(200):
        assert controller.escaped(wanted, _at((0, 0), 0.0, speed=0.05)) is wanted
    controller.reference = Reference([[0.0, 0.0], [100.0, 0.0]], [0.0, 50.0])  # ungoverned
    controller.slow_time = 0.0
    for _ in range(200):  # the outer loop asks for 0.1 m/s: not stuck
        assert controller.escaped(wanted, _at((0, 0), 0.0, speed=0.05)) is wanted
    controller.escape = None  # off: always the torques it was given
    controller._effort, controller.slow_time = 0.6, 10.0
    assert controller.escaped(wanted, _at((0, 0), 0.0, speed=0.0)) is wanted


def test_k12_lets_allocation_counter_drive_the_wheels_only_near_rest():
    """K12 against its closed form: a pure yaw demand far beyond the motors at wheel speed
    0 (no back EMF) is allocated as u2 = T_s (1 + max(0, 1 - |v| / 0.2)), u1 = 0: both
    wheels at full torque in opposite directions at rest, one stall torque of differential
    (one wheel forward, the other at none) from 0.2 m/s on, and always with K12 off."""
    from terramj.control.base import PIVOT_SPEED

    controller = make("kanayama")
    ts = controller.rover.motor_stall_torque
    wanted = np.array([-5.0 * ts, 5.0 * ts])
    for speed in (0.0, 0.05, 0.1, 0.15, 0.2, 0.5, -0.1):
        t = controller.allocate(wanted, _at((0, 0), 0.0, speed=speed))  # wheels at rest
        share = max(0.0, 1.0 - abs(speed) / PIVOT_SPEED)
        assert t[1] - t[0] == pytest.approx(ts * (1.0 + share), abs=1e-12)
        assert t[0] + t[1] == pytest.approx(0.0, abs=1e-12)
    assert PIVOT_SPEED == 0.2
    controller.pivot_clear = False  # the loop's clearance check says no: no pivot share
    t = controller.allocate(wanted, _at((0, 0), 0.0, speed=0.0))
    assert t[1] - t[0] == pytest.approx(ts, abs=1e-12)
    controller.pivot_clear = True
    controller.pivot_speed = None  # off: one stall torque of differential at rest too
    t = controller.allocate(wanted, _at((0, 0), 0.0, speed=0.0))
    assert t[1] - t[0] == pytest.approx(ts, abs=1e-12)
