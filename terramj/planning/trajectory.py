"""Timed paths, and from the planner's polyline to a reference the rover can follow
(docs/model.md, R1-R4).

* :class:`Reference`: a polyline on a time schedule, the one timed-path type: the
  planner's result, the controllers' reference, the ``follow_path`` task and the figures
  move a point along a path in time with it.
* :func:`smooth_path`: each corner of the polyline becomes a circular arc (a fillet) tangent
  to both segments, of the radius the lateral-acceleration limit asks for at the nominal
  speed, shrunk where the segments are short or where the arc would come closer to an
  obstacle than the polyline's own clearance there (R1). Sampled every ``spacing`` m.
* :func:`timed_reference`: a forward-backward pass over the samples (R2): the speed never
  exceeds the nominal speed nor sqrt(a_lat / curvature), grows at most at ``accel`` and falls
  at most at ``brake`` (m/s^2), starts at the rover's speed and ends at rest.
* :class:`GovernedReference`: the reference governor (R3): the reference clock tau runs at a
  rate g in [0, 1 + catch_up] of real time. When the tracking point falls behind along the
  track by more than ``lag_start`` m the rate falls linearly, to 0 at ``lag_start +
  lag_span``; when the rover keeps up and the clock is late, it runs faster, by at most
  ``catch_up`` and never above the path's curvature and nominal speed limits. The clock
  never runs backward; with the rover on schedule it adds no delay.
"""

from __future__ import annotations

import math

import numpy as np

from terramj.util.small import interp_pair, segment_velocity
from terramj.util.small import norm as vector_norm
from terramj.world.obstacles import surface_distance

__all__ = [
    "Reference",
    "arc_length",
    "speed_profile",
    "smooth_path",
    "timed_reference",
    "retimed",
    "waited",
    "GovernedReference",
    "path_speed_limit",
    "contour_error",
    "contour_errors",
]


def arc_length(points) -> np.ndarray:
    """Arc length (m) at each point of a polyline (N, 2), from 0 at the first."""
    seg = np.linalg.norm(np.diff(np.asarray(points, dtype=np.float64), axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def speed_profile(ds, limit, start_speed: float, accel: float, brake: float) -> np.ndarray:
    """The forward-backward pass (docs/model.md R2): speeds (m/s) at samples ``ds`` (m) apart
    that stay under ``limit`` (one per sample), start at ``start_speed`` (at most the first
    limit) and change by at most ``accel`` forward and ``brake`` backward (m/s^2):
    v_i^2 <= v_(i-1)^2 + 2 accel ds and v_i^2 <= v_(i+1)^2 + 2 brake ds."""
    v = np.array(limit, dtype=np.float64)
    v[0] = min(v[0], start_speed)
    for i in range(1, len(v)):  # accelerate
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * accel * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):  # brake
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * brake * ds[i]))
    return v


