"""A scenario the rover can follow: envelope vs simulation, timed reference, governor,
traction control, disturbance, one world per seed, closed-loop accuracy."""

import math

import numpy as np
import pytest

from terramj import tasks
from terramj.control import Reference, make
from terramj.experiment import run_experiment
from terramj.planning.trajectory import GovernedReference, retimed, smooth_path, timed_reference
from terramj.vehicle.envelope_sim import pushed_run
from terramj.vehicle.mobility import envelope
from terramj.vehicle.rover import CONTROL_PERIOD, ROVER
from terramj.vehicle.sensing import measure
from terramj.world.disturbance import DISTURBANCES, Disturbance


def _straight(
    soil, controller, seconds, gravity_slope_deg=0.0, disturbance=None, speed=7.0, accel=20.0
):
    """Drive along +heading on ``soil``: (t, forward speed, rear slips, x) per control step.
    controller None: full throttle, open loop."""
    env = tasks.load("rover", "drive", task_kwargs={"soil": soil, "random": 0})
    env.reset()
    ph = env.physics
    if gravity_slope_deg:
        th = math.radians(gravity_slope_deg)  # a slope: gravity tilted, uphill +x
        ph.model.opt.gravity[:] = (-9.81 * math.sin(th), 0.0, -9.81 * math.cos(th))
    chassis = ph.model.name2id("chassis", "body")
    m = measure(ph)
    p0 = m.tracking_point(ROVER.tracking_offset)
    d = np.array([math.cos(m.heading), math.sin(m.heading)])
    if controller is not None:
        controller.reset(Reference.from_path(np.array([p0, p0 + 300 * d]), speed, accel=accel))
    log = []
    for _ in range(int(round(seconds / CONTROL_PERIOD))):
        m = measure(ph)
        action = np.ones(2) if controller is None else controller(m)
        if disturbance is not None:
            disturbance.apply(ph.data, chassis, m.t, m.heading)
        env.step(action)
        log.append((m.t, m.velocity[0], *ph.coupling.state[:2, 1], ph.data.qpos[0]))
    return np.array(log)


def _mean_accel(log, lo, hi):
    i, j = np.argmax(log[:, 1] > lo), np.argmax(log[:, 1] > hi)
    return (hi - lo) / (log[j, 0] - log[i, 0])


def test_envelope_acceleration_matches_simulation_within_15_percent():
    """Full throttle on seed_sand drives the rear wheels near their best pull (slip
    0.6-0.85): the measured acceleration between 1 and 2 m/s against the envelope's."""
    e = envelope("seed_sand", speed=1.5)
    log = _straight("seed_sand", None, 4.0)
    measured = _mean_accel(log, 1.0, 2.0)
    assert measured == pytest.approx(e.accel_mps2, rel=0.15)


def test_envelope_slope_brackets_the_simulated_climb_limit():
    """15 % below the envelope's steepest slope the rover climbs at its commanded speed;
    15 % above it, it stalls (same controller, soil and start)."""
    e = envelope("seed_sand", speed=0.5)
    progress = {}
    for factor in (0.85, 1.15):
        log = _straight(
            "seed_sand",
            make("eismc_rbf", soil="seed_sand"),
            12.0,
            gravity_slope_deg=factor * e.max_slope_deg,
            speed=0.5,
            accel=0.2,
        )
        progress[factor] = (log[-1, 4] - log[-251, 4]) / 5.0  # m/s over the last 5 s
    assert progress[0.85] > 0.3
    assert abs(progress[1.15]) < 0.05


def _pushed(soil, push, speed):
    """(speed, heading change deg) per control step over the last 5 s of a straight run with
    a lateral push ramped in and held (``terramj.envelope_sim.pushed_run``: speed and heading
    held by PI loops on the wheel commands, the rover free to crab)."""
    log = pushed_run(soil, push, speed)
    return log[-int(round(5.0 / CONTROL_PERIOD)) :, 1:3]


def test_envelope_push_brackets_the_simulated_push_limit():
    """15 % below the envelope's largest lateral push the rover holds its speed and heading
    (crabbing); 15 % above it, it cannot (its pushed-side driven wheel spins out)."""
    e = envelope("seed_sand", speed=1.0)
    held = _pushed("seed_sand", 0.85 * e.max_push_N, 1.0)
    assert held[:, 0].min() > 0.95
    assert np.abs(held[:, 1]).max() < 1.0
    lost = _pushed("seed_sand", 1.15 * e.max_push_N, 1.0)
    assert lost[:, 0].mean() < 0.5


