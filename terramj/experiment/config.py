"""The closed loop's configuration (:class:`ExperimentConfig`, checked once when it is made)
and its result (:class:`ExperimentResult`)."""

from __future__ import annotations

import dataclasses
import math

from terramj.control import CONTROLLERS, check_params
from terramj.physics.soil import SoilMap
from terramj.physics.soil import get as get_soil
from terramj.physics.terrain import KINDS, Ground
from terramj.util.names import check_name
from terramj.util.seeds import check_seed
from terramj.vehicle.rover import CONTROL_PERIOD, NOMINAL_SPEED, ROVER, check_physics_timestep
from terramj.world import disturbance as disturbance_lib
from terramj.world.obstacles import LAYOUTS

__all__ = ["ExperimentConfig", "ExperimentResult", "LOOP_PLAN_OPTIONS"]

#: The closed loop's planner: ``plan``'s search as the shipped tunings and the benchmark's
#: results were made with (6 swarms from the straight line, no corridors, the first safe
#: detour). Seeding from corridors (``plan``'s default, docs/model.md P7) makes the first
#: plans on the reference layout 0-4 % shorter but with more bends, which the loop tracks
#: worse (pure pursuit's training objective 1.10 -> 1.56 with its shipped gains), so the
#: loop moves to it with the re-tuning (``plan_options={}``: ``plan``'s defaults).
LOOP_PLAN_OPTIONS = {"restarts": 6, "corridors": 0, "detour": "first"}


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """One closed-loop run: the scenario (soil, seed, layout, terrain, disturbance), the
    schedule (speed, margins, governor, re-planning) and the controller with its gains.
    Every field is checked when the configuration is made (ValueError naming it)."""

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
    recovery: bool = True  # R5: a stall monitor that backs off and re-plans
    escape: bool = True  # K11: every controller gives up heading for progress when stuck
    pivot: bool = True  # K12: allocation counter-drives the wheels for steering at rest
    lookahead: float = 15.0  # s of reference checked against moving obstacles
    retime_error: float = 3.0  # m
    accel_margin: float = 0.7  # share of the envelope's acceleration the schedule uses
    brake_margin: float = 0.3  # ... of its braking
    lateral_margin: float = 0.5  # ... of its lateral acceleration (the push shares it)
    controller_params: dict = dataclasses.field(default_factory=dict)  # the controller's
    #                                gains (its constructor's keywords): tuned ones, or {}
    terrain: object = None  # None (the flat field), "hills" or "craters" (procedural, from
    #                         the seed: the task's derivation), or a terramj.terrain.Ground
    relief: float = 1.0  # m, of the procedural terrain
    physics_timestep: float | None = None  # s; None: the scene's (2 ms, docs/model.md C6)
    plan_options: dict = dataclasses.field(default_factory=lambda: dict(LOOP_PLAN_OPTIONS))
    #                                the planner's search (planning.PlanOptions' fields) for
    #                                the first plan and every re-plan

    def __post_init__(self):
        check_name("controller", self.controller, CONTROLLERS)
        get_soil(self.soil)
        if self.assumed_soil is not None:
            get_soil(self.assumed_soil)
        SoilMap(self.soil, patches=self.soil_patches)  # ValueError naming a bad patch
        check_name("layout", self.layout, LAYOUTS)
        ROVER.check_speed(self.speed)
        if not self.accel > 0:
            raise ValueError(f"accel must be > 0 m/s^2, got {self.accel!r}")
        if self.duration is not None and not (
            math.isfinite(self.duration) and self.duration >= CONTROL_PERIOD
        ):
            raise ValueError(
                f"duration must be finite and >= {CONTROL_PERIOD} s (one control "
                f"step), got {self.duration!r}"
            )
        check_seed(self.seed)
        if self.physics_timestep is not None:
            check_physics_timestep(self.physics_timestep)
        if isinstance(self.disturbance, bool):  # the former flag: on = the default push
            object.__setattr__(self, "disturbance", "default" if self.disturbance else "none")
        disturbance_lib.get(self.disturbance)
        for name in ("accel_margin", "brake_margin", "lateral_margin"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {getattr(self, name)!r}")
        if not (self.terrain is None or self.terrain in KINDS or isinstance(self.terrain, Ground)):
            raise ValueError(
                f"terrain must be None, one of {', '.join(KINDS)} or a Heightfield, "
                f"got {self.terrain!r}"
            )
        if not (math.isfinite(self.relief) and self.relief >= 0):
            raise ValueError(f"relief must be >= 0 m, got {self.relief!r}")
        if not isinstance(self.controller_params, dict):
            raise ValueError("controller_params must be a dict of the controller's gains")
        check_params(self.controller, self.controller_params, "controller_params")
        _check_plan_options(self.plan_options)


def _check_plan_options(options) -> None:
    from terramj.planning.planner import PlanOptions

    if not isinstance(options, dict):
        raise ValueError("plan_options must be a dict of planning.PlanOptions' fields")
    fields = {f.name for f in dataclasses.fields(PlanOptions)} - {"init_path", "terrain"}
    unknown = sorted(set(options) - fields)
    if unknown:
        raise ValueError(
            f"plan_options: unknown option(s) {', '.join(unknown)}; valid: "
            f"{', '.join(sorted(fields))}"
        )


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
