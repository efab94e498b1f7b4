"""The closed loop: task + planner (with re-planning) + controller + estimators + disturbance.

:func:`run_experiment` builds the ``navigate_dynamic`` task (reference layout by default),
plans with CAPSO from the rover's tracking point to the goal, and follows the plan: smoothed
and timed within the traction envelope, on a governed clock (docs/model.md R1-R3; with
``governor=False`` the polyline on the former acceleration-limited schedule). The run goes
until the goal (the C.G. within 1.5 m) or the give-up time. At every control step (50 Hz) it:

  1. measures (``sensing.measure``), updates the soil estimate (n, c) and the disturbance
     estimate (``estimation``);
  2. every ``replan_period`` s, checks the rest of the reference against the moving obstacles
     where their model puts them when the rover will pass; on a conflict it first slows on the
     same path (R4, counted in ``yields``; governor only), and re-plans from the tracking
     point (``planning.replan``, warm-started) only when no slower schedule is clear;
  3. without the governor, when the rover has fallen more than ``retime_error`` m behind its
     schedule, it re-times the rest of the path from where the rover is (``retimes``);
  4. applies the disturbance through ``xfrc_applied`` and the controller's motor commands.

Every control step is logged; :func:`metrics` computes the metrics of the public contract
(docs/model.md Q1-Q6).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from terramj import tasks
from terramj.control import Reference, make
from terramj.physics.soil import SoilMap
from terramj.physics.soil import get as get_soil
from terramj.planning import PlanningError, plan, replan, trajectory
from terramj.planning.cost import ROVER_FOOTPRINT
from terramj.tasks.rover import GOAL_RADIUS, resting_pose
from terramj.util.seeds import check_seed
from terramj.vehicle.estimation import DisturbanceEstimator, SoilEstimator
from terramj.vehicle.mobility import envelope
from terramj.vehicle.rover import CONTROL_PERIOD, NOMINAL_SPEED, ROVER
from terramj.vehicle.sensing import measure
from terramj.world import disturbance as disturbance_lib
from terramj.world.obstacles import LAYOUTS, surface_distance

__all__ = ["ExperimentConfig", "ExperimentResult", "run_experiment", "metrics"]


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    controller: str = "eismc_rbf"
    soil: str = "seed_sand"  # the true soil
    assumed_soil: str | None = None  # what the controller, estimators and reference assume
    #                                  (the survey soil); None: the true soil
    soil_patches: tuple = ()  # unmapped patches of the true soil: (x, y, radius, soil)
    seed: int = 0
    layout: str = "reference"
    speed: float = NOMINAL_SPEED  # m/s, nominal travel speed of the plan (see README)
    accel: float = 0.5  # m/s^2, schedule's acceleration from rest
    duration: float | None = None  # s; default: until 20 s past the schedule in force
    disturbance: object = "default"  # a name of disturbance.DISTURBANCES or a Disturbance
    governor: bool = True  # smoothed, envelope-timed path on a governed clock (R1-R4);
    #                                False: the polyline on a fixed schedule, re-timed when
    #                                the rover is retime_error m behind (the former loop)
    n_moving: int = 3
    replan: bool = True
    replan_period: float = 1.0  # s
    lookahead: float = 15.0  # s of reference checked against moving obstacles
    retime_error: float = 3.0  # m
    accel_margin: float = 0.7  # share of the envelope's acceleration the schedule uses
    brake_margin: float = 0.3  # ... of its braking
    lateral_margin: float = 0.5  # ... of its lateral acceleration (the push shares it)
    controller_params: dict = dataclasses.field(default_factory=dict)  # the controller's
    #                                gains (its constructor's keywords): tuned ones, or {}
    terrain: object = None  # None (the flat field), "hills" or "craters" (procedural, from
    #                         the seed), or a terramj.physics.terrain.Heightfield
    relief: float = 1.0  # m, of the procedural terrain

    def __post_init__(self):
        from terramj.control import CONTROLLERS

        if self.controller not in CONTROLLERS:
            raise ValueError(
                f"unknown controller {self.controller!r}; valid controllers: "
                f"{', '.join(CONTROLLERS)}"
            )
        get_soil(self.soil)
        if self.assumed_soil is not None:
            get_soil(self.assumed_soil)
        SoilMap(self.soil, patches=self.soil_patches)  # ValueError naming a bad patch
        if self.layout not in LAYOUTS:
            raise ValueError(f"unknown layout {self.layout!r}; valid layouts: {', '.join(LAYOUTS)}")
        if not (self.speed > 0 and self.accel > 0):
            raise ValueError("speed and accel must be > 0")
        if self.duration is not None and not (
            math.isfinite(self.duration) and self.duration >= CONTROL_PERIOD
        ):
            raise ValueError(
                f"duration must be finite and >= {CONTROL_PERIOD} s (one control "
                f"step), got {self.duration!r}"
            )
        check_seed(self.seed)
        if isinstance(self.disturbance, bool):  # the former flag: on = the default push
            object.__setattr__(self, "disturbance", "default" if self.disturbance else "none")
        disturbance_lib.get(self.disturbance)
        for name in ("accel_margin", "brake_margin", "lateral_margin"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {getattr(self, name)!r}")
        from terramj.physics.terrain import KINDS, Heightfield

        if not (
            self.terrain is None or self.terrain in KINDS or isinstance(self.terrain, Heightfield)
        ):
            raise ValueError(
                f"terrain must be None, one of {', '.join(KINDS)} or a Heightfield, "
                f"got {self.terrain!r}"
            )
        if not (math.isfinite(self.relief) and self.relief >= 0):
            raise ValueError(f"relief must be >= 0 m, got {self.relief!r}")
        if not isinstance(self.controller_params, dict):
            raise ValueError("controller_params must be a dict of the controller's gains")
        try:
            make(self.controller, **self.controller_params)
        except TypeError as exc:  # an unknown keyword
            raise ValueError(f"controller_params for {self.controller!r}: {exc}") from None


@dataclasses.dataclass
class ExperimentResult:
    config: ExperimentConfig
    world: object
    initial_plan: object
    log: dict
    metrics: dict
    references: list
    disturbance: disturbance_lib.Disturbance
    envelope: object = None
    traversability: object = None  # the planner's terrain raster (P6), on a heightfield


class Recorder:
    """The closed loop's log: one :meth:`record` per control step, named values; the same
    names at every step (a missing or new name is an error, not a ragged log)."""

    def __init__(self):
        self._columns: dict[str, list] = {}

    def record(self, **values) -> None:
        if self._columns and values.keys() != self._columns.keys():
            raise ValueError(f"the log's names changed: {sorted(set(values) ^ set(self._columns))}")
        for name, value in values.items():
            self._columns.setdefault(name, []).append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        """Each name's values stacked over the steps."""
        return {name: np.asarray(column) for name, column in self._columns.items()}