def test_push_balance_is_the_simulated_steady_state():
    """M3's balance at 40 N on seed_sand (1 m/s) against the simulation's steady state:
    rear slips within 0.03, sideslip within 0.5 deg, roll within 5 %; beyond the envelope's
    limit there is no balance."""
    from terramj.vehicle.envelope_sim import LOG_FIELDS
    from terramj.vehicle.mobility import push_balance

    b = push_balance("seed_sand", 40.0, 1.0)
    tail = pushed_run("seed_sand", 40.0, 1.0)[-int(round(5.0 / CONTROL_PERIOD)) :].mean(axis=0)
    sim = dict(zip(LOG_FIELDS, tail))
    assert b.slip_left == pytest.approx(sim["slip_left"], abs=0.03)
    assert b.slip_right == pytest.approx(sim["slip_right"], abs=0.03)
    assert b.sideslip_deg == pytest.approx(sim["sideslip_deg"], abs=0.5)
    assert b.sin_roll == pytest.approx(sim["sin_roll"], rel=0.05)
    assert (
        push_balance("seed_sand", 1.05 * envelope("seed_sand", speed=1.0).max_push_N, 1.0) is None
    )


def test_envelope_values_are_physical():
    """Firmer soil gives more of everything; the loose reference soil cannot hold 150 N."""
    loose, firm = envelope("seed_sand", speed=2.0), envelope("sandy_loam", speed=2.0)
    for key in ("accel_mps2", "max_push_N", "lateral_accel_mps2", "max_slope_deg"):
        assert getattr(firm, key) > getattr(loose, key)
    assert loose.max_push_N < DISTURBANCES["reference"].amplitude
    assert DISTURBANCES["default"].amplitude <= 0.5 * loose.max_push_N
    # Table 1's soil cannot propel the rover: no acceleration, no push, no slope
    dead = envelope("seed_table1", speed=1.0)
    assert dead.accel_mps2 < 0 and dead.max_push_N == 0.0 and dead.max_slope_deg == 0.0
    with pytest.raises(ValueError, match="speed"):
        envelope("seed_sand", speed=-1.0)


def test_traction_control_holds_slip_and_reaches_open_loop_top_speed():
    soil = "seed_sand"
    open_loop = _straight(soil, None, 20.0)
    controller = make("eismc_rbf", soil=soil)
    closed = _straight(soil, controller, 20.0)
    top_open, top_closed = open_loop[-50:, 1].mean(), closed[:, 1].max()
    assert top_closed >= 0.9 * top_open
    # at full command, while traction rather than the motor's back EMF limits (from 1 s
    # after the start up to 2.5 m/s), the slip stays within s* +- 0.15
    s_star = controller.traction.peak_slip
    accelerating = (closed[:, 0] > 1.0) & (closed[:, 0] < closed[np.argmax(closed[:, 1] > 2.5), 0])
    slips = closed[accelerating][:, 2:4]
    assert np.all(np.abs(slips - s_star) < 0.15), (s_star, slips.min(), slips.max())


def test_timed_reference_respects_speed_curvature_and_acceleration_limits():
    path = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 15.0], [45.0, 40.0], [45.5, 60.0]])
    speed, accel, brake, lateral = 2.0, 0.4, 0.8, 0.5
    pts, kappa = smooth_path(path, speed**2 / lateral)
    ref = timed_reference(pts, kappa, speed, accel, brake, lateral)
    v = ref.speed
    ds = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert v.max() <= speed + 1e-9
    assert np.all(v**2 * np.abs(kappa) <= lateral + 1e-9)
    dv2 = np.diff(v**2) / (2 * ds)
    assert dv2.max() <= accel + 1e-9 and dv2.min() >= -brake - 1e-9
    assert v[0] == 0.0 and v[-1] == 0.0
    # the smooth path passes near every waypoint, the fillets cut each corner by r (sec - 1)
    assert np.allclose(pts[0], path[0]) and np.allclose(pts[-1], path[-1])
    arcs = np.abs(kappa[kappa != 0])
    assert arcs.min() >= lateral / speed**2 - 1e-12  # radius never above the one asked
    assert arcs.max() == pytest.approx(1 / 7.5)  # the 15 m segment: r tan 45 <= 7.5
    assert np.all(np.diff(ref.times) > 0)


