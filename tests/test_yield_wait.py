"""R4's wait (docs/model.md R4): stop on the path, hold, go on from rest; taken when no speed
on the path in force and no re-planned path is clear of a moving obstacle, and the hold and
what follows it are."""

import types

import numpy as np
import pytest

from terramj.experiment import schedule as S
from terramj.experiment.config import ExperimentConfig
from terramj.planning.trajectory import Reference, retimed, smooth_path, timed_reference, waited
from terramj.world.obstacles import Obstacle, World

ACCEL, BRAKE = 0.5, 0.8


def _straight(length=40.0, speed=2.0):
    pts, kappa = smooth_path(np.array([[0.0, 0.0], [length, 0.0]]), 8.0)
    return timed_reference(pts, kappa, speed, ACCEL, BRAKE, 0.5)


def test_waited_stops_at_the_brake_limit_holds_and_goes_on_from_rest():
    """From 1.2 m/s at arc 10.05 m: at rest v^2 / (2 b) = 0.9 m on after v / b = 1.5 s (the
    braking's closed forms), held there for the wait, then the rest exactly as R2 times it
    from rest at that point when the hold ends."""
    ref = _straight()
    w = waited(ref, 10.05, 4.0, ACCEL, BRAKE, t0=5.0, start_speed=1.2)
    stop = 10.05 + 1.2**2 / (2 * BRAKE)
    hold = int(np.argmax(np.diff(w.times)))
    assert w.waypoints[hold] == pytest.approx([stop, 0.0], abs=1e-9)
    assert np.array_equal(w.waypoints[hold], w.waypoints[hold + 1])
    assert w.times[hold] - 5.0 == pytest.approx(1.2 / BRAKE, rel=0.02)
    assert w.times[hold + 1] - w.times[hold] == pytest.approx(4.0, abs=1e-12)
    assert w.speed[0] == 1.2 and w.speed[hold] == 0.0 and w.speed[hold + 1] == 0.0
    assert np.array_equal(w.velocity(w.times[hold] + 2.0), [0.0, 0.0])
    rest = retimed(ref, stop, 2.0, ACCEL, BRAKE, t0=w.times[hold + 1])
    assert np.array_equal(w.times[hold + 1 :], rest.times)
    assert np.array_equal(w.waypoints[hold + 1 :], rest.waypoints)
    # at rest already: the hold starts at once, where it is
    still = waited(ref, 10.05, 4.0, ACCEL, BRAKE, t0=5.0)
    assert still.times[:2].tolist() == [5.0, 9.0]
    assert np.array_equal(still.position(7.0), [10.05, 0.0])
    assert waited(ref, 40.0, 4.0, ACCEL, BRAKE, t0=0.0) is None
    with pytest.raises(ValueError, match="wait"):
        waited(ref, 10.0, 0.0, ACCEL, BRAKE, t0=0.0)
    with pytest.raises(ValueError, match="speed limit"):
        waited(Reference(ref.waypoints, ref.times), 10.0, 1.0, ACCEL, BRAKE, t0=0.0)


def _distance(schedule, obstacle, times):
    """m from the schedule's point to the obstacle's surface, the obstacle where its constant
    velocity puts it (closed form)."""
    centre = np.asarray(obstacle.center) + np.outer(times, obstacle.velocity)
    return np.linalg.norm(schedule.position(times) - centre, axis=1) - obstacle.radius


def test_r4_waits_where_no_speed_on_the_path_is_clear():
    """An obstacle 3.5 m to the side of the path 7 m ahead, crossing it at 0.5 m/s: every cap
    of YIELD_SPEEDS meets it within the 15 s looked at, and (the planner finding no path, as
    on a blocked field) R4 holds the rover where it stands for the first of its waits that
    keeps the clearance over the hold and the 15 s after it, measured against the obstacle's
    closed-form motion: 8 s (2 and 4 s are too short)."""
    obstacle = Obstacle(center=(12.0, 8.5), radius=1.5, velocity=(0.0, -0.5))
    world = World(obstacles=(obstacle,), start=(5.0, 5.0), goal=(40.0, 5.0))
    first = Reference(np.array([[5.0, 5.0], [40.0, 5.0]]), np.array([0.0, 17.5]))
    schedule = S.Schedule(ExperimentConfig(speed=2.0), world, first, (ACCEL, BRAKE, 0.5), (5, 5))
    schedule._replanned = lambda *args: None  # no safe path: the planner's answer here
    for cap in S.YIELD_SPEEDS:
        slow = retimed(schedule.path, 0.0, 2.0 * cap, ACCEL, BRAKE, t0=0.0)
        assert _distance(slow, obstacle, np.linspace(0.0, 15.0, 1501)).min() < S.CLEARANCE
    gaps = {
        w: _distance(
            waited(schedule.path, 0.0, w, ACCEL, BRAKE, t0=0.0),
            obstacle,
            np.linspace(0.0, 15.0 + w, 3001),
        ).min()
        for w in S.WAITS
    }
    assert gaps[2.0] < S.CLEARANCE and gaps[4.0] < S.CLEARANCE and gaps[8.0] >= S.CLEARANCE
    measurement = types.SimpleNamespace(t=0.0, velocity=np.zeros(3))
    assert schedule.check(measurement, np.array([5.0, 5.0]), 1)
    assert schedule.cap == 0.0 and schedule.waits == 1 and schedule.yields == 1
    assert schedule.base.times[1] == 8.0
    assert np.array_equal(schedule.reference.position(4.0), [5.0, 5.0])


def test_r4_does_not_stand_where_the_obstacle_comes_after_the_window():
    """The same crossing at 0.25 m/s from 3.5 m off the path: standing at the start is clear
    for all of 15 s, but going on after any of the waits meets the obstacle within the 15 s
    after the hold (closed form), so R4 takes no wait and keeps its schedule (no schedule
    keeps a wider berth)."""
    obstacle = Obstacle(center=(12.0, 8.5), radius=1.5, velocity=(0.0, -0.25))
    world = World(obstacles=(obstacle,), start=(5.0, 5.0), goal=(40.0, 5.0))
    first = Reference(np.array([[5.0, 5.0], [40.0, 5.0]]), np.array([0.0, 17.5]))
    schedule = S.Schedule(ExperimentConfig(speed=2.0), world, first, (ACCEL, BRAKE, 0.5), (5, 5))
    schedule._replanned = lambda *args: None
    stand = waited(schedule.path, 0.0, 15.0, ACCEL, BRAKE, t0=0.0)
    assert _distance(stand, obstacle, np.linspace(0.0, 15.0, 1501)).min() >= S.CLEARANCE
    for w in S.WAITS:
        then = waited(schedule.path, 0.0, w, ACCEL, BRAKE, t0=0.0)
        assert _distance(then, obstacle, np.linspace(0.0, 15.0 + w, 3001)).min() < S.CLEARANCE
    measurement = types.SimpleNamespace(t=0.0, velocity=np.zeros(3))
    assert not schedule.check(measurement, np.array([5.0, 5.0]), 1)
    assert schedule.waits == 0 and schedule.cap == 2.0
