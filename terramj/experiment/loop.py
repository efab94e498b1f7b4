"""The closed loop: task + planner (with re-planning) + controller + estimators + disturbance.

:func:`run_experiment` builds the scenario (the ``navigate_dynamic`` task on the reference
layout by default, the first CAPSO plan from the rover's tracking point to the goal, the
rover placed facing along it, the :class:`~terramj.experiment.schedule.Schedule`, the
controller and the estimators) and runs until the goal (the C.G. within 1.5 m), the give-up
time or ``duration``. At every control step (50 Hz) it:

  1. measures (``sensing.measure``) and updates the soil estimate (n, c) and the
     disturbance estimate (``estimation``);
  2. every ``replan_period`` s, hands the soil estimate to the controller's traction limit
     (K1) and lets the schedule yield or re-plan (R4, ``Schedule.check``);
  3. moves the schedule's clock, or re-times it (``Schedule.follow``);
  4. applies the disturbance through ``xfrc_applied`` and the controller's motor commands,
     steps, and records the step (``metrics`` reads the log: docs/model.md Q1-Q6);
  5. watches for a stall and recovers from it: backs off, then re-plans from where the
     rover stands (R5, ``recovery``); before it, the controllers' K11 gives up heading for
     progress when the rover is stuck steering (``escape``), and its allocation may
     counter-drive the wheels to turn the rover at rest (K12, ``pivot``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time

import numpy as np

from terramj import tasks
from terramj.control import make
from terramj.experiment.config import ExperimentConfig, ExperimentResult
from terramj.experiment.metrics import metrics
from terramj.experiment.recorder import Recorder
from terramj.experiment.recovery import (
    StallMonitor,
    back_off_clear,
    holding,
    path_heading,
    pivot_allowed,
    pivot_clearance,
)
from terramj.experiment.schedule import Schedule
from terramj.physics.soil import SoilMap
from terramj.physics.soil import get as get_soil
from terramj.planning import plan, trajectory
from terramj.planning.cost import ROVER_FOOTPRINT
from terramj.tasks.common import advance
from terramj.tasks.constants import GOAL_RADIUS
from terramj.util.memo import recall
from terramj.util.small import norm as vector_norm
from terramj.vehicle.estimation import DisturbanceEstimator, SoilEstimator
from terramj.vehicle.mobility import envelope
from terramj.vehicle.rover import ROVER
from terramj.vehicle.sensing import measure
from terramj.world import disturbance as disturbance_lib

__all__ = [
    "ExperimentConfig",
    "ExperimentResult",
    "run_experiment",
    "metrics",
    "traction_envelope",
    "clear_plan_cache",
]


@dataclasses.dataclass
class Scenario:
    """What one run is made of, built once from its configuration (:func:`scenario`)."""

    env: object
    soil: object  # the true soil
    assumed: object  # the survey soil the controller, estimators and reference assume
    disturbance: disturbance_lib.Disturbance
    envelope: object
    first: object  # the first plan
    planner_time: float  # s, of the first plan
    schedule: Schedule
    traversability: object = None


def _limits(config, limits_of) -> tuple[float, float, float]:
    """The schedule's (acceleration, braking, lateral acceleration), m/s^2: the configured
    shares of the envelope's."""
    return (
        config.accel_margin * max(limits_of.accel_mps2, 0.05),
        config.brake_margin * limits_of.brake_mps2,
        config.lateral_margin * max(limits_of.lateral_accel_mps2, 0.05),
    )


def traction_envelope(config: ExperimentConfig):
    """The envelope of the survey soil at the nominal speed (M1-M4), which times the
    schedule; ValueError naming the soil where the rover cannot drive on it at all."""
    soil = get_soil(config.assumed_soil or config.soil)
    try:
        return envelope(soil, speed=config.speed)
    except ValueError as exc:
        raise ValueError(f"the rover cannot drive on soil {soil.name!r}: {exc}") from None


#: The first plans this process made, by what they depend on: the runs of a benchmark that
#: share a world, a seed and a speed (every controller and soil of a condition) plan once
#: per worker. Entries: (plan, s it took to make); at most PLAN_CACHE of them.
_PLANS: dict = {}
PLAN_CACHE = 64


def clear_plan_cache() -> None:
    """Forget the first plans this process made (a timing that must include planning)."""
    _PLANS.clear()


def _first_plan(world, config: ExperimentConfig, planning: dict):
    """The first CAPSO plan from the start to the goal and the s it took to make (the plan's
    own time, also when this process made it for an earlier run: the planner is
    deterministic, so the same arguments give the same plan). It depends on the world, the
    seed, the speed and the options (a terrain raster: planned every time)."""

    def make():
        tic = time.perf_counter()
        first = plan(
            world.start,
            world.goal,
            world.planning_obstacles,
            world.bounds,
            seed=config.seed,
            speed=config.speed,
            **config.plan_options,
            **planning,
        )
        return first, time.perf_counter() - tic

    options = tuple(sorted(config.plan_options.items()))
    key = None if planning else (world, config.seed, config.speed, options)
    hit = recall(_PLANS, key, make, PLAN_CACHE)
    return copy.deepcopy(hit[0]), hit[1]