class Reference:
    """A polyline traversed on a time schedule: ``waypoints`` (N, 2) m at ``times`` (N,) s.

    A schedule timed by a speed profile (:func:`terramj.planning.trajectory.timed_reference`) also
    carries ``speed``, the scheduled speed at each waypoint, and ``speed_limit``, the path's
    own limit there (curvature and nominal speed, without the acceleration phases: what a
    governor may catch up to); both m/s, None otherwise.
    """

    def __init__(self, waypoints, times, speed=None, speed_limit=None):
        self.waypoints = np.asarray(waypoints, dtype=np.float64)
        self.times = np.asarray(times, dtype=np.float64)
        if self.waypoints.ndim != 2 or self.waypoints.shape[1] != 2 or len(self.waypoints) < 2:
            raise ValueError("waypoints must be an (N >= 2) x 2 array")
        if self.times.shape != (len(self.waypoints),) or np.any(np.diff(self.times) <= 0):
            raise ValueError("times must be increasing, one per waypoint")
        # the columns, contiguous: what np.interp reads at every position() call
        self._x = np.ascontiguousarray(self.waypoints[:, 0])
        self._y = np.ascontiguousarray(self.waypoints[:, 1])
        self.speed = None if speed is None else np.asarray(speed, dtype=np.float64)
        self.speed_limit = (
            None if speed_limit is None else np.asarray(speed_limit, dtype=np.float64)
        )

    @classmethod
    def from_path(
        cls,
        waypoints,
        speed: float,
        accel: float = 0.5,
        t0: float = 0.0,
        start_speed: float = 0.0,
        corner_gain: float = 2.0,
        samples_per_m: float = 2.0,
    ) -> Reference:
        """Retime a polyline with an acceleration-limited speed profile.

        Starts at ``start_speed``, accelerates and decelerates at ``accel`` (m/s^2) toward
        ``speed``, and slows at each corner of turning angle dtheta (rad) to
        speed / (1 + corner_gain dtheta); it ends at rest. The planner's schedule assumes
        the nominal speed from t0 on; a rover at rest, or one at a sharp corner on loose sand,
        cannot follow that, so the closed loop follows this schedule instead.
        """
        if not (speed > 0 and accel > 0 and start_speed >= 0):
            raise ValueError("speed and accel must be > 0 and start_speed >= 0")
        pts = np.asarray(waypoints, dtype=np.float64)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 1e-9])
        pts = pts[keep]
        arc = arc_length(pts)
        n = max(int(arc[-1] * samples_per_m), 2)
        s = np.unique(np.concatenate([arc, np.linspace(0.0, arc[-1], n)]))
        limit = np.full(s.shape, float(speed))
        heading = np.arctan2(np.diff(pts[:, 1]), np.diff(pts[:, 0]))
        for k in range(1, len(pts) - 1):
            turn = abs(math.remainder(heading[k] - heading[k - 1], 2 * math.pi))
            limit[np.searchsorted(s, arc[k])] = speed / (1.0 + corner_gain * turn)
        limit[-1] = 0.0
        v = np.maximum(
            speed_profile(np.diff(s), limit, min(start_speed, speed), accel, accel), 0.05
        )
        dt = np.diff(s) / (0.5 * (v[1:] + v[:-1]))
        times = t0 + np.concatenate([[0.0], np.cumsum(dt)])
        xy = np.stack([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])], axis=1)
        return cls(xy, times)

    @property
    def end_time(self) -> float:
        return float(self.times[-1])

    def position(self, t):
        if isinstance(t, float) or np.ndim(t) == 0:  # one time: np.interp's bits, compiled
            return interp_pair(float(t), self.times, self._x, self._y)
        t = np.asarray(t, dtype=np.float64)
        return np.stack(
            [np.interp(t, self.times, self._x), np.interp(t, self.times, self._y)], axis=-1
        )

    def velocity(self, t: float) -> np.ndarray:
        """The velocity (m/s) of the segment under ``t``: zero before the start and from the
        end on (compiled: ``util.small.segment_velocity``)."""
        return segment_velocity(float(t), self.times, self._x, self._y)


def _segment_samples(a, b, spacing):
    n = max(int(math.ceil(np.linalg.norm(b - a) / spacing)), 1)
    return a + (b - a) * (np.arange(n) / n)[:, None]


