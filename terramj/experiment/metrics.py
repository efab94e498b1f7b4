"""The metrics of a closed-loop run (docs/model.md Q1-Q6), from its log: the public
contract's keys of ``metrics.json`` and the benchmark's."""

from __future__ import annotations

import numpy as np

from terramj.tasks.constants import GOAL_RADIUS

__all__ = ["metrics"]


def _band_fraction(log, disturbance, settle=1.0):
    """Fraction of samples (from 1 s after onset) whose disturbance estimate lies within
    +-10 % of the peak force (+-15 N for 150 N) of the true force: the band of Fig. 13."""
    t = log["t"]
    on = t >= disturbance.onset + settle
    if disturbance.amplitude == 0 or not on.any():
        return None
    err = np.abs(log["force_hat"][on] - log["force_true"][on])
    return float(np.mean(err <= 0.1 * disturbance.amplitude))


#: s at the end of a run over which a rover that moved less than STALL_DISTANCE stalled
STALL_WINDOW = 10.0
STALL_DISTANCE = 0.5  # m


def _failure(reached, collisions, log) -> str | None:
    """Q6's outcome in a word: None (at the goal, no contact), "collision", "stall" (not at
    the goal, and the C.G. moved less than STALL_DISTANCE over the run's last STALL_WINDOW
    s: the soil or the slope holds the rover) or "timeout" (not at the goal by the give-up
    time, or by the end of the run's ``duration``, still moving)."""
    if collisions:
        return "collision"
    if reached:
        return None
    t, position = log["t"], log["position"]
    recent = t >= t[-1] - STALL_WINDOW
    if (
        t[-1] >= STALL_WINDOW
        and np.linalg.norm(position[recent][0] - position[-1]) < STALL_DISTANCE
    ):
        return "stall"
    return "timeout"


def _ms(statistic, seconds) -> float | None:
    return 1e3 * float(statistic(seconds)) if len(seconds) else None


def _rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def metrics(
    result,
    soil,
    planner_time,
    wall_time,
    collisions,
    replans,
    retimes,
    yields=0,
    waits=0,
    controller_time=(),
    recoveries=0,
) -> dict:
    log, world = result.log, result.world
    t = log["t"]
    err = log["tracking_point"] - log["reference"]
    goal = np.asarray(world.goal)
    final = float(np.linalg.norm(log["position"][-1] - goal))
    reached = final <= GOAL_RADIUS
    driven = float(np.linalg.norm(np.diff(log["position"], axis=0), axis=1).sum())
    band = _band_fraction(log, result.disturbance)
    return {
        "controller": result.config.controller,
        "soil": result.config.soil,
        "assumed_soil": result.config.assumed_soil or result.config.soil,
        "seed": result.config.seed,
        "reached_goal": bool(reached),
        "failure": _failure(reached, collisions, log),
        "final_distance_m": final,
        "rms_x_m": float(np.sqrt(np.mean(err[:, 0] ** 2))),  # Q1 (E46)
        "rms_y_m": float(np.sqrt(np.mean(err[:, 1] ** 2))),
        "max_error_m": float(np.max(np.linalg.norm(err, axis=1))),
        "min_clearance_m": float(np.min(log["clearance"])),
        "collisions": int(collisions),
        "path_length_m": driven,
        "planned_length_m": float(result.initial_plan.length),
        "time_to_goal_s": float(t[-1]) if reached else None,
        "contour_rms_m": _rms(log["contour"]),
        "contour_max_m": float(np.max(log["contour"])),
        "along_track_rms_m": _rms(log["along_track"]),
        "cross_track_rms_m": _rms(log["cross_track"]),
        "governor_delay_s": float(log["governor_delay"][-1]),
        "nominal_speed_mps": float(result.config.speed),
        "nominal_time_s": float(result.references[0].end_time),
        "slip_mean": float(np.mean(np.abs(log["slip"][:, :2]))),
        "slip_max": float(np.max(np.abs(log["slip"][:, :2]))),
        "disturbance": (
            result.config.disturbance if isinstance(result.config.disturbance, str) else "custom"
        ),
        "disturbance_peak_N": float(result.disturbance.amplitude),
        "control_effort": float(np.mean(np.sum(log["motor_torque"] ** 2, axis=1))),
        "replans": int(replans),
        "retimes": int(retimes),
        "yields": int(yields),
        "waits": int(waits),
        "recoveries": int(recoveries),
        "planner_time_s": float(planner_time),
        "sim_time_s": float(t[-1]),
        "wall_time_s": float(wall_time),
        # the controller's wall time per 20 ms control step (ms): median and worst
        "controller_ms_median": _ms(np.median, controller_time),
        "controller_ms_max": _ms(np.max, controller_time),
        "estimates": {
            "n": {"true": soil.n, "final": float(log["n_hat"][-1])},
            "c": {"true": soil.c, "final": float(log["c_hat"][-1])},
            "disturbance_within_10pct": bool(band is not None and band >= 0.9),
            "disturbance_band_fraction": band,
        },
    }
