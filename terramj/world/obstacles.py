"""The world the rover drives in: static and moving obstacles, entrapment regions, a field.

One model shared by the dm_control task, the planner and the plots, so all three see the same
world. Lengths in m, speeds in m/s, times in s; the field spans [0, X_max] x [0, Y_max] with
its origin at a corner (docs/model.md, scenario: about 105 m x 105 m).

* :class:`Obstacle`: a cylinder or cone of ``radius`` (its footprint), static
  (``velocity == (0, 0)``), moving at constant velocity and reflecting at the field border
  (its footprint stays inside), or following a closed waypoint loop at ``speed``.
* :class:`EntrapmentRegion`: a circular patch of much softer soil (``snow`` by default) that
  the soil coupling really uses: a rover that drives in bogs down.
* :class:`World`: field, start, goal, obstacles and regions; vectorized positions at time t.
* :func:`make_world`: seeded layouts that never block the start or the goal.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from terramj.physics import soil as soil_lib
from terramj.util.names import unknown_name

__all__ = [
    "Obstacle",
    "EntrapmentRegion",
    "World",
    "make_world",
    "surface_distance",
    "LAYOUTS",
    "CORRIDOR_RADII",
    "CORRIDOR_WIDTH",
    "FIELD",
    "START",
    "GOAL",
]

FIELD = (105.0, 105.0)
START = (5.0, 5.0)
GOAL = (100.0, 100.0)
LAYOUTS = ("random", "reference", "corridor")
#: The corridor layout: obstacle radii (m), and how far (m) the centres of its half on the
#: line lie from the straight line start -> goal at most.
CORRIDOR_RADII = (4.0, 10.0)
CORRIDOR_WIDTH = 4.0
SHAPES = ("cylinder", "cone")


def _pair(name, value):
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of numbers (x, y), got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return (x, y)


@numba.njit(cache=True, nogil=True, inline="always")
def _reflect(u, lo, hi):
    """Coordinate u reflected into [lo, hi] (a triangle wave) and the velocity sign there."""
    span = hi - lo
    if span <= 0.0:
        return 0.5 * (lo + hi), 0.0
    s = (u - lo) % (2.0 * span)
    if s <= span:
        return lo + s, 1.0
    return lo + 2.0 * span - s, -1.0


@numba.njit(cache=True, nogil=True)
def _fold(u, lo, hi):
    """:func:`_reflect` over an array of coordinates: (positions, velocity signs)."""
    flat = u.ravel()
    pos, sign = np.empty_like(flat), np.empty_like(flat)
    for k in range(flat.size):
        pos[k], sign[k] = _reflect(flat[k], lo, hi)
    return pos.reshape(u.shape), sign.reshape(u.shape)


@numba.njit(cache=True, nogil=True)
def linear_states(center, velocity, lo, hi, t, pos, vel):
    """Constant-velocity motion reflected into [lo, hi] per axis (rows: obstacles).

    Writes positions and velocities at time t into ``pos`` and ``vel`` (k, 2). The
    allocation-free form of :meth:`Obstacle.state`, used every physics step.
    """
    for i in range(center.shape[0]):
        for a in range(2):
            pos[i, a], sign = _reflect(center[i, a] + velocity[i, a] * t, lo[i, a], hi[i, a])
            vel[i, a] = sign * velocity[i, a]


@numba.njit(cache=True, nogil=True)
def linear_positions_into(center, velocity, lo, hi, t, out, rows):
    """:func:`linear_states`' positions at time t written into ``out[rows[i], :2]`` (a
    simulator's mocap positions), every physics step without a temporary."""
    for i in range(center.shape[0]):
        for a in range(2):
            out[rows[i], a] = _reflect(center[i, a] + velocity[i, a] * t, lo[i, a], hi[i, a])[0]