def smooth_path(
    waypoints,
    radius: float,
    obstacles=(),
    spacing: float = 0.1,
    min_radius: float = 0.5,
    clearance: float = 1.4,
):
    """(points (N, 2), curvature (N,)) of the polyline with its corners filleted (R1).

    radius: the fillet radius wanted (m); each corner gets the largest radius <= ``radius``
    whose tangent points stay within half of each adjacent segment and whose arc comes no
    closer to the static ``obstacles`` (:class:`terramj.world.obstacles.Obstacle`; moving ones are
    ignored: the re-planning watches them) than
    ``clearance`` m or, where the polyline itself passes closer, than the polyline's two
    segments at that corner; a corner that allows less than ``min_radius`` stays sharp (its
    point gets curvature 1 / min_radius: the timing slows there). Curvature is signed (left
    turns positive).
    """
    pts = np.asarray(waypoints, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    pts = pts[keep]
    obstacles = [o for o in obstacles if o.is_static]
    if len(pts) < 2:
        raise ValueError("the path needs at least two distinct points")
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be finite and > 0 m, got {radius!r}")
    seg = np.diff(pts, axis=0)
    length = np.linalg.norm(seg, axis=1)
    unit = seg / length[:, None]
    # each interior corner: (tangent-in point, arc samples, tangent-out point)
    pieces = []
    for k in range(1, len(pts) - 1):
        u0, u1 = unit[k - 1], unit[k]
        cross = u0[0] * u1[1] - u0[1] * u1[0]
        turn = math.atan2(cross, float(u0 @ u1))  # signed turning angle
        if abs(turn) < 1e-6:
            continue
        half = 0.5 * abs(turn)
        r = min(radius, 0.5 * min(length[k - 1], length[k]) / math.tan(half))
        near = np.vstack(
            [
                _segment_samples(pts[k - 1], pts[k], spacing),
                _segment_samples(pts[k], pts[k + 1], spacing),
            ]
        )
        corner_clearance = min(float(surface_distance(obstacles, near, 0.0).min()), clearance)
        filleted = False
        while r >= min_radius:
            tangent = r * math.tan(half)
            start = pts[k] - u0 * tangent
            normal = np.array([-u0[1], u0[0]]) * math.copysign(1.0, turn)
            centre = start + normal * r
            a0 = math.atan2(start[1] - centre[1], start[0] - centre[0])
            n = max(int(math.ceil(r * abs(turn) / spacing)), 2)
            ang = a0 + turn * np.arange(n) / n
            arc = centre + r * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            if surface_distance(obstacles, arc, 0.0).min() >= corner_clearance - 1e-9:
                pieces.append((k, start, arc, pts[k] + u1 * tangent, math.copysign(1 / r, turn)))
                filleted = True
                break
            r *= 0.8
        if not filleted:  # a sharp corner: through its point, slowly
            pieces.append((k, pts[k], pts[k : k + 1], pts[k], math.copysign(1 / min_radius, turn)))
    out, curv = [], []
    here = pts[0]
    for _, start, arc, end, kappa in pieces:
        line = _segment_samples(here, start, spacing)
        out += [line, arc]
        curv += [np.zeros(len(line)), np.full(len(arc), kappa)]
        here = end
    line = _segment_samples(here, pts[-1], spacing)
    out += [line, pts[-1:]]
    curv += [np.zeros(len(line)), np.zeros(1)]
    points, kappa = np.vstack(out), np.concatenate(curv)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    return points[keep], kappa[keep]


def path_speed_limit(curvature, speed: float, lateral_accel: float) -> np.ndarray:
    """min(speed, sqrt(lateral_accel / |curvature|)) at each sample, m/s (R2)."""
    k = np.abs(np.asarray(curvature, dtype=np.float64))
    with np.errstate(divide="ignore"):
        return np.minimum(speed, np.sqrt(lateral_accel / np.maximum(k, 1e-12)))


def timed_reference(
    points,
    curvature,
    speed: float,
    accel: float,
    brake: float,
    lateral_accel: float,
    t0: float = 0.0,
    start_speed: float = 0.0,
    min_speed: float = 0.05,
) -> Reference:
    """The samples timed by the forward-backward pass (R2): a :class:`Reference` with its
    ``speed`` and its ``speed_limit`` (the curvature and nominal limits, without the
    acceleration phases: the governor's catch-up stays under it)."""
    for name, value in (
        ("speed", speed),
        ("accel", accel),
        ("brake", brake),
        ("lateral_accel", lateral_accel),
    ):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    limit = path_speed_limit(curvature, speed, lateral_accel)
    return _timed(
        np.asarray(points, dtype=np.float64), limit, accel, brake, t0, start_speed, min_speed
    )


def _timed(pts, limit, accel, brake, t0, start_speed, min_speed=0.05) -> Reference:
    """R2's pass over samples ``pts`` under the speed ``limit`` (m/s, one per sample)."""
    ds = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    end = np.array(limit, dtype=np.float64)
    end[-1] = 0.0  # it ends at rest
    v = speed_profile(ds, end, max(start_speed, 0.0), accel, brake)
    v_mean = np.maximum(0.5 * (v[1:] + v[:-1]), min_speed)
    times = t0 + np.concatenate([[0.0], np.cumsum(ds / v_mean)])
    return Reference(pts, times, speed=v, speed_limit=np.asarray(limit, dtype=np.float64))


def _piece(reference: Reference, arc: float, stop: float | None = None):
    """The samples of a timed ``reference`` from arc length ``arc`` (m) to ``stop`` (m; the
    end when None) and the path's own speed limit at each (m/s)."""
    wp = reference.waypoints
    s = arc_length(wp)
    index = int(np.clip(np.searchsorted(s, arc, side="right") - 1, 0, len(wp) - 2))
    point = np.array([np.interp(arc, s, wp[:, 0]), np.interp(arc, s, wp[:, 1])])
    if stop is None:
        return np.vstack([point, wp[index + 1 :]]), reference.speed_limit[index:]
    last = int(np.clip(np.searchsorted(s, stop, side="right") - 1, index, len(wp) - 2))
    end = np.array([np.interp(stop, s, wp[:, 0]), np.interp(stop, s, wp[:, 1])])
    pts = np.vstack([point, wp[index + 1 : last + 1], end])
    return pts, reference.speed_limit[np.r_[index : last + 1, last]]


def _distinct(pts, limit):
    """``pts`` and ``limit`` without the samples that repeat the one before (None: fewer than
    two left)."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    return None if keep.sum() < 2 else (pts[keep], limit[keep])


def retimed(
    reference: Reference,
    arc: float,
    cap: float,
    accel: float,
    brake: float,
    t0: float,
    start_speed: float = 0.0,
) -> Reference | None:
    """The rest of a timed ``reference`` from arc length ``arc`` (m) on, re-timed by R2 from
    ``start_speed`` at t0 under ``cap`` (m/s) as well as the path's own limit: R4's slowed
    schedule for letting a moving obstacle pass. Its ``speed_limit`` includes the cap (the
    governor does not catch up past it). None at the path's end."""
    if reference.speed_limit is None:
        raise ValueError("the reference carries no speed limit (not from timed_reference)")
    if not (math.isfinite(cap) and cap > 0):
        raise ValueError(f"cap must be finite and > 0 m/s, got {cap!r}")
    pts, limit = _piece(reference, arc)
    kept = _distinct(pts, np.minimum(limit, cap))
    if kept is None:  # at the end: nothing left to re-time
        return None
    return _timed(kept[0], kept[1], accel, brake, t0, start_speed)


def waited(
    reference: Reference,
    arc: float,
    wait: float,
    accel: float,
    brake: float,
    t0: float,
    start_speed: float = 0.0,
) -> Reference | None:
    """R4's wait: the rest of a timed ``reference`` from arc length ``arc`` (m) as a stop
    from ``start_speed`` (m/s) at t0 at the ``brake`` limit (m/s^2; it stops
    start_speed^2 / (2 brake) m on), a hold of ``wait`` s where it stops, then the rest
    re-timed by R2 from rest under the path's own limit. None at the path's end."""
    if reference.speed_limit is None:
        raise ValueError("the reference carries no speed limit (not from timed_reference)")
    if not (math.isfinite(wait) and wait > 0):
        raise ValueError(f"wait must be finite and > 0 s, got {wait!r}")
    total = float(arc_length(reference.waypoints)[-1])
    v0 = max(float(start_speed), 0.0)
    stop = min(arc + v0 * v0 / (2.0 * brake), total)
    rest = retimed(reference, stop, float(np.max(reference.speed_limit)), accel, brake, 0.0)
    if rest is None:
        return None
    braking = _distinct(*_piece(reference, arc, stop)) if stop > arc else None
    if braking is None:  # at rest already: the hold starts where the rover is asked to be
        pts, times, speed, limit = rest.waypoints[:1], np.array([t0]), [0.0], rest.speed_limit[:1]
    else:
        head = _timed(braking[0], braking[1], accel, brake, t0, v0)
        pts, times, speed, limit = head.waypoints, head.times, head.speed, head.speed_limit
    return Reference(
        np.vstack([pts, rest.waypoints]),
        np.concatenate([times, times[-1] + wait + rest.times]),
        np.concatenate([speed, rest.speed]),
        np.concatenate([limit, rest.speed_limit]),
    )


class GovernedReference:
    """A :class:`Reference` on a clock that waits for the rover (R3).

    ``advance(t, point)`` once per control step moves the clock; ``position(t)`` and
    ``velocity(t)`` then answer for times near t as the governed reference (the clock runs
    on at the current rate), so a controller uses it as it would a plain Reference.
    """

    def __init__(
        self,
        reference: Reference,
        lag_start: float = 0.05,
        lag_span: float = 0.3,
        catch_up: float = 0.2,
    ):
        self.reference = reference
        self.lag_start = float(lag_start)
        self.lag_span = float(lag_span)
        self.catch_up = float(catch_up)
        self.tau = float(reference.times[0])
        self.now = float(reference.times[0])
        self.rate = 1.0
        self.delay = 0.0  # s of real time the clock has fallen behind

    @property
    def waypoints(self):
        return self.reference.waypoints

    @property
    def end_time(self) -> float:
        """When the governed reference will end if the clock runs at rate 1 from now."""
        return self.now + max(self.reference.end_time - self.tau, 0.0)

    def _index(self, tau):
        times = self.reference.times
        return min(max(int(np.searchsorted(times, tau, side="right")) - 1, 0), len(times) - 2)

    def lag(self, point) -> float:
        """Along-track distance (m) of ``point`` behind the reference point now."""
        k = self._index(self.tau)
        tangent = self.reference.waypoints[k + 1] - self.reference.waypoints[k]
        tangent = tangent / max(vector_norm(tangent), 1e-12)
        return float((self.reference.position(self.tau) - np.asarray(point)) @ tangent)

    def advance(self, t: float, point) -> None:
        """Move the clock to real time ``t`` given the rover's tracking ``point``."""
        dt = t - self.now
        if dt < 0:
            raise ValueError("the governor's time only moves forward")
        lag = self.lag(point)
        rate = 1.0 - min(max((lag - self.lag_start) / self.lag_span, 0.0), 1.0)
        if rate >= 1.0 and self.delay > 0.0:
            k = self._index(self.tau)
            ref = self.reference
            speed = vector_norm(ref.velocity(self.tau))
            cap = 1.0 + self.catch_up
            if ref.speed_limit is not None and speed > 1e-9:
                cap = min(cap, float(ref.speed_limit[k + 1]) / speed)
            rate = max(1.0, min(cap, 1.0 + self.delay / max(dt, 1e-9)))
        self.rate = rate
        self.tau = min(self.tau + rate * dt, self.reference.end_time)
        self.delay = max(self.delay + (1.0 - rate) * dt, 0.0)
        self.now = t

    def schedule_speed(self) -> float:
        """The speed (m/s) of the schedule at the clock's point: what the rover would be
        asked for if the clock did not wait for it."""
        return vector_norm(self.reference.velocity(self.tau))

    def on_hold(self) -> bool:
        """Whether the clock's point is on R4's hold: a schedule segment of speed exactly 0
        (a timed schedule's only one) before its end; not a clock waiting for a lagging rover."""
        return self.tau < self.reference.end_time and self.schedule_speed() == 0.0

    def _tau(self, t):
        if isinstance(t, float):
            return self.tau + self.rate * (t - self.now)
        return self.tau + self.rate * (np.asarray(t, dtype=np.float64) - self.now)

    def position(self, t):
        return self.reference.position(self._tau(t))

    def velocity(self, t) -> np.ndarray:
        return self.rate * self.reference.velocity(float(self._tau(t)))


def contour_error(point, path, near: int | None = None, window: int = 80) -> float:
    """Distance (m) from ``point`` to the polyline ``path`` (N, 2); with ``near`` (a sample
    index), only the segments within ``window`` samples of it are searched."""
    p = np.asarray(path, dtype=np.float64)
    if near is not None:
        lo, hi = max(near - window, 0), min(near + window + 1, len(p))
        p = p[lo:hi]
    if len(p) < 2:
        return float(np.linalg.norm(np.asarray(point) - p[0]))
    a, b = p[:-1], p[1:]
    ab = b - a
    t = np.clip(
        np.einsum("ij,ij->i", np.asarray(point) - a, ab)
        / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18),
        0.0,
        1.0,
    )
    return float(np.min(np.linalg.norm(a + ab * t[:, None] - point, axis=1)))