def test_retimed_reference_keeps_the_path_under_the_cap():
    """R4 on a straight 30 m path: from 1.0 m/s under a 1.0 m/s cap the time to rest is the
    closed form L / c + c / (2 b) (cruise, then braking at b); the path is unchanged."""
    pts, kappa = smooth_path(np.array([[0.0, 0.0], [40.0, 0.0]]), 8.0)
    ref = timed_reference(pts, kappa, 2.0, 0.5, 0.8, 0.5)
    point = np.array([10.05, 0.0])
    slow = retimed(ref, point[0], 1.0, 0.5, 0.8, t0=5.0, start_speed=1.0)
    assert np.allclose(slow.waypoints[0], point) and np.allclose(slow.waypoints[-1], [40, 0])
    assert slow.speed.max() <= 1.0 + 1e-12 and slow.speed_limit.max() <= 1.0 + 1e-12
    length = 40.0 - point[0]
    assert slow.end_time - 5.0 == pytest.approx(length / 1.0 + 1.0 / (2 * 0.8), rel=0.01)
    assert retimed(ref, 40.0, 1.0, 0.5, 0.8, t0=0.0) is None
    with pytest.raises(ValueError, match="cap"):
        retimed(ref, point[0], 0.0, 0.5, 0.8, t0=0.0)


def test_smooth_path_keeps_the_clearance_of_the_polyline():
    from terramj.planning import Obstacle

    # a corner wrapped tightly around an obstacle: no arc fits, the corner stays sharp
    obstacle = Obstacle(center=(18.0, 2.0), radius=1.0)
    path = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 20.0]])
    pts, kappa = smooth_path(path, 8.0, [obstacle], clearance=1.4)
    gap = np.linalg.norm(pts - obstacle.center, axis=1) - obstacle.radius
    polyline_gap = 1.0  # the polyline's closest approach (at (18, 0) and (20, 2))
    assert gap.min() >= min(polyline_gap, 1.4) - 1e-9
    assert np.min(np.linalg.norm(pts - path[1], axis=1)) < 3.0


def test_governor_never_runs_backward_and_adds_no_delay_on_schedule():
    pts, kappa = smooth_path(np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]]), 8.0)
    ref = timed_reference(pts, kappa, 2.0, 0.5, 1.0, 0.5)
    on = GovernedReference(ref)
    t = 0.0
    while t < ref.end_time:  # a rover exactly on the reference
        on.advance(t, ref.position(t))
        t += CONTROL_PERIOD
    assert on.delay == 0.0 and on.tau == pytest.approx(min(t - CONTROL_PERIOD, ref.end_time))
    stuck = GovernedReference(ref)
    taus = []
    for k in range(500):  # a rover stuck at the start
        stuck.advance(k * CONTROL_PERIOD, pts[0])
        taus.append(stuck.tau)
    assert np.all(np.diff(taus) >= 0.0)
    lag = stuck.lag(pts[0])
    assert lag <= stuck.lag_start + stuck.lag_span + 0.05  # it waits, within its span
    # it runs (at most at rate 1) only until the lag reaches lag_start + lag_span: at the
    # schedule's 0.5 m/s^2 from rest that takes sqrt(2 x 0.35 / 0.5) s of the 10 s
    reach = math.sqrt(2 * (stuck.lag_start + stuck.lag_span) / 0.5)
    assert stuck.delay >= 500 * CONTROL_PERIOD - CONTROL_PERIOD - reach - 1e-6