@numba.njit(cache=True, nogil=True)
def linear_positions_at(center, velocity, lo, hi, times, out):
    """:func:`linear_states`' positions at each of ``times`` (n,) written into ``out``
    (n, k, 2): :func:`linear_positions_into` at each time, all times in one call."""
    rows = np.arange(center.shape[0])
    for j in range(times.shape[0]):
        linear_positions_into(center, velocity, lo, hi, times[j], out[j], rows)


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """An obstacle: ``center`` (m, at t = 0), footprint ``radius`` (m), ``velocity`` (m/s).

    ``waypoints``: optional closed loop of (x, y) points followed at ``speed`` (m/s) from the
    first one (then ``center`` is the first waypoint and ``velocity`` is ignored).
    ``shape``: "cylinder" or "cone"; ``height`` (m) is for rendering and contacts.
    """

    center: tuple
    radius: float
    velocity: tuple = (0.0, 0.0)
    shape: str = "cylinder"
    height: float = 1.5
    waypoints: tuple | None = None
    speed: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "center", _pair("Obstacle.center", self.center))
        object.__setattr__(self, "velocity", _pair("Obstacle.velocity", self.velocity))
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"Obstacle.radius must be finite and > 0, got {self.radius!r}")
        if self.shape not in SHAPES:
            raise ValueError(f"Obstacle.shape must be one of {SHAPES}, got {self.shape!r}")
        if not (math.isfinite(self.height) and self.height > 0):
            raise ValueError(f"Obstacle.height must be > 0, got {self.height!r}")
        if self.waypoints is not None:
            points = tuple(
                _pair(f"Obstacle.waypoints[{i}]", p) for i, p in enumerate(self.waypoints)
            )
            if len(points) < 2:
                raise ValueError("Obstacle.waypoints needs at least 2 points")
            if not (math.isfinite(self.speed) and self.speed >= 0):
                raise ValueError(f"Obstacle.speed must be >= 0, got {self.speed!r}")
            object.__setattr__(self, "waypoints", points)
            object.__setattr__(self, "center", points[0])

    @property
    def is_static(self) -> bool:
        if self.waypoints is not None:
            return self.speed == 0.0
        return self.velocity == (0.0, 0.0)

    def state(self, t, bounds=FIELD):
        """(position, velocity) at times t (scalar or array): arrays (..., 2)."""
        t = np.asarray(t, dtype=np.float64)
        if self.waypoints is not None:
            return self._loop_state(t)
        pos, vel = [], []
        for axis in range(2):
            u = np.asarray(self.center[axis] + self.velocity[axis] * t, dtype=np.float64)
            if bounds is None:
                p, sign = u, np.ones_like(u)
            else:
                p, sign = _fold(np.atleast_1d(u), self.radius, bounds[axis] - self.radius)
                p, sign = p.reshape(u.shape), sign.reshape(u.shape)
            pos.append(p)
            vel.append(sign * self.velocity[axis])
        return np.stack(pos, axis=-1), np.stack(vel, axis=-1)

    def position(self, t, bounds=FIELD):
        return self.state(t, bounds)[0]

    def _loop_state(self, t):
        pts = np.array(self.waypoints + (self.waypoints[0],))
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        total = lengths.sum()
        if total == 0.0 or self.speed == 0.0:
            return np.broadcast_to(pts[0], t.shape + (2,)).copy(), np.zeros(t.shape + (2,))
        s = np.mod(self.speed * t, total)
        ends = np.cumsum(lengths)
        k = np.minimum(np.searchsorted(ends, s, side="right"), len(lengths) - 1)
        start = ends[k] - lengths[k]
        frac = ((s - start) / np.where(lengths[k] > 0, lengths[k], 1.0))[..., None]
        direction = seg[k] / np.where(lengths[k] > 0, lengths[k], 1.0)[..., None]
        return pts[k] + frac * seg[k], self.speed * direction


@dataclasses.dataclass(frozen=True)
class EntrapmentRegion:
    """A circular patch of soft soil: ``center`` (m), ``radius`` (m), ``soil`` (name or Soil)."""

    center: tuple
    radius: float
    soil: object = "snow"

    def __post_init__(self):
        object.__setattr__(self, "center", _pair("EntrapmentRegion.center", self.center))
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"EntrapmentRegion.radius must be > 0, got {self.radius!r}")
        object.__setattr__(self, "soil", soil_lib.get(self.soil))


