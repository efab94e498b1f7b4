"""R5: the stall monitor and its recovery (back off, re-plan), against closed forms and a
standstill the push makes on purpose."""

import functools

import numpy as np
import pytest

from terramj.benchmark.conditions import CONDITIONS
from terramj.experiment import recovery, run_experiment
from terramj.experiment.recovery import RecoveryOptions, StallMonitor

DT = 0.02


def test_a_rover_held_in_place_under_effort_stalls_after_the_window():
    monitor = StallMonitor(DT)
    window = int(round(RecoveryOptions().window / DT))
    stalled = [monitor.observe((5.0, 5.0 + 1e-4 * k), (0.6, -0.05)) for k in range(window)]
    assert stalled == [False] * (window - 1) + [True]  # the first full window, not before
    assert monitor.recoveries == 1
    monitor.back_off(clear_behind=True)
    commands = [monitor.command() for _ in range(int(round(1.5 / DT)))]
    assert all(np.array_equal(c, [-0.5, -0.5]) for c, _ in commands)
    assert [event for _, event in commands] == [None] * (len(commands) - 1) + ["backed"]
    assert monitor.command() == (None, None)  # the controller's again


def test_waiting_moving_or_blocked_behind_is_no_back_off():
    # a yield: standing with the motors near idle is no stall
    waiting = StallMonitor(DT)
    assert not any(waiting.observe((5.0, 5.0), (0.05, 0.05)) for _ in range(500))
    # creeping at 0.1 m/s: 0.3 m in the window, more than 0.15 m
    creeping = StallMonitor(DT)
    assert not any(creeping.observe((5.0 + 0.1 * DT * k, 5.0), (0.6, 0.6)) for k in range(500))
    # a wall behind: no back-off (the loop re-plans at once)
    blocked = StallMonitor(DT)
    for _ in range(150):
        blocked.observe((5.0, 5.0), (0.6, 0.6))
    blocked.back_off(clear_behind=False)
    assert blocked.command() == (None, None)
    np.testing.assert_allclose(StallMonitor.behind((5.0, 5.0), np.pi / 2, 1.0), (5.0, 4.0))
    # at most `limit` recoveries a run
    many = StallMonitor(DT, RecoveryOptions(limit=2))
    found = sum(many.observe((5.0, 5.0), (0.6, 0.6)) for _ in range(2000))
    assert found == 2


def test_a_back_off_asks_r4s_clearance_of_the_point_behind_once():
    """R5's back-off check: the point 1 m behind the C.G. must keep R4's clearance, the
    footprint (0.9 m) and the 0.5 m margin from the rover's centre to an obstacle's surface,
    not the footprint twice. Traced where it was counted twice (Kanayama,
    ``soil_mismatch_patchy`` seed 3): 1.2 m of footprint clearance behind was refused four
    times and the rover stood to the give-up time."""
    from terramj.experiment.recovery import back_off_clear
    from terramj.experiment.schedule import CLEARANCE
    from terramj.vehicle.rover import ROVER
    from terramj.world.obstacles import Obstacle, World

    assert CLEARANCE == pytest.approx(ROVER.footprint_radius + 0.5)
    cg, heading, radius = np.array([20.0, 30.0]), 0.7, 1.5
    back = -np.array([np.cos(heading), np.sin(heading)])
    for gap, clear in ((2.3, True), (1.45, True), (1.35, False), (0.6, False)):
        # an obstacle straight behind, its surface `gap` m beyond the point 1 m behind
        centre = cg + (1.0 + gap + radius) * back
        still = World(obstacles=(Obstacle(tuple(centre), radius),))
        moving = World(obstacles=(Obstacle(tuple(centre - (0.6, 0.0)), radius, (0.3, 0.0)),))
        t = 2.0  # the moving one has come 0.6 m to the same place: the surfaces at t count
        assert back_off_clear(still, cg, heading, t, 1.0) == clear
        assert back_off_clear(moving, cg, heading, t, 1.0) == clear
        earlier = np.linalg.norm(cg + back - (centre - (0.6, 0.0))) - radius  # at t = 0
        assert back_off_clear(moving, cg, heading, 0.0, 1.0) == (earlier >= 1.4)