def scenario(config: ExperimentConfig) -> Scenario:
    """The task, the first plan, the rover placed facing along it, and the schedule."""
    soil = get_soil(config.soil)
    assumed = get_soil(config.assumed_soil or config.soil)
    env = tasks.load(
        "rover",
        "navigate_dynamic",
        task_kwargs=dict(
            random=config.seed,
            layout=config.layout,
            soil=SoilMap(soil, patches=config.soil_patches),
            n_moving=config.n_moving,
            time_limit=1e4,
            terrain=config.terrain,
            relief=config.relief,
        ),
        environment_kwargs=(
            None
            if config.physics_timestep is None
            else {"physics_timestep": config.physics_timestep}
        ),
    )
    physics = env.physics
    world = physics.world
    limits_of = traction_envelope(config)
    planning = {}  # the planner's terrain (P6): the ground and the survey soil, once
    if not physics.ground.flat:
        from terramj.planning.traversability import traversability

        planning["terrain"] = traversability(physics.ground, assumed, speed=config.speed)
    first, planner_time = _first_plan(world, config, planning)
    a, b = first.waypoints[0], first.waypoints[1]  # the rover starts facing along its path
    env.task.face(math.atan2(b[1] - a[1], b[0] - a[0]))
    env.reset()
    here = measure(physics).tracking_point(ROVER.tracking_offset)
    schedule = Schedule(config, world, first, _limits(config, limits_of), here, planning)
    return Scenario(
        env,
        soil,
        assumed,
        disturbance_lib.get(config.disturbance),
        limits_of,
        first,
        planner_time,
        schedule,
        planning.get("terrain"),
    )


def _controller(config, assumed, env, reference):
    controller = make(config.controller, soil=assumed, **config.controller_params)
    if not config.escape:
        controller.escape = None  # K11 off
    if not config.pivot:
        controller.pivot_speed = None  # K12 off
    if not math.isclose(controller.dt, env.control_timestep(), rel_tol=1e-9):
        raise ValueError(
            f"controller {config.controller!r} runs at {controller.rate_hz:g} Hz; the "
            f"environment's control step is {env.control_timestep():g} s"
        )
    controller.reset(reference)
    return controller


def _step_record(m, here, sc: Scenario, controller, action, estimate) -> dict:
    """The log's values of one control step (the state after it), but the clearance and
    the contour error (:func:`_distances`, after the run)."""
    physics, push, reference = sc.env.physics, sc.disturbance, sc.schedule.reference
    soil_estimator, force_hat = estimate
    ref_point = reference.position(m.t)
    tangent = reference.velocity(m.t)
    speed = vector_norm(tangent)
    tangent = (
        tangent / speed if speed > 1e-9 else np.array([math.cos(m.heading), math.sin(m.heading)])
    )
    err = ref_point - here
    return dict(
        t=m.t,
        position=m.position,
        tracking_point=here,
        reference=ref_point,
        heading=m.heading,
        velocity=m.velocity,
        yaw_rate=m.yaw_rate,
        desired=controller.desired.copy(),
        action=action,
        motor_torque=m.motor_torque,
        sinkage=m.sinkage,
        slip=physics.wheel_slip(),
        n_hat=soil_estimator.n,
        c_hat=soil_estimator.c,
        force_hat=force_hat[1],
        force_true=float(push.lateral_force(m.t, m.heading)),
        along_track=float(err @ tangent),
        cross_track=float(err[0] * tangent[1] - err[1] * tangent[0]),
        governor_rate=getattr(reference, "rate", 1.0),
        governor_delay=getattr(reference, "delay", 0.0),
        **{f"ctl_{key}": value for key, value in controller.diagnostics().items()},
    )


def _distances(log: dict, world, bases: list) -> None:
    """The log's clearance (m, the rover's footprint off the nearest obstacle surface) and
    contour error (m, the tracking point off the base path it followed then, searched near
    its reference's index, ``bases``: (waypoints, index) per step), all steps at once."""
    log["clearance"] = world.clearances(log["position"], log["t"]) - ROVER_FOOTPRINT
    contour = np.empty(len(bases))
    start = 0
    for k in range(1, len(bases) + 1):  # runs of steps on one base path
        if k == len(bases) or bases[k][0] is not bases[start][0]:
            nears = [near for _, near in bases[start:k]]
            here = log["tracking_point"][start:k]
            contour[start:k] = trajectory.contour_errors(here, bases[start][0], nears)
            start = k
    log["contour"] = contour


def _recover(monitor, backed: bool, m, here, k: int, schedule, controller) -> None:
    """R5 (``experiment.recovery``): on a stall, back off if the track behind keeps its
    clearance, else re-plan at once; after a back-off, re-plan from where the rover stands
    and restart the controller on the new reference; turn on the spot toward the new path
    where it leaves far off the rover's heading and the turn keeps its clearance."""
    o, world = monitor.options, schedule.world
    if not backed:
        clear = back_off_clear(world, m.position, m.heading, m.t, o.back_distance)
        monitor.back_off(clear)
        if clear:
            return
    if schedule.recover(m, here, k):
        controller.reset(schedule.reference)
        if pivot_clearance(world, m.position, m.heading, m.t) >= 0.0:
            monitor.turn(path_heading(schedule.base.waypoints, o.turn_lookahead), m.heading)