@dataclasses.dataclass(frozen=True)
class World:
    """Field ``bounds`` (X_max, Y_max), ``start``, ``goal``, obstacles and entrapment regions."""

    obstacles: tuple = ()
    entrapments: tuple = ()
    bounds: tuple = FIELD
    start: tuple = START
    goal: tuple = GOAL

    def __post_init__(self):
        object.__setattr__(self, "bounds", _pair("World.bounds", self.bounds))
        if min(self.bounds) <= 0:
            raise ValueError(f"World.bounds must be > 0, got {self.bounds!r}")
        for name in ("start", "goal"):
            point = _pair(f"World.{name}", getattr(self, name))
            if not (0 <= point[0] <= self.bounds[0] and 0 <= point[1] <= self.bounds[1]):
                raise ValueError(f"World.{name} {point} is outside the field {self.bounds}")
            object.__setattr__(self, name, point)
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "entrapments", tuple(self.entrapments))
        for i, o in enumerate(self.obstacles):
            if not isinstance(o, Obstacle):
                raise ValueError(f"World.obstacles[{i}] must be an Obstacle")
        for i, e in enumerate(self.entrapments):
            if not isinstance(e, EntrapmentRegion):
                raise ValueError(f"World.entrapments[{i}] must be an EntrapmentRegion")
        # linear_motion: (index, centre, velocity, lo, hi) of the constant-velocity obstacles
        # (static ones included), the arrays ``linear_states`` reads; waypoint loops apart
        linear = [i for i, o in enumerate(self.obstacles) if o.waypoints is None]
        radius = np.array([[self.obstacles[i].radius] * 2 for i in linear]).reshape(-1, 2)
        object.__setattr__(
            self,
            "linear_motion",
            (
                np.array(linear, dtype=int),
                np.array([self.obstacles[i].center for i in linear]).reshape(-1, 2),
                np.array([self.obstacles[i].velocity for i in linear]).reshape(-1, 2),
                radius,
                np.asarray(self.bounds) - radius,
            ),
        )

    @property
    def planning_obstacles(self) -> tuple:
        """What a planner keeps clear of: every obstacle and every entrapment region."""
        return (*self.obstacles, *self.entrapments)

    @property
    def static_obstacles(self) -> tuple:
        return tuple(o for o in self.obstacles if o.is_static)

    @property
    def moving_obstacles(self) -> tuple:
        return tuple(o for o in self.obstacles if not o.is_static)

    @property
    def radii(self) -> np.ndarray:
        return np.array([o.radius for o in self.obstacles], dtype=np.float64)

    def obstacle_states(self, t: float):
        """(positions (N, 2), velocities (N, 2)) of every obstacle at time t (scalar)."""
        pos = np.empty((len(self.obstacles), 2))
        vel = np.empty((len(self.obstacles), 2))
        index, center, velocity, lo, hi = self.linear_motion
        if index.size:
            p, v = np.empty_like(center), np.empty_like(center)
            linear_states(center, velocity, lo, hi, float(t), p, v)
            pos[index], vel[index] = p, v
        for i, o in enumerate(self.obstacles):
            if o.waypoints is not None:
                pos[i], vel[i] = o.state(t, self.bounds)
        return pos, vel

    def clearance(self, points, t=0.0) -> np.ndarray:
        """Distance (m) from each point (..., 2) to the nearest obstacle surface at time t."""
        points = np.asarray(points, dtype=np.float64)
        if not self.obstacles:
            return np.full(points.shape[:-1], np.inf)
        pos, _ = self.obstacle_states(t)
        return self._to_surfaces(points, pos)

    def _to_surfaces(self, points, pos) -> np.ndarray:
        """Distance of each point (..., 2) to the nearest obstacle surface, the obstacles at
        ``pos`` ((N, 2), or one (N, 2) per point)."""
        return (np.linalg.norm(points[..., None, :] - pos, axis=-1) - self.radii).min(axis=-1)

    def clearances(self, points, times) -> np.ndarray:
        """:meth:`clearance` of each point (n, 2) at its own time (n,), m: the same
        operations as n calls, the distances of all of them at once."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        if not self.obstacles:
            return np.full(len(points), np.inf)
        pos = np.empty((len(times), len(self.obstacles), 2))
        index, center, velocity, lo, hi = self.linear_motion
        if index.size:
            linear = np.empty((len(times), len(index), 2))
            linear_positions_at(center, velocity, lo, hi, times, linear)
            pos[:, index] = linear
        for i, o in enumerate(self.obstacles):
            if o.waypoints is not None:
                pos[:, i] = [o.state(t, self.bounds)[0] for t in times]
        return self._to_surfaces(points, pos)

    def soil_map(self, base="seed_sand"):
        """The :class:`terramj.physics.soil.SoilMap` of this world: the entrapment regions over
        ``base`` (a soil, or a SoilMap whose patches and raster then lie under the regions)."""
        from terramj.physics.soil import SoilMap

        base = SoilMap.of(base)
        regions = tuple((*e.center, e.radius, e.soil) for e in self.entrapments)
        return dataclasses.replace(base, patches=regions + base.patches)  # raster kept


def surface_distance(obstacles, points, times, bounds=FIELD) -> np.ndarray:
    """Distance (m) from each point (n, 2), at its time (n,), to the nearest obstacle surface.

    The check of a time-parameterized path against moving obstacles (the planner's stage 2,
    the closed loop's re-planning trigger).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    times = np.broadcast_to(np.asarray(times, dtype=np.float64), points.shape[:1])
    d = np.full(len(points), np.inf)
    for o in obstacles:
        d = np.minimum(d, np.linalg.norm(points - o.position(times, bounds), axis=1) - o.radius)
    return d


def _keeps_clear(world_points, center, radius, margin):
    return all(math.dist(center, p) >= radius + margin for p in world_points)


def make_world(
    seed=0,
    layout="random",
    n_static=8,
    n_moving=3,
    n_entrapment=3,
    speed=(0.3, 1.0),
    bounds=FIELD,
    start=START,
    goal=GOAL,
    entrapment_soil="snow",
    horizon=120.0,
    margin=4.0,
) -> World:
    """A seeded world that never blocks the start or the goal.

    layout "random": obstacles anywhere in the field; "reference": mirrors the reference's
    figures, a cluster of obstacles near the start (0 to 20 m) and another midway, with the
    rest (moving obstacles, entrapment regions) around the diagonal; "corridor": clutter that
    blocks the straight line many times over, large static obstacles (radius 4 to 10 m,
    ``CORRIDOR_RADII``), half of them (as many as the line holds, 1 m apart) centred within
    ``CORRIDOR_WIDTH`` m of the straight line start -> goal, the rest and the moving
    obstacles and regions anywhere. Every obstacle and region
    keeps ``margin`` m clear of the start and goal; moving obstacles do so over ``horizon`` s.
    speed: (min, max) of the moving obstacles' speeds, m/s.
    """
    if layout not in LAYOUTS:
        raise ValueError(unknown_name("layout", layout, LAYOUTS))
    for name, value in (
        ("n_static", n_static),
        ("n_moving", n_moving),
        ("n_entrapment", n_entrapment),
    ):
        if int(value) != value or value < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    lo, hi = (float(v) for v in speed)
    if not 0 <= lo <= hi or not math.isfinite(hi):
        raise ValueError(f"speed must be (min, max) with 0 <= min <= max, got {speed!r}")
    bounds = _pair("bounds", bounds)
    placer = _Placer(np.random.default_rng(seed), bounds, (tuple(start), tuple(goal)), margin)
    reference = layout == "reference"
    field = (0.0, bounds[0], 0.0, bounds[1])
    if reference:  # a cluster near the start, another midway
        near = max(n_static // 2, 1) if n_static else 0
        regions = [(8.0, 20.0, 8.0, 20.0)] * near + [(40.0, 62.0, 40.0, 62.0)] * (n_static - near)
    else:
        regions = [field] * n_static
    radii = (1.0, 3.0) if reference else (1.5, 5.0)
    near_line = None
    if layout == "corridor":
        radii, near_line = CORRIDOR_RADII, (np.asarray(start, float), np.asarray(goal, float))
    obstacles = []
    on_line = (len(regions) + 1) // 2 if near_line is not None else 0
    for k, region in enumerate(regions):  # the corridor's half on the line first
        try:
            c, r = placer.place(region, radii, near=near_line if k < on_line else None)
        except ValueError:  # the line holds no more: the rest anywhere
            if k >= on_line:
                raise
            on_line = k
            c, r = placer.place(region, radii)
        shape = "cone" if placer.rng.uniform() < 0.3 else "cylinder"
        obstacles.append(Obstacle(c, r, shape=shape))
    region = (25.0, 80.0, 25.0, 80.0) if reference else field
    for _ in range(n_moving):
        obstacles.append(placer.moving(region, (lo, hi), horizon))
    region = (20.0, 85.0, 20.0, 85.0) if reference else field
    entrapments = []
    for _ in range(n_entrapment):
        c, r = placer.place(region, (2.5, 5.0))
        entrapments.append(EntrapmentRegion(c, r, entrapment_soil))
    return World(tuple(obstacles), tuple(entrapments), bounds, tuple(start), tuple(goal))


class _Placer:
    """Seeded placement of ``make_world``'s obstacles and regions: inside the field, clear
    of the start and goal (``keep``) by ``margin`` m, and 1 m apart from what was placed."""

    def __init__(self, rng, bounds, keep, margin):
        self.rng, self.bounds, self.keep, self.margin = rng, bounds, keep, margin
        self.placed = []

    def sample(self, region, radius_range, extra=1.0, near=None):
        """A centre and radius in ``region`` (x0, x1, y0, y1) that fits (not yet placed);
        ``near`` = (a, b): the centre within ``CORRIDOR_WIDTH`` m of the segment a -> b."""
        rng, bounds = self.rng, self.bounds
        for _ in range(2000):
            r = rng.uniform(*radius_range)
            if near is None:
                c = (rng.uniform(region[0], region[1]), rng.uniform(region[2], region[3]))
            else:
                a, b = near
                normal = np.array([a[1] - b[1], b[0] - a[0]]) / np.linalg.norm(b - a)
                u, w = rng.uniform(), rng.uniform(-CORRIDOR_WIDTH, CORRIDOR_WIDTH)
                c = tuple(float(v) for v in a + u * (b - a) + w * normal)
            if not (r <= c[0] <= bounds[0] - r and r <= c[1] <= bounds[1] - r):
                continue
            if not _keeps_clear(self.keep, c, r, self.margin):
                continue
            if any(math.dist(c, q) < r + qr + extra for q, qr in self.placed):
                continue
            return c, r
        raise ValueError("could not place every obstacle: too many for the field")

    def place(self, region, radius_range, near=None):
        """:meth:`sample`, kept clear of by everything placed after it."""
        c, r = self.sample(region, radius_range, near=near)
        self.placed.append((c, r))
        return c, r

    def moving(self, region, speeds, horizon) -> Obstacle:
        """A moving obstacle whose path keeps ``margin`` from the start and goal over
        ``horizon`` s (speed drawn from ``speeds`` = (min, max) m/s, any heading)."""
        t = np.linspace(0.0, horizon, int(horizon * 4) + 1)
        rng = self.rng
        for _ in range(2000):
            c, r = self.sample(region, (1.0, 2.0))
            heading = rng.uniform(0, 2 * math.pi)
            v = rng.uniform(*speeds)
            o = Obstacle(c, r, velocity=(v * math.cos(heading), v * math.sin(heading)))
            path = o.position(t, self.bounds)
            if all(
                np.min(np.linalg.norm(path - np.asarray(p), axis=1)) >= r + self.margin
                for p in self.keep
            ):
                return o
        raise ValueError("could not place a moving obstacle clear of the start and goal")