def test_a_rover_standing_on_r4s_wait_does_not_stall():
    """R5 and R4's wait: while the governed clock's point lies on the wait's hold (the
    schedule's only segment that does not move) the rover is asked to stand, and a
    controller holding it there with 0.2-0.4 of the motors' range is no stall; the window
    starts again after the hold. A clock held back by a rover that lags (rate 0 at a moving
    part of the schedule), a plain reference and the end of the schedule are no hold."""
    from terramj.planning.trajectory import (
        GovernedReference,
        Reference,
        smooth_path,
        timed_reference,
        waited,
    )

    points, kappa = smooth_path(np.array([[0.0, 0.0], [40.0, 0.0]]), 8.0)
    path = timed_reference(points, kappa, 2.0, 0.5, 0.8, 0.5)
    wait = waited(path, 10.0, 4.0, 0.5, 0.8, t0=5.0)  # at rest: held from 5 to 9 s
    governed = GovernedReference(wait)
    times = np.arange(5.0, 12.0, DT)
    on_hold = []
    for t in times:
        governed.advance(float(t), governed.position(float(t)))  # a rover that keeps up
        on_hold.append(recovery.holding(governed))
    on_hold = np.array(on_hold)
    assert on_hold[times < 9.0 - 1e-9].all()  # the hold: 5 to 9 s
    assert not on_hold[times > 9.0 + 1e-9].any()  # going on from rest: the schedule moves
    lagging = GovernedReference(path)
    for t in np.arange(0.0, 6.0, DT):
        lagging.advance(float(t), path.position(0.0) - (3.0, 0.0))  # far behind: rate 0
    assert lagging.rate == 0.0 and lagging.schedule_speed() > 0.0
    assert not recovery.holding(lagging)
    assert not recovery.holding(Reference(wait.waypoints, wait.times))  # not governed
    ended = GovernedReference(wait)
    ended.advance(wait.end_time + 5.0, wait.position(wait.end_time))
    assert not recovery.holding(ended)
    # the monitor: effort while holding is no stall; the window restarts after the hold
    monitor = StallMonitor(DT)
    window = int(round(RecoveryOptions().window / DT))
    assert not any(monitor.observe((5.0, 5.0), (0.35, 0.2), True) for _ in range(4 * window))
    after = [monitor.observe((5.0, 5.0), (0.35, 0.2)) for _ in range(window)]
    assert after == [False] * (window - 1) + [True]


def test_a_turn_on_the_spot_toward_the_new_path():
    """R5's turn: asked only beyond turn_angle (45 deg) off the path's heading, the short way
    round; the rear motors counter-driven at turn_command, the right one forward for a left
    turn; it ends within turn_tolerance (10 deg) of its target, when the clearance check
    fails, or after turn_time; no stall is watched meanwhile."""
    o = RecoveryOptions()
    assert o.turn_angle == pytest.approx(np.pi / 4) and o.turn_command == 1.0
    deg = np.radians
    assert recovery.angle_difference(deg(170.0), deg(-170.0)) == pytest.approx(deg(-20.0))
    monitor = StallMonitor(DT)
    assert not monitor.turn(0.7, 0.7 + deg(44.0)) and not monitor.turning
    assert not monitor.turn(deg(170.0), deg(-170.0))  # 20 deg across +-180
    assert monitor.turn(deg(100.0), deg(-170.0)) and monitor.turning  # 90 deg to the right
    command, event = monitor.command(deg(-170.0))
    assert np.array_equal(command, [1.0, -1.0]) and event is None  # right turn: left forward
    assert not any(monitor.observe((5.0, 5.0), (1.0, -1.0)) for _ in range(400))
    command, event = monitor.command(deg(95.0))  # 5 deg short of the target: done
    assert command is None and event == "turned" and not monitor.turning
    assert monitor.turn(deg(0.0), deg(-60.0))
    assert np.array_equal(monitor.command(deg(-60.0))[0], [-1.0, 1.0])  # left turn
    assert monitor.command(deg(-50.0), clear=False) == (None, "turned")  # the swept footprint
    assert monitor.turn(deg(0.0), deg(-60.0))
    steps = int(round(o.turn_time / DT))
    events = [monitor.command(deg(-60.0))[1] for _ in range(steps)]  # a rover that cannot turn
    assert events == [None] * (steps - 1) + ["turned"] and monitor.command(0.0) == (None, None)
    # the path's heading: to its first waypoint turn_lookahead (0.5 m) or more away
    path = [(1.0, 1.0), (1.2, 1.1), (1.0, 1.6), (0.0, 9.0)]
    assert recovery.path_heading(path, 0.5) == pytest.approx(np.pi / 2)
    assert recovery.path_heading(path[:2], 0.5) == pytest.approx(np.arctan2(0.1, 0.2))