def _remaining(reference: Reference, t: float, point) -> np.ndarray:
    """``point`` followed by the reference path after its point nearest to ``point``."""
    ahead = np.vstack([reference.position(t), reference.waypoints[reference.times > t]])
    j = int(np.argmin(np.linalg.norm(ahead - point, axis=1)))
    return np.vstack([point, ahead[min(j + 1, len(ahead) - 1) :]])


#: R4: the speed caps (shares of the nominal speed) tried, in turn, before a re-plan
YIELD_SPEEDS = (1.0, 0.75, 0.5, 0.3)


def _options(path, s, caps, limits, world, t, start_speed, lookahead):
    """R4's schedules: the rest of the timed ``path`` from arc length ``s`` (m), re-timed
    from ``start_speed`` at t under each of ``caps`` (m/s), as (gap, schedule, cap, path, s)
    with gap their closest approach (m) to a moving obstacle's surface."""
    out = []
    for cap in caps:
        schedule = trajectory.retimed(path, s, cap, limits[0], limits[1], t, start_speed)
        if schedule is not None:
            out.append((_gap(schedule, world, t, lookahead), schedule, cap, path, s))
    return out


def _gap(reference, world, t, lookahead) -> float:
    """Closest approach (m) of ``reference`` over the next ``lookahead`` s to the surface of
    a moving obstacle (where its model puts it then); inf if none is near."""
    times = np.linspace(t, min(t + lookahead, reference.end_time), 60)
    if times[-1] <= t:
        return math.inf
    d = surface_distance(world.moving_obstacles, reference.position(times), times, world.bounds)
    return float(d.min())


