"""The reference in force and how it changes (docs/model.md R1-R4): the schedule that
yields to moving obstacles, re-times and re-plans.

The first plan is smoothed and timed within the traction envelope and followed on a governed
clock (R1-R3; with ``governor=False`` the polyline on an acceleration-limited schedule). Every
``replan_period`` s :meth:`Schedule.check` looks at the rest of the reference against the
moving obstacles where their model puts them when the rover will pass. On a conflict it
first slows on the same path (R4: the caps of ``YIELD_SPEEDS``, counted in ``yields``;
governor only), and re-plans from the tracking point (``planning.replan``, warm-started) only
when no slower schedule is clear; when neither path has a clear schedule it stops on the path
in force and waits (``WAITS``, counted in ``waits`` too); once the way is clear it goes back
to the full speed. At every control step :meth:`Schedule.follow` moves the governed clock
or, without the governor, re-times the rest of the path when the rover is ``retime_error`` m
behind (``retimes``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time

import numpy as np

from terramj.planning import PlanningError, replan, trajectory
from terramj.planning.cost import ROVER_FOOTPRINT
from terramj.planning.trajectory import GovernedReference, Reference
from terramj.util.memo import recall
from terramj.world.obstacles import surface_distance

__all__ = ["Schedule", "Option", "YIELD_SPEEDS", "WAITS", "CLEARANCE"]

#: R4: the speed caps (shares of the nominal speed) tried, in turn, before a re-plan
YIELD_SPEEDS = (1.0, 0.75, 0.5, 0.3)
#: R4: the waits (s) tried, in turn, on the path in force when no schedule is clear
WAITS = (2.0, 4.0, 8.0, 15.0)
#: m a schedule must keep between the rover's centre and a moving obstacle's surface
CLEARANCE = ROVER_FOOTPRINT + 0.5
#: The first schedules this process timed, by what they are made of (the smoothed path and
#: its timing: 4-5 ms a run; every controller of a benchmark seed and soil starts on the
#: same one); a copy for each run. At most FIRST_CACHE of them.
_FIRST: dict = {}
FIRST_CACHE = 64


@dataclasses.dataclass(frozen=True)
class Option:
    """One of R4's schedules: the rest of ``path`` (the path in force at full speed) from
    arc length ``start`` (m), timed as ``schedule`` under the speed ``cap`` (m/s); ``gap``
    (m) is its closest approach to a moving obstacle's surface. A wait (stop, hold, go on
    from rest) has cap 0."""

    gap: float
    schedule: Reference
    cap: float
    path: Reference
    start: float


def gap(reference, world, t, lookahead, samples=60) -> float:
    """Closest approach (m) of ``reference`` over the next ``lookahead`` s (at ``samples``
    times) to the surface of a moving obstacle (where its model puts it then); inf if none
    is near."""
    times = np.linspace(t, min(t + lookahead, reference.end_time), samples)
    if times[-1] <= t:
        return math.inf
    d = surface_distance(world.moving_obstacles, reference.position(times), times, world.bounds)
    return float(d.min())


def remaining(reference: Reference, t: float, point) -> np.ndarray:
    """``point`` followed by the reference path after its point nearest to ``point``."""
    ahead = np.vstack([reference.position(t), reference.waypoints[reference.times > t]])
    j = int(np.argmin(np.linalg.norm(ahead - point, axis=1)))
    return np.vstack([point, ahead[min(j + 1, len(ahead) - 1) :]])


class Schedule:
    """The reference the controller follows (``reference``), the schedule it is timed as
    (``base``) and every schedule put in force (``references``), with the counts of the
    changes (``replans``, ``retimes``, ``yields``) and the re-planning time (s)."""

    def __init__(self, config, world, first_plan, limits, start_point, planning=None):
        self.config, self.world, self.first, self.limits = config, world, first_plan, limits
        self.planning = dict(planning or {})  # the planner's terrain keywords (P6)
        self.obstacles = world.planning_obstacles
        self.static = world.static_obstacles
        self.yield_caps = [c * config.speed for c in YIELD_SPEEDS]
        path = first_plan.waypoints.copy()
        path[0] = start_point
        base = self._first_timed(path)
        self.replans = self.retimes = self.yields = self.waits = 0
        self.planner_time = 0.0
        self.references = []
        self.nominal_time = base.end_time
        self._put(Option(math.inf, base, config.speed, base, 0.0))

    # --- the schedule in force -------------------------------------------------------------
    def _put(self, option: Option) -> None:
        self.base, self.cap, self.path, self.start = (
            option.schedule,
            option.cap,
            option.path,
            option.start,
        )
        self.reference = GovernedReference(self.base) if self.config.governor else self.base
        self.references.append(self.base)

    def _first_timed(self, path) -> Reference:
        """:meth:`timed` of the first path, once per process for what it depends on."""
        c = self.config
        key = (path.tobytes(), c.speed, c.accel, c.governor, self.limits, self.static)
        return copy.deepcopy(recall(_FIRST, key, lambda: self.timed(path), FIRST_CACHE))

    def timed(self, path, t0=0.0, start_speed=0.0) -> Reference:
        """The reference for ``path``: smoothed and envelope-timed (governor on), else the
        polyline's acceleration-limited schedule."""
        config = self.config
        if not config.governor:
            return Reference.from_path(
                path, config.speed, config.accel, t0=t0, start_speed=start_speed
            )
        accel, brake, lateral = self.limits
        points, curvature = trajectory.smooth_path(path, config.speed**2 / lateral, self.static)
        return trajectory.timed_reference(
            points, curvature, config.speed, accel, brake, lateral, t0=t0, start_speed=start_speed
        )

    def give_up_time(self) -> float:
        """The one give-up rule: 20 s past the schedule in force, at the latest 2 x the first
        schedule + 30 s (a governed clock that waits would never end). A governed schedule
        ends as its clock will, the time it waited included (the governor's ``end_time``)."""
        end = self.reference.end_time
        return min(max(end, self.nominal_time) + 20.0, 2.0 * self.nominal_time + 30.0)

    # --- R4: yield, else re-plan --------------------------------------------------------------
    def _options(self, path, s, caps, t, start_speed) -> list[Option]:
        """R4's schedules: the rest of the timed ``path`` from arc length ``s`` (m), re-timed
        from ``start_speed`` at t under each of ``caps`` (m/s)."""
        out = []
        for cap in caps:
            schedule = trajectory.retimed(
                path, s, cap, self.limits[0], self.limits[1], t, start_speed
            )
            if schedule is not None:
                out.append(
                    Option(
                        gap(schedule, self.world, t, self.config.lookahead), schedule, cap, path, s
                    )
                )
        return out

    def _waits(self, s, t, start_speed) -> list[Option]:
        """R4's waits on the path in force from arc length ``s`` (m) at t: stop, hold for
        each of ``WAITS``, then the rest from rest at full speed, each looked at over its
        hold and the lookahead after it (a stand that is clear only until the rover goes on
        would wait where the obstacle comes to it)."""
        out, lookahead = [], self.config.lookahead
        for wait in WAITS:
            schedule = trajectory.waited(
                self.path, s, wait, self.limits[0], self.limits[1], t, start_speed
            )
            if schedule is not None:
                window = lookahead + wait
                gap_ = gap(schedule, self.world, t, window, math.ceil(60 * window / lookahead))
                out.append(Option(gap_, schedule, 0.0, self.path, s))
        return out

    def _replanned(self, m, here, k, start_speed) -> Reference | None:
        """A new plan from the tracking point ``here``, timed from t (None: no safe path)."""
        config, world = self.config, self.world
        tic = time.perf_counter()
        try:
            new = replan(
                self.first,
                here,
                m.t,
                self.obstacles,
                goal=world.goal,
                bounds=world.bounds,
                seed=config.seed + k,
                speed=config.speed,
                start_speed=start_speed,
                accel=self.limits[0] if config.governor else config.accel,
                **config.plan_options,
                **self.planning,
            )
        except PlanningError:  # no safe path now: keep the current one, try later
            new = None
        self.planner_time += time.perf_counter() - tic
        return None if new is None else self.timed(new.waypoints, t0=m.t, start_speed=start_speed)

    def check(self, m, here, k: int) -> bool:
        """R4 at control step ``k`` (measurement ``m``, tracking point ``here``): True when a
        new schedule is in force."""
        config = self.config
        watch = config.replan and bool(self.world.moving_obstacles)
        now = gap(self.reference, self.world, m.t, config.lookahead) if watch else math.inf
        conflict = now < CLEARANCE
        start_speed = max(m.velocity[0], 0.0)
        options = []
        if config.governor and watch and (conflict or self.cap < config.speed):
            # R4: the same path, slower, until the obstacle has passed; back to the full
            # speed once that is clear
            along = trajectory.arc_length(self.base.waypoints)
            s_now = self.start + float(np.interp(self.reference.tau, self.base.times, along))
            caps = [c for c in self.yield_caps if (c < config.speed if conflict else c > self.cap)]
            options = self._options(self.path, s_now, caps, m.t, start_speed)
        chosen = next((o for o in options if o.gap >= CLEARANCE), None)
        if chosen is None and conflict:
            full = self._replanned(m, here, k, start_speed)
            if full is not None and not config.governor:
                chosen = Option(math.inf, full, config.speed, full, 0.0)
            elif full is not None:
                # the planner's timing is not the schedule's (R2 slows in the fillets): R4 on
                # the new path too
                fresh = self._options(full, 0.0, self.yield_caps, m.t, start_speed)
                chosen = next((o for o in fresh if o.gap >= CLEARANCE), None)
                options += fresh
            if chosen is None and config.governor and watch:  # nothing moving is clear: wait
                waits = self._waits(s_now, m.t, start_speed)
                chosen = next((o for o in waits if o.gap >= CLEARANCE), None)
            if chosen is None and options:  # nothing clear: the widest berth
                best = max(options, key=lambda o: o.gap)
                chosen = best if best.gap > now else None
            if chosen is not None and chosen.path is not self.path:
                self.replans += 1
        if chosen is None:
            return False
        self._put(chosen)
        self.yields += int(chosen.cap < config.speed and conflict)
        self.waits += int(chosen.cap == 0.0 and conflict)
        return True

    def recover(self, m, here, k: int) -> bool:
        """R5's re-plan after a stall: a new plan from the tracking point ``here``, timed from
        rest at ``m.t``, put in force (True), or nothing when no safe path is found now."""
        config = self.config
        full = self._replanned(m, here, k, 0.0)
        if full is None:
            return False
        if config.governor:
            fresh = self._options(full, 0.0, [config.speed], m.t, 0.0)
            if not fresh:
                return False
            chosen = fresh[0]
        else:
            chosen = Option(math.inf, full, config.speed, full, 0.0)
        self._put(chosen)
        self.replans += 1
        return True

    # --- every control step -------------------------------------------------------------------
    def follow(self, m, here) -> bool:
        """Move the governed clock to ``m.t``; without the governor, re-time the rest of the
        path from ``here`` when the rover is ``retime_error`` m behind. True when a new
        reference is in force."""
        config, reference = self.config, self.reference
        if config.governor:
            reference.advance(m.t, here)
            return False
        error = np.linalg.norm(reference.position(m.t) - here)
        if not (error > config.retime_error and m.t < reference.end_time):
            return False
        rest = remaining(reference, m.t, here)
        if len(rest) < 2 or np.linalg.norm(rest[-1] - rest[0]) <= 1e-6:
            return False
        self.reference = Reference.from_path(
            rest, config.speed, config.accel, t0=m.t, start_speed=max(m.velocity[0], 0.0)
        )
        self.references.append(self.reference)
        self.retimes += 1
        return True