@pytest.mark.slow
def test_the_turn_ends_the_wait_of_a_rover_beside_its_new_path(traced_gains, monkeypatch):
    """Pure pursuit on seed 204 of `soil_mismatch_patchy` (the budget-96 tuning's gains):
    stalled in the unmapped loose patch, it backs off and re-plans; the new path leaves 90
    deg to the right of its heading. Pure pursuit's yaw rate is v kappa and its speed
    follows the reference point, which lies beside the rover, while the governor's clock
    waits for the rover: without the turn both wait to the give-up time (a stall, its
    motors below R5's effort); with it the rover turns on the spot and arrives."""
    config = CONDITIONS["soil_mismatch_patchy"].config(
        "pure_pursuit", 204, controller_params=traced_gains["pure_pursuit"]
    )
    freed = run_experiment(config).metrics
    assert freed["failure"] is None and freed["collisions"] == 0
    assert freed["recoveries"] >= 1 and freed["min_clearance_m"] > 0
    never = functools.partial(RecoveryOptions, turn_angle=np.pi)
    monkeypatch.setattr(recovery, "RecoveryOptions", never)
    stuck = run_experiment(config).metrics
    assert stuck["failure"] == "stall" and stuck["final_distance_m"] > 50
    assert stuck["governor_delay_s"] > 60


@pytest.mark.slow
def test_a_rover_stopped_beside_an_obstacle_in_a_loose_patch_backs_off_and_arrives(
    traced_gains,
):
    """Kanayama on seed 3 of `soil_mismatch_patchy` (the budget-144 tuning's gains): at 60 s
    it stalls in the second unmapped loose patch, 0.49 m of footprint clearance off a
    cylinder, its wheels driven backward at slip 1. No plan can start that close (CAPSO asks
    0.5 m), so R5's re-plans fail there; the track behind keeps R4's clearance, so it backs
    off, re-plans from further out and reaches the goal. With the footprint counted twice in
    the back-off check it never backed off and stood to the give-up time."""
    config = CONDITIONS["soil_mismatch_patchy"].config(
        "kanayama", 3, controller_params=traced_gains["kanayama"]
    )
    freed = run_experiment(config).metrics
    assert freed["failure"] is None and freed["collisions"] == 0
    assert freed["recoveries"] >= 2 and freed["replans"] >= 2
    assert freed["min_clearance_m"] > 0


@pytest.mark.slow
def test_a_controller_holding_the_rover_on_a_wait_is_left_to_wait(traced_gains, monkeypatch):
    """eismc_rbf on seed 508 of `no_disturbance` (the budget-144 tuning's gains): at 33 s R4
    stops the rover for a crossing obstacle and holds it; the sliding-mode law holds it on
    the sand with 0.2-0.4 of its motors' range. Taken for a stall, R5 backed it off and
    re-planned twice in the wait, and after it the wheels spun at slip 0.99 for 5 s (92.7 s
    to the goal, contour rms 11 mm); left to wait it restarts when the hold ends and arrives
    at 88.0 s with no recovery."""
    from terramj.experiment import loop

    config = CONDITIONS["no_disturbance"].config(
        "eismc_rbf", 508, controller_params=traced_gains["eismc_rbf_budget144"]
    )
    waited = run_experiment(config).metrics
    assert waited["failure"] is None and waited["recoveries"] == 0 and waited["waits"] >= 1
    monkeypatch.setattr(loop, "holding", lambda reference: False)
    taken = run_experiment(config).metrics
    assert taken["recoveries"] >= 1
    assert waited["time_to_goal_s"] < taken["time_to_goal_s"] - 2.0
    assert waited["contour_rms_m"] < taken["contour_rms_m"]


@pytest.mark.slow
def test_the_standstill_the_150_N_push_makes_is_recovered_and_the_goal_reached(traced_gains):
    """Stanley on seed 0 of `reference`: the push carries the rover 0.6 m off its path, the
    yaw demand spins one wheel at slip 1 and holds the other (docs/benchmark.md). Without
    R5 it stands there to the give-up time; with it, it backs off, re-plans and arrives
    (K11 and K12 off: they free this standstill before R5 is needed)."""
    config = CONDITIONS["reference"].config(
        "stanley", 0, controller_params=traced_gains["stanley"], escape=False, pivot=False
    )
    stuck = run_experiment(config, recovery=False).metrics
    assert stuck["failure"] == "stall" and stuck["final_distance_m"] > 100
    freed = run_experiment(config).metrics
    assert freed["failure"] is None and freed["collisions"] == 0
    assert freed["recoveries"] >= 1 and freed["replans"] >= 1
    assert freed["min_clearance_m"] > 0