def _reference(path, config, limits, t0=0.0, start_speed=0.0, obstacles=()):
    """The reference for ``path``: smoothed and envelope-timed (governor on), else the
    polyline's acceleration-limited schedule."""
    if not config.governor:
        return Reference.from_path(path, config.speed, config.accel, t0=t0, start_speed=start_speed)
    accel, brake, lateral = limits
    points, curvature = trajectory.smooth_path(path, config.speed**2 / lateral, obstacles)
    return trajectory.timed_reference(
        points, curvature, config.speed, accel, brake, lateral, t0=t0, start_speed=start_speed
    )


def _terrain(config):
    """The run's Heightfield (None: the flat field)."""
    if config.terrain is None or not isinstance(config.terrain, str):
        return config.terrain
    from terramj.physics.terrain import Heightfield

    return Heightfield.procedural(config.seed, config.terrain, relief=config.relief)


def run_experiment(
    config: ExperimentConfig | None = None, frame_callback=None, progress=None, **overrides
) -> ExperimentResult:
    """Run the closed loop; ``frame_callback(physics)`` is called every control step."""
    config = dataclasses.replace(config or ExperimentConfig(), **overrides)
    wall0 = time.perf_counter()
    soil = get_soil(config.soil)
    assumed = get_soil(config.assumed_soil or config.soil)
    terrain = _terrain(config)
    env = tasks.load(
        "rover",
        "navigate_dynamic",
        task_kwargs=dict(
            random=config.seed,
            layout=config.layout,
            soil=SoilMap(soil, patches=config.soil_patches),
            n_moving=config.n_moving,
            time_limit=1e4,
            terrain=terrain,
        ),
    )
    env.reset()
    physics = env.physics
    world = physics.world
    obstacles = list(world.obstacles) + list(world.entrapments)
    static = [o for o in world.obstacles if o.is_static]
    disturbance = disturbance_lib.get(config.disturbance)
    limits_of = envelope(assumed, speed=config.speed)
    limits = (
        config.accel_margin * max(limits_of.accel_mps2, 0.05),
        config.brake_margin * limits_of.brake_mps2,
        config.lateral_margin * max(limits_of.lateral_accel_mps2, 0.05),
    )
    d_o = ROVER.tracking_offset
    tic = time.perf_counter()
    # the planner's terrain (P6): the heightfield and the survey soil, computed once
    ground = {}
    if terrain is not None:
        from terramj.planning.traversability import traversability

        ground["terrain"] = traversability(terrain, assumed, speed=config.speed)
    first = plan(
        world.start,
        world.goal,
        obstacles,
        world.bounds,
        seed=config.seed,
        speed=config.speed,
        **ground,
    )
    planner_time = time.perf_counter() - tic
    # the rover starts facing along its path, its tracking point on the first segment
    a, b = first.waypoints[0], first.waypoints[1]
    yaw = math.atan2(b[1] - a[1], b[0] - a[0])
    physics.place_rover(resting_pose(soil, *world.start, yaw, terrain=physics.terrain))
    m = measure(physics)
    path = first.waypoints.copy()
    path[0] = m.tracking_point(d_o)
    base = _reference(path, config, limits, obstacles=static)
    reference = trajectory.GovernedReference(base) if config.governor else base
    references = [base]
    # the path in force at full speed, the arc length (m) at which base starts on it (s0)
    # and the speed cap base is timed under (R4)
    path, s0, cap = base, 0.0, config.speed
    yield_caps = [c * config.speed for c in YIELD_SPEEDS]
    controller = make(config.controller, soil=assumed, **config.controller_params)
    if not math.isclose(controller.dt, env.control_timestep(), rel_tol=1e-9):
        raise ValueError(
            f"controller {config.controller!r} runs at {controller.rate_hz:g} Hz; the "
            f"environment's control step is {env.control_timestep():g} s"
        )
    controller.reset(reference)
    soil_estimator = SoilEstimator(assumed, dt=controller.dt)
    disturbance_estimator = DisturbanceEstimator(soil_estimator, dt=controller.dt)
    traction_n = assumed.n
    nominal_time = base.end_time

    def give_up_time():  # one rule: 20 s past the schedule in force, at the latest
        # 2x the first schedule + 30 s (a governed clock that waits would never end)
        end = reference.reference.end_time if config.governor else reference.end_time
        return min(max(end, nominal_time) + 20.0, 2.0 * nominal_time + 30.0)

    start_distance = max(float(np.linalg.norm(np.asarray(world.start) - world.goal)), 1e-9)
    clearance = ROVER_FOOTPRINT + 0.5
    log = Recorder()
    controller_time = []  # s of wall time per control step (the MPC's solve among them)
    replans = retimes = yields = 0
    next_check = config.replan_period
    steps = int(round(config.duration / env.control_timestep())) if config.duration else 10**9
    # the loop reads its Measurement, not the task's observation and reward: it steps the
    # task and the physics as env.step does, without computing those (its own goal and
    # give-up rules end the run; the time limit is never reached)
    task, n_sub = env.task, int(round(env.control_timestep() / physics.timestep()))
    here = m.tracking_point(d_o)
    for k in range(steps):  # m, here: the state after the last step (measured once)
        soil_estimator.update(m)
        force_hat = disturbance_estimator.update(m)
        if m.t >= next_check:
            next_check += config.replan_period
            if abs(soil_estimator.n - traction_n) > 0.02 * traction_n:  # K1 from the estimate
                traction_n = soil_estimator.n
                controller.set_soil(assumed.replace(n=traction_n))
            watch = config.replan and bool(world.moving_obstacles)
            gap = _gap(reference, world, m.t, config.lookahead) if watch else math.inf
            conflict = gap < clearance
            start_speed = max(m.velocity[0], 0.0)
            options = []  # R4's schedules: (gap, schedule, cap, path, s0)
            if config.governor and watch and (conflict or cap < config.speed):
                # R4: the same path, slower, until the obstacle has passed; back to the full
                # speed once that is clear
                s_now = s0 + float(
                    np.interp(reference.tau, base.times, trajectory.arc_length(base.waypoints))
                )
                caps = [c for c in yield_caps if (c < config.speed if conflict else c > cap)]
                options = _options(
                    path, s_now, caps, limits, world, m.t, start_speed, config.lookahead
                )
            chosen = next((o for o in options if o[0] >= clearance), None)
            if chosen is None and conflict:
                tic = time.perf_counter()
                try:
                    new = replan(
                        first,
                        here,
                        m.t,
                        obstacles,
                        goal=world.goal,
                        bounds=world.bounds,
                        seed=config.seed + k,
                        speed=config.speed,
                        start_speed=start_speed,
                        accel=limits[0] if config.governor else config.accel,
                        **ground,
                    )
                except PlanningError:  # no safe path now: keep the current one, try later
                    new = None
                planner_time += time.perf_counter() - tic
                if new is not None:
                    full = _reference(
                        new.waypoints,
                        config,
                        limits,
                        t0=m.t,
                        obstacles=static,
                        start_speed=start_speed,
                    )
                    if not config.governor:
                        chosen = (math.inf, full, config.speed, full, 0.0)
                    else:
                        # the planner's timing is not the schedule's (R2 slows in the
                        # fillets): R4 on the new path too
                        fresh = _options(
                            full, 0.0, yield_caps, limits, world, m.t, start_speed, config.lookahead
                        )
                        chosen = next((o for o in fresh if o[0] >= clearance), None)
                        options += fresh
                if chosen is None and options:  # nothing clear: the widest berth
                    best = max(options, key=lambda o: o[0])
                    chosen = best if best[0] > gap else None
                if chosen is not None and chosen[3] is not path:
                    replans += 1
            if chosen is not None:
                _, base, cap, path, s0 = chosen
                yields += int(cap < config.speed and conflict)
                reference = trajectory.GovernedReference(base) if config.governor else base
                controller.reference = reference
                references.append(base)
        if config.governor:
            reference.advance(m.t, here)
        else:
            error = np.linalg.norm(reference.position(m.t) - here)
            if error > config.retime_error and m.t < reference.end_time:
                rest = _remaining(reference, m.t, here)
                if len(rest) >= 2 and np.linalg.norm(rest[-1] - rest[0]) > 1e-6:
                    reference = Reference.from_path(
                        rest,
                        config.speed,
                        config.accel,
                        t0=m.t,
                        start_speed=max(m.velocity[0], 0.0),
                    )
                    controller.reference = reference
                    references.append(reference)
                    retimes += 1
        tic = time.perf_counter()
        action = controller(m)
        controller_time.append(time.perf_counter() - tic)
        physics.apply_disturbance(disturbance, m.t, m.heading)
        task.before_step(action, physics)
        physics.step(n_sub)
        task.after_step(physics)
        m = measure(physics)
        here = m.tracking_point(d_o)
        surface = float(world.clearance(m.position, m.t))
        ref_point = reference.position(m.t)
        tangent = reference.velocity(m.t)
        speed = float(np.linalg.norm(tangent))
        tangent = (
            tangent / speed
            if speed > 1e-9
            else np.array([math.cos(m.heading), math.sin(m.heading)])
        )
        err = ref_point - here
        near = int(np.searchsorted(base.times, getattr(reference, "tau", m.t)))
        log.record(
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
            force_true=float(disturbance.lateral_force(m.t, m.heading)),
            clearance=surface - ROVER_FOOTPRINT,
            contour=trajectory.contour_error(here, base.waypoints, near),
            along_track=float(err @ tangent),
            cross_track=float(err[0] * tangent[1] - err[1] * tangent[0]),
            governor_rate=getattr(reference, "rate", 1.0),
            governor_delay=getattr(reference, "delay", 0.0),
            **{f"ctl_{key}": value for key, value in controller.diagnostics().items()},
        )
        if frame_callback is not None:
            frame_callback(physics)
        to_goal = float(np.linalg.norm(m.position - np.asarray(world.goal)))
        if progress is not None:  # simulated time of --duration, else the way to the goal
            if config.duration is not None:
                progress(m.t, config.duration)
            else:
                progress(1.0 - max(to_goal - GOAL_RADIUS, 0.0) / start_distance, 1.0)
        if to_goal <= GOAL_RADIUS:
            break
        if config.duration is None and m.t > give_up_time():
            break
    log = log.arrays()
    result = ExperimentResult(
        config, world, first, log, {}, references, disturbance, limits_of, ground.get("terrain")
    )
    result.metrics = metrics(
        result,
        soil,
        planner_time=planner_time,
        wall_time=time.perf_counter() - wall0,
        collisions=physics.collisions,
        replans=replans,
        retimes=retimes,
        yields=yields,
        controller_time=controller_time,
    )
    return result


def _band_fraction(log, disturbance, settle=1.0):
    """Fraction of samples (from 1 s after onset) whose disturbance estimate lies within
    +-10 % of the peak force (+-15 N for 150 N) of the true force: the band of Fig. 13."""
    t = log["t"]
    on = t >= disturbance.onset + settle
    if disturbance.amplitude == 0 or not on.any():
        return None
    err = np.abs(log["force_hat"][on] - log["force_true"][on])
    return float(np.mean(err <= 0.1 * disturbance.amplitude))


def _ms(statistic, seconds) -> float | None:
    return 1e3 * float(statistic(seconds)) if len(seconds) else None


def _rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def metrics(
    result: ExperimentResult,
    soil,
    planner_time,
    wall_time,
    collisions,
    replans,
    retimes,
    yields=0,
    controller_time=(),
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