def contour_errors(points, path, nears, window: int = 80, chunk: int = 128) -> np.ndarray:
    """:func:`contour_error` of each point (n, 2) with its ``near`` index (n,), in one pass:
    the same operations on each point's window (a window cut by the path's end repeats its
    last segment, which leaves the minimum as it is), ``chunk`` points at a time (their
    temporaries stay in the processor's cache)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    p = np.asarray(path, dtype=np.float64)
    nears = np.asarray(nears, dtype=np.int64).reshape(-1)
    if len(p) < 2:
        return np.linalg.norm(points - p[0], axis=1)
    out = np.empty(len(points))
    for i in range(0, len(points), chunk):
        out[i : i + chunk] = _window_distances(
            points[i : i + chunk], p, nears[i : i + chunk], window
        )
    return out


def _window_distances(points, p, nears, window):
    lo = np.maximum(nears - window, 0)
    hi = np.minimum(nears + window + 1, len(p))  # each window: p[lo:hi]
    index = np.minimum(lo[:, None] + np.arange(2 * window)[None, :], (hi - 2)[:, None])
    a, b = p[index], p[index + 1]
    ab = b - a
    d = points[:, None, :] - a
    t = np.clip(
        np.einsum("nij,nij->ni", d, ab) / np.maximum(np.einsum("nij,nij->ni", ab, ab), 1e-18),
        0.0,
        1.0,
    )
    return np.min(np.linalg.norm(a + ab * t[:, :, None] - points[:, None, :], axis=2), axis=1)
