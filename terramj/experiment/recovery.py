"""The stall monitor and its recovery (docs/model.md R5): no standstill the loop could avoid.

A rover **stalls** when, over the last ``window`` s, its C.G. moved less than ``distance``
m while its motors were asked for at least ``effort`` of their range (the mean |action|):
the wheels spin in place or are held against the soil. A rover that stands because its
reference waits (a yield: the governor's clock stopped, the commands near zero) does not
stall, nor one standing on the hold of R4's wait whatever its commands (:func:`holding`:
the window starts again after the hold). On a stall the loop

  1. **backs off** along its own track: both motors at ``-back_command`` for ``back_time``
     s, if the point ``back_distance`` m behind the chassis keeps the clearance (else it
     skips this step); the soil it came over carried it;
  2. **re-plans** from where it stands (the schedule's R4 planner from the tracking point,
     timed from rest) and restarts the controller on the new reference, its integrators
     and adaptive weights reset (they wound up during the standstill);
  3. **turns on the spot** toward the new path where it leaves more than ``turn_angle``
     off the rover's heading, if the turn's swept footprint keeps off every obstacle
     (:func:`pivot_clearance`, checked at every step of the turn): the rear motors
     counter-driven at ``turn_command`` until the heading is within ``turn_tolerance`` of
     the path's, at most ``turn_time`` s; then the controller restarts on the reference.
     A law whose yaw rate follows its speed (pure pursuit's v kappa, Kanayama's) cannot
     turn toward a point beside a rover at rest, and the governor's clock waits for the
     rover: without the turn the two wait for each other.

At most ``limit`` recoveries a run; each is counted in ``metrics.json`` (``recoveries``).
K12's turn on the spot (the allocation's counter-driving near rest) has its clearance check
here too (:func:`pivot_clearance`, :func:`pivot_allowed`): the loop asks it every control step.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from terramj.experiment.schedule import CLEARANCE
from terramj.util.small import norm as vector_norm
from terramj.vehicle.rover import ROVER

__all__ = [
    "StallMonitor",
    "RecoveryOptions",
    "pivot_clearance",
    "pivot_allowed",
    "back_off_clear",
    "holding",
    "angle_difference",
    "path_heading",
]


def angle_difference(a: float, b: float) -> float:
    """a - b wrapped into [-pi, pi), rad."""
    return (a - b + math.pi) % (2.0 * math.pi) - math.pi


def path_heading(waypoints, lookahead: float) -> float:
    """The heading (rad) from a path's first waypoint to its first waypoint ``lookahead`` m
    or more away (its last, on a shorter path)."""
    points = np.asarray(waypoints, dtype=np.float64)
    gaps = np.hypot(*(points[:, :2] - points[0, :2]).T)
    far = np.flatnonzero(gaps >= lookahead)
    d = points[far[0] if far.size else -1, :2] - points[0, :2]
    return math.atan2(d[1], d[0])


@dataclasses.dataclass(frozen=True)
class RecoveryOptions:
    window: float = 3.0  # s without progress
    distance: float = 0.15  # m the C.G. moves at most in that window
    effort: float = 0.25  # mean |action| of the window: the motors are asked to move it
    back_command: float = 0.5  # normalized motor command backing off
    back_time: float = 1.5  # s
    back_distance: float = 1.0  # m behind the chassis that must keep the clearance
    limit: int = 5  # recoveries a run
    turn_angle: float = math.radians(45.0)  # rad off the new path's heading that asks a turn
    turn_tolerance: float = math.radians(10.0)  # rad: the turn ends this near
    turn_command: float = 1.0  # normalized motor command, counter-driven, while turning
    turn_time: float = 4.0  # s at most
    turn_lookahead: float = 0.5  # m along the new path that sets its heading


class StallMonitor:
    """Watches the measured C.G. and the commands of each control step (:meth:`observe`)
    and says what to do next (:meth:`command`: None for the controller, or the motors'
    command of a back-off or of a turn on the spot)."""

    def __init__(self, dt: float, options: RecoveryOptions | None = None):
        self.options = options or RecoveryOptions()
        self.dt = dt
        size = max(int(round(self.options.window / dt)), 2)
        self._positions = collections.deque(maxlen=size)
        self._efforts = collections.deque(maxlen=size)
        self._backing = 0  # control steps of back-off left
        self._turning = 0  # control steps of the turn left
        self._target = 0.0  # rad, the heading the turn ends at
        self.recoveries = 0

    def observe(self, position, action, on_hold: bool = False) -> bool:
        """Record a control step; True when the rover has just stalled (a recovery starts).
        ``on_hold``: the reference stands on R4's wait (:func:`holding`): the rover is
        asked to stand, so the window starts again after it."""
        if on_hold:
            self._positions.clear()
            self._efforts.clear()
            return False
        self._positions.append(np.array(position[:2], dtype=np.float64))
        if len(action) == 2:  # np.mean(np.abs(action)) of the two motors: the same operations
            self._efforts.append((abs(float(action[0])) + abs(float(action[1]))) / 2.0)
        else:
            self._efforts.append(float(np.mean(np.abs(action))))
        o = self.options
        if self._backing or self._turning or self.recoveries >= o.limit:
            return False
        full = len(self._positions) == self._positions.maxlen
        if not full:
            return False
        moved = vector_norm(self._positions[-1] - self._positions[0])
        if moved < o.distance and float(np.mean(self._efforts)) >= o.effort:
            self.recoveries += 1
            self._positions.clear()
            self._efforts.clear()
            return True
        return False

    def back_off(self, clear_behind: bool) -> None:
        """Start a back-off (if the track behind keeps its clearance)."""
        if clear_behind:
            self._backing = max(int(round(self.options.back_time / self.dt)), 1)

    def turn(self, target: float, heading: float) -> bool:
        """Start a turn on the spot toward heading ``target`` (rad) from ``heading`` where it is
        more than ``turn_angle`` off (True), else nothing (False). The caller has checked
        the turn's clearance."""
        if abs(angle_difference(target, heading)) <= self.options.turn_angle:
            return False
        self._target = float(target)
        self._turning = max(int(round(self.options.turn_time / self.dt)), 1)
        return True

    @property
    def turning(self) -> bool:
        """Whether a turn on the spot is under way."""
        return self._turning > 0

    def command(self, heading: float = 0.0, clear: bool = True):
        """The motors' command of this control step while backing off or turning, else
        None; with it the event of the step: ``"backed"`` on the step a back-off ends (the
        loop re-plans then), ``"turned"`` on the step a turn ends (the heading within
        ``turn_tolerance`` of its target, its time spent, or ``clear`` False: the turn's
        swept footprint would touch an obstacle; the controller takes over at once), else
        None."""
        if self._backing:
            self._backing -= 1
            c = -self.options.back_command
            return np.array([c, c]), "backed" if self._backing == 0 else None
        if self._turning:
            error = angle_difference(self._target, heading)
            if abs(error) <= self.options.turn_tolerance or not clear:
                self._turning = 0
                return None, "turned"
            self._turning -= 1
            c = math.copysign(self.options.turn_command, error)  # left turn: right forward
            return np.array([-c, c]), "turned" if self._turning == 0 else None
        return None, None

    @staticmethod
    def behind(position, heading: float, distance: float) -> np.ndarray:
        """The point ``distance`` m behind a C.G. at ``position`` facing ``heading``."""
        return np.asarray(position[:2]) - distance * np.array(
            [math.cos(heading), math.sin(heading)]
        )