def _monitor_command(monitor, m, world, schedule, controller):
    """R5's command of this control step (None: the controller's) and whether a back-off
    ends with it; a turn on the spot that ends restarts the controller on the reference."""
    if monitor is None:
        return None, False
    clear = not monitor.turning or pivot_clearance(world, m.position, m.heading, m.t) >= 0.0
    command, event = monitor.command(m.heading, clear)
    if event == "turned":
        controller.reset(schedule.reference)
    return command, event == "backed"


def _result(config, sc: Scenario, log, bases, monitor, controller_time, wall0):
    """The run's ExperimentResult: its log (the distances added) and its metrics."""
    schedule, world = sc.schedule, sc.env.physics.world
    arrays = log.arrays()
    _distances(arrays, world, bases)
    result = ExperimentResult(
        config,
        world,
        sc.first,
        arrays,
        {},
        schedule.references,
        sc.disturbance,
        sc.envelope,
        sc.traversability,
    )
    result.metrics = metrics(
        result,
        sc.soil,
        planner_time=sc.planner_time + schedule.planner_time,
        wall_time=time.perf_counter() - wall0,
        collisions=sc.env.physics.collisions,
        replans=schedule.replans,
        retimes=schedule.retimes,
        yields=schedule.yields,
        waits=schedule.waits,
        recoveries=0 if monitor is None else monitor.recoveries,
        controller_time=controller_time,
    )
    return result


def run_experiment(
    config: ExperimentConfig | None = None, frame_callback=None, progress=None, **overrides
) -> ExperimentResult:
    """Run the closed loop; ``frame_callback(physics)`` is called every control step and
    ``progress(done, total)`` with the simulated time of ``duration``, else the way to the
    goal."""
    config = config or ExperimentConfig()
    config = dataclasses.replace(config, **overrides) if overrides else config
    wall0 = time.perf_counter()
    sc = scenario(config)
    env, physics, world, schedule = sc.env, sc.env.physics, sc.env.physics.world, sc.schedule
    controller = _controller(config, sc.assumed, env, schedule.reference)
    soil_estimator = SoilEstimator(sc.assumed, dt=controller.dt)
    disturbance_estimator = DisturbanceEstimator(soil_estimator, dt=controller.dt)
    traction_n, next_check = sc.assumed.n, config.replan_period
    goal = np.asarray(world.goal)
    start_distance = max(float(np.linalg.norm(np.asarray(world.start) - goal)), 1e-9)
    log, controller_time = Recorder(), []  # controller: s of wall time per control step
    bases = []  # per step: (base path, index near the reference) for the contour error
    steps = int(round(config.duration / env.control_timestep())) if config.duration else 10**9
    m = measure(physics)  # the state after the last step, measured once
    here = m.tracking_point(ROVER.tracking_offset)
    monitor = StallMonitor(controller.dt) if config.recovery else None
    for k in range(steps):
        soil_estimator.update(m)
        estimate = (soil_estimator, disturbance_estimator.update(m))
        if m.t >= next_check:
            next_check += config.replan_period
            if abs(soil_estimator.n - traction_n) > 0.02 * traction_n:  # K1 from the estimate
                traction_n = soil_estimator.n
                controller.set_soil(sc.assumed.replace(n=traction_n))
            if schedule.check(m, here, k):
                controller.reference = schedule.reference
        if schedule.follow(m, here):
            controller.reference = schedule.reference
        if controller.pivot_speed is not None:  # K12's clearance check
            controller.pivot_clear = pivot_allowed(world, m, controller.pivot_speed)
        tic = time.perf_counter()
        backing, backed = _monitor_command(monitor, m, world, schedule, controller)
        action = controller(m) if backing is None else backing  # R5: backing off, turning
        controller_time.append(time.perf_counter() - tic)
        physics.apply_disturbance(sc.disturbance, m.t, m.heading)
        advance(env, action)
        m = measure(physics)
        here = m.tracking_point(ROVER.tracking_offset)
        log.record(**_step_record(m, here, sc, controller, action, estimate))
        base = schedule.base  # the path and index the contour error is measured on
        near = int(np.searchsorted(base.times, getattr(schedule.reference, "tau", m.t)))
        bases.append((base.waypoints, near))
        if monitor is not None and (
            backed
            or (
                backing is None and monitor.observe(m.position, action, holding(schedule.reference))
            )
        ):
            _recover(monitor, backed, m, here, k, schedule, controller)
        if frame_callback is not None:
            frame_callback(physics)
        to_goal = vector_norm(m.position - goal)
        if progress is not None:
            if config.duration is not None:
                progress(m.t, config.duration)
            else:
                progress(1.0 - max(to_goal - GOAL_RADIUS, 0.0) / start_distance, 1.0)
        if to_goal <= GOAL_RADIUS or (config.duration is None and m.t > schedule.give_up_time()):
            break
    return _result(config, sc, log, bases, monitor, controller_time, wall0)