def test_a_governed_run_gives_up_20_s_past_its_clock_with_the_wait_included():
    """Q6: the give-up time of a governed run moves with the time its clock waited (the
    governor's own delay, integrated by its advance), up to 2 x the first schedule + 30 s."""
    from terramj.experiment import ExperimentConfig
    from terramj.experiment.loop import scenario

    schedule = scenario(ExperimentConfig(seed=0)).schedule
    governed = schedule.reference
    start = governed.reference.position(governed.tau)
    first = schedule.give_up_time()
    assert first == pytest.approx(max(governed.reference.end_time, schedule.nominal_time) + 20)
    t0 = governed.now
    for k in range(1, 501):  # the rover held at its start for 10 s
        governed.advance(t0 + k * CONTROL_PERIOD, start)
    assert governed.delay > 8.0
    assert schedule.give_up_time() == pytest.approx(first + governed.delay, abs=1e-9)
    for k in range(501, 20001):  # and for 400 s: the cap
        governed.advance(t0 + k * CONTROL_PERIOD, start)
    assert schedule.give_up_time() == 2 * schedule.nominal_time + 30


def test_disturbance_point_direction_and_frame():
    env = tasks.load("rover", "drive", task_kwargs={"random": 0})
    env.reset()
    data = env.physics.data
    chassis = env.physics.model.name2id("chassis", "body")
    heading = env.physics.heading()
    push = Disturbance(
        amplitude=10.0, profile="constant", onset=0.0, direction_deg=90.0, point=(0.5, 0.0, 0.1)
    )
    push.apply(data, chassis, 1.0, heading)
    f, tq = data.xfrc_applied[chassis, :3], data.xfrc_applied[chassis, 3:]
    assert np.allclose(f, [-10 * math.sin(heading), 10 * math.cos(heading), 0.0])
    arm = data.xmat[chassis].reshape(3, 3) @ (np.array([0.5, 0.0, 0.1]) - ROVER.chassis_com)
    assert np.allclose(tq, np.cross(arm, f))
    assert tq[2] == pytest.approx(10 * (0.5 - ROVER.chassis_com[0]), rel=1e-3)  # yaw moment
    world = Disturbance(
        amplitude=10.0, profile="constant", onset=0.0, frame="world", direction_deg=0.0
    )
    assert np.allclose(world.world_force(1.0, 1.0), [10.0, 0.0, 0.0])
    ref = DISTURBANCES["reference"]
    assert ref.magnitude(ref.onset) == pytest.approx(150.0)
    assert ref.magnitude(ref.onset + 5.0) == pytest.approx(-150 * math.exp(-1.0))
    step = Disturbance(amplitude=5.0, profile="step", onset=1.0, decay=2.0)
    assert list(step.magnitude([0.5, 1.5, 3.5])) == [0.0, 5.0, 0.0]
    with pytest.raises(ValueError, match="profile"):
        Disturbance(profile="square")
    with pytest.raises(ValueError, match="frame"):
        Disturbance(frame="chassis")


def test_run_experiment_world_is_the_task_world():
    result = run_experiment(seed=3, duration=0.1)
    env = tasks.load("rover", "navigate_dynamic", task_kwargs={"random": 3, "layout": "reference"})
    assert env.physics.world == result.world
    other = tasks.load(
        "rover",
        "navigate_dynamic",
        task_kwargs={"random": 3, "layout": "reference", "time_limit": 30.0},
    )
    assert other.physics.world == result.world  # the time limit is not the horizon


@pytest.mark.slow
@pytest.mark.parametrize("soil", ["seed_sand", "sandy_loam"])
def test_closed_loop_tracks_the_governed_reference(soil):
    """The stated accuracy on a loose and a firm soil, default push, seed 0 (README)."""
    m = run_experiment(soil=soil, seed=0).metrics
    assert m["reached_goal"] and m["collisions"] == 0
    assert m["contour_rms_m"] <= 0.06
    assert m["rms_x_m"] <= 0.07 and m["rms_y_m"] <= 0.09
    assert m["time_to_goal_s"] <= 1.3 * m["planned_length_m"] / m["nominal_speed_mps"]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [8, 9])
def test_closed_loop_lets_a_crossing_obstacle_pass(seed):
    """Seeds 8 and 9: a moving obstacle crosses the path. The loop slows on the same path
    (R4) rather than re-planning a path that turns back across the heading, and the rover
    reaches the goal without touching anything (it used to stall, asked to turn on the spot)."""
    m = run_experiment(seed=seed).metrics
    assert m["yields"] >= 1
    assert m["reached_goal"] and m["collisions"] == 0 and m["min_clearance_m"] > 0.0
    assert m["contour_rms_m"] <= 0.06