@pytest.mark.slow
def test_k11_frees_the_steering_standstill_before_r5_is_needed(traced_gains):
    """eismc_rbf on seed 1 of `reference` (the budget-16 tuning's gains): without R5 and K11 the
    push carries the rover off its path and the yaw demand digs the wheel that should turn it in
    (a stall, as the benchmark recorded before K11); with K11 it reaches the goal, without R5's
    help: no recovery was started (docs/model.md K11). K12 off (its pivot frees this one too).
    """
    config = CONDITIONS["reference"].config(
        "eismc_rbf", 1, controller_params=traced_gains["eismc_rbf"], pivot=False
    )
    stuck = run_experiment(config, recovery=False, escape=False).metrics
    assert stuck["failure"] == "stall" and stuck["final_distance_m"] > 50
    freed = run_experiment(config).metrics
    assert freed["failure"] is None and freed["collisions"] == 0
    assert freed["recoveries"] == 0


@pytest.mark.slow
def test_k12_turns_the_rover_at_rest_out_of_the_unmapped_patch(traced_gains):
    """eismc_rbf on seed 26 of `soil_mismatch_patchy` (the budget-16 tuning's gains): the rover
    stops at the edge of the third unmapped loose patch (8 m from its centre) with its right
    wheel in it, the outer loop asking it to turn on the spot (yaw rate near its 2 rad/s
    limit, little speed). Without K12 the allocation gives the right wheel all the steering
    torque, which spins at slip 1, and the left none: it stands there for about 20 s through
    two recoveries. With K12 the left wheel is driven backwards in the firm soil: the rover
    turns on the spot and arrives without a recovery, 25 s sooner (docs/model.md K12). (Seed 3
    staged it before K2's correction bound; with the bound that standstill is shorter.)
    """
    config = CONDITIONS["soil_mismatch_patchy"].config(
        "eismc_rbf", 26, controller_params=traced_gains["eismc_rbf"]
    )
    run = run_experiment(config, pivot=False)
    stuck = run.metrics
    assert stuck["recoveries"] >= 2
    log = run.log
    standing = (np.abs(log["velocity"][:, 0]) < 0.1) & (log["t"] > 50.0)
    assert np.count_nonzero(standing) * 0.02 > 15.0  # s standing at the patch
    assert np.median(log["slip"][standing, 1]) > 0.9  # the right wheel spinning in it
    freed = run_experiment(config).metrics
    assert freed["failure"] is None and freed["collisions"] == 0
    assert freed["recoveries"] == 0
    assert freed["time_to_goal_s"] < stuck["time_to_goal_s"] - 15.0


def test_a_pivot_keeps_its_clearance():
    """K12's clearance check against a second method: the footprint circle about the C.G.
    turned about the rear axle's midpoint through every angle (sampled every 0.05 deg),
    its least distance to the obstacle surfaces, at rest and beside moving obstacles; the
    check lets a pivot start only where no angle of the turn touches."""
    from types import SimpleNamespace

    from terramj.experiment.recovery import pivot_allowed, pivot_clearance
    from terramj.vehicle.rover import ROVER
    from terramj.world.obstacles import Obstacle, World

    cg, heading = np.array([20.0, 30.0]), 0.7
    axle = StallMonitor.behind(cg, heading, ROVER.rear_axle)
    turns = np.radians(np.arange(-180.0, 180.0, 0.05))
    rot = np.stack([np.cos(turns), -np.sin(turns), np.sin(turns), np.cos(turns)], -1)
    swept = axle + (rot.reshape(-1, 2, 2) @ (cg - axle))  # the C.G. over the whole turn
    verdicts = set()
    for bearing in (0.0, 1.2, 2.5, -2.0):
        for gap in (1.5, 1.35, 1.25, 1.0, 0.7):
            centre = cg + (gap + 0.4) * np.array([np.cos(bearing), np.sin(bearing)])
            world = World(obstacles=(Obstacle(tuple(centre - (0.3, 0.0)), 0.4, (0.15, 0.0)),))
            t = 2.0  # the obstacle has moved 0.3 m: the check reads the surfaces at t
            second = float(world.clearance(swept, t).min()) - ROVER.footprint_radius
            assert pivot_clearance(world, cg, heading, t) == pytest.approx(second, abs=1e-6)
            m = SimpleNamespace(position=cg, heading=heading, velocity=(0.05, 0.0), t=t)
            assert pivot_allowed(world, m, 0.2) == (second >= 0.0)
            verdicts.add(second >= 0.0)
            fast = SimpleNamespace(position=cg, heading=heading, velocity=(0.25, 0.0), t=t)
            assert pivot_allowed(world, fast, 0.2)  # no pivot share at 0.2 m/s and faster
    assert verdicts == {True, False}  # the placements test both answers