def holding(reference) -> bool:
    """Whether the reference stands on the hold of R4's wait (a governed reference's
    ``GovernedReference.on_hold``; a plain reference never holds). A rover asked to stand
    there does not stall, whatever its commands (a controller holding it on sand may ask
    0.2-0.4 of the motors' range)."""
    on_hold = getattr(reference, "on_hold", None)
    return False if on_hold is None else on_hold()


def back_off_clear(world, position, heading: float, t: float, distance: float) -> bool:
    """R5's check before a back-off: whether the point ``distance`` m behind a C.G. at
    ``position`` facing ``heading`` keeps R4's clearance (``schedule.CLEARANCE``, m from
    the rover's centre to the nearest obstacle surface at time t: the footprint and a
    0.5 m margin)."""
    behind = StallMonitor.behind(position, heading, distance)
    return float(world.clearance(behind, t)) >= CLEARANCE


def pivot_clearance(world, position, heading: float, t: float) -> float:
    """K12's clearance check (docs/model.md K12), m: how far the footprint swept by a turn on
    the spot stays off the nearest obstacle surface at time t. The rover turns about the
    midpoint of its driven rear axle, ``ROVER.rear_axle`` behind the C.G. at ``position``
    facing ``heading``: over every angle of the turn its footprint circle
    (``ROVER.footprint_radius`` about the C.G.) stays inside the circle of radius
    footprint + rear_axle about that point, and touches its edge at some angle, so this is
    that point's distance to the surfaces less that radius (< 0: some angle of the turn
    touches an obstacle)."""
    axle = StallMonitor.behind(position, heading, ROVER.rear_axle)
    return float(world.clearance(axle, t)) - (ROVER.footprint_radius + ROVER.rear_axle)


def pivot_allowed(world, m, pivot_speed: float) -> bool:
    """K12's check of a control step: counter-driving the wheels may start or go on (the
    controller's ``pivot_clear``) when the rover moves at ``pivot_speed`` or faster (K12
    gives no pivot share then) or the turn's swept footprint keeps off every obstacle
    (:func:`pivot_clearance` >= 0 at the measured C.G., heading and time)."""
    if abs(float(m.velocity[0])) >= pivot_speed:
        return True
    return pivot_clearance(world, m.position, m.heading, m.t) >= 0.0
