"""The closed loop on the reference layout."""

import numpy as np
import pytest

from terramj.experiment import ExperimentConfig

CONTRACT_KEYS = {
    "reached_goal",
    "final_distance_m",
    "rms_x_m",
    "rms_y_m",
    "min_clearance_m",
    "collisions",
    "path_length_m",
    "planner_time_s",
    "sim_time_s",
    "wall_time_s",
    "estimates",
}


@pytest.mark.slow
def test_closed_loop_reaches_the_goal_without_collision(closed_loop):
    m = closed_loop.metrics
    assert CONTRACT_KEYS <= set(m)
    assert m["reached_goal"] and m["collisions"] == 0 and m["min_clearance_m"] > 0
    assert m["final_distance_m"] <= 1.5
    log = closed_loop.log
    err = log["tracking_point"] - log["reference"]
    # E46 from the log, independently
    assert m["rms_x_m"] == pytest.approx(np.sqrt(np.mean(err[:, 0] ** 2)))
    assert m["path_length_m"] == pytest.approx(
        np.linalg.norm(np.diff(log["position"], axis=0), axis=1).sum()
    )
    assert m["path_length_m"] > np.hypot(95, 95)


def test_bad_experiment_config():
    with pytest.raises(ValueError, match="kanayama"):
        ExperimentConfig(controller="lqr")
    with pytest.raises(ValueError, match="seed_sand"):
        ExperimentConfig(soil="mud")
    with pytest.raises(ValueError, match="reference"):
        ExperimentConfig(layout="maze")


def test_recorder_stacks_steps_and_refuses_a_ragged_log():
    from terramj.experiment.recorder import Recorder

    log = Recorder()
    log.record(t=0.0, position=np.array([1.0, 2.0]))
    log.record(t=0.02, position=np.array([1.5, 2.5]))
    arrays = log.arrays()
    assert arrays["t"].tolist() == [0.0, 0.02]
    assert arrays["position"].shape == (2, 2) and arrays["position"][1, 0] == 1.5
    with pytest.raises(ValueError, match="position"):
        log.record(t=0.04)


def test_controller_rate_must_match_the_control_step(monkeypatch):
    import terramj.experiment.loop as experiment
    from terramj.control import make

    monkeypatch.setattr(experiment, "make", lambda name, **kw: make(name, rate_hz=100.0, **kw))
    with pytest.raises(ValueError, match="100 Hz"):
        experiment.run_experiment(seed=0, duration=0.1)


def test_a_first_plan_made_for_an_earlier_run_is_the_plan_the_planner_makes():
    from terramj.experiment import loop, run_experiment

    loop._PLANS.clear()
    fresh = run_experiment(seed=4, duration=4.0, controller="kanayama")
    assert len(loop._PLANS) == 1  # kept for the next run of this world, seed and speed
    again = run_experiment(seed=4, duration=4.0, controller="kanayama")  # from the cache
    np.testing.assert_array_equal(again.initial_plan.waypoints, fresh.initial_plan.waypoints)
    assert fresh.metrics["replans"] == 0  # so the planner's time is the first plan's alone
    for key in ("contour_rms_m", "rms_x_m", "final_distance_m", "planner_time_s"):
        assert again.metrics[key] == fresh.metrics[key]  # the plan's own time is reported
    loop._PLANS.clear()
    cold = run_experiment(seed=4, duration=4.0, controller="kanayama")
    assert cold.metrics["contour_rms_m"] == fresh.metrics["contour_rms_m"]
    run_experiment(seed=4, duration=4.0, controller="kanayama", speed=1.5)
    assert len(loop._PLANS) == 2  # another speed: planned anew (the moving obstacles' timing)


def test_the_first_schedule_is_timed_once_a_process_and_each_run_owns_its_copy():
    """The first schedule comes from ``schedule._FIRST`` after the first run of a world,
    seed and soil: the same samples as one timed anew (the cache emptied), and a run that
    changed its copy leaves the next run's as it was; K1's traction limit likewise equals
    the one computed without the cache."""
    from terramj.control.base import TractionLimit, _traction_limit
    from terramj.experiment import loop, schedule
    from terramj.vehicle.rover import ROVER

    config = ExperimentConfig(seed=2)
    first = loop.scenario(config).schedule.base
    again = loop.scenario(config).schedule.base
    first.times[:] = 0.0  # a run that changed its schedule
    schedule._FIRST.clear()
    anew = loop.scenario(config).schedule.base
    assert again is not anew and len(anew.times) > 50
    for name in ("times", "waypoints", "speed_limit"):
        np.testing.assert_array_equal(getattr(again, name), getattr(anew, name), err_msg=name)
    assert anew.times[-1] > 60.0  # a real schedule, not the changed one
    soil = loop.get_soil(config.soil)
    assert TractionLimit.for_soil(soil) == _traction_limit.__wrapped__(TractionLimit, soil, ROVER)
