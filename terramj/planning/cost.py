"""Path cost E26 on a time-parameterized path, with a hard clearance constraint.

Path encoding. A candidate is K free waypoints and a free end point, (K + 1) x 2 numbers in
field coordinates: the path is the polyline start -> w_1 ... w_K -> end, traversed at the
nominal speed v (m/s), the rover resting at its end until the horizon T_f. The end is free:
J1 pulls it onto the goal, and its X and Y over the iterations are the data of the reference's
Fig. 8. The planner returns the polyline with the goal as last point.

Cost (E26), both terms made dimensionless so that w1 = w2 = 0.5 weigh comparable things:
  * J1 = int_0^Tf |X(t) - X_g|^2 dt, exact per segment (quadratic in arc length), divided by
    J1 of the straight line start -> goal, D^3 / (3 v) (plus the rest at the goal).
  * J2 = int_0^Tf sum_i exp(-kappa d_i(t)^2) dt, d_i the distance from X(t) to the surface of
    obstacle or entrapment region i at time t (moving obstacles where they are at t), divided
    by the straight line's travel time D / v. Midpoint rule, ``ds`` m apart. kappa = 0.5 m^-2
    by default: the risk falls to 1/e at 1.4 m from a surface and is negligible beyond 5 m.
    (The source's d is measured to the centre; to the surface is what a radius-aware risk
    needs.)
  * Hard clearance: every point of the path keeps ``footprint + margin`` m from every obstacle
    and region surface: exact segment-circle distances for static ones, at the sample times
    for moving ones. A violation adds ``penalty`` per metre of depth and marks the path
    infeasible; the planner never returns an infeasible path as a success.
  * Length: E26 alone does not measure path length. J1 weighs a detour by the squared distance
    to the goal where it happens, so detours near the goal are almost free, and on the
    reference layouts E26 alone returns paths 5 to 15 % longer than the shortest safe path.
    The reference claims the shortest safe path, so terramj adds w_L * L / D (path length over
    the straight-line distance, w_L = 1 by default; w_L = 0 gives E26 as printed).
  * Field bounds: the swarm clips waypoints into the field, a convex box, so the polyline stays
    inside it.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from terramj.vehicle.rover import ROVER
from terramj.world.obstacles import FIELD, EntrapmentRegion, Obstacle

__all__ = ["PlanningProblem", "ROVER_FOOTPRINT"]

#: Radius (m) of the circle around the rover's C.G. that holds all of it (chassis and wheels).
ROVER_FOOTPRINT = ROVER.footprint_radius


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _path_costs(
    paths,
    goal,
    v,
    horizon,
    kappa,
    w1,
    w2,
    wl,
    j1_ref,
    t_ref,
    required,
    penalty,
    ds,
    sc,
    sr,
    moving_t0,
    moving_dt,
    moving_pos,
    mr,
    footprint,
    goal_leg,
    terrain_risk,
    terrain_nogo,
    terrain_cell,
    out,
):
    P, n = paths.shape[0], paths.shape[1]
    tny, tnx = terrain_risk.shape
    ns, nm, nt = sc.shape[0], mr.shape[0], moving_pos.shape[0]
    for p in range(P):
        j1 = 0.0
        j2 = 0.0
        viol = 0.0
        clear = 1e300
        t = 0.0
        segments = n - 1 + (1 if goal_leg else 0)
        for k in range(segments):
            ax, ay = paths[p, k, 0], paths[p, k, 1]
            if k < n - 1:
                bx, by = paths[p, k + 1, 0], paths[p, k + 1, 1]
            else:
                bx, by = goal[0], goal[1]
            dx, dy = bx - ax, by - ay
            L = math.sqrt(dx * dx + dy * dy)
            # static clearance: exact segment-circle distances
            for i in range(ns):
                cx, cy = sc[i, 0] - ax, sc[i, 1] - ay
                u = 0.0
                if L > 0.0:
                    u = min(max((cx * dx + cy * dy) / (L * L), 0.0), 1.0)
                qx, qy = cx - u * dx, cy - u * dy
                d = math.sqrt(qx * qx + qy * qy) - sr[i]
                if d - footprint < clear:
                    clear = d - footprint
                if d < required:
                    viol += required - d
            if k >= n - 1 or L == 0.0:
                continue  # the goal leg is checked for clearance only
            ex, ey = dx / L, dy / L
            # J1 closed form over the part of the segment before the horizon
            Lh = min(L, max(v * (horizon - t), 0.0))
            a_x, a_y = ax - goal[0], ay - goal[1]
            j1 += (
                (a_x * a_x + a_y * a_y) * Lh + (a_x * ex + a_y * ey) * Lh * Lh + Lh * Lh * Lh / 3.0
            ) / v
            # J2 and moving clearance at samples
            m = max(1, int(math.ceil(L / ds)))
            h = L / m
            for q in range(m):
                s = (q + 0.5) * h
                ts = t + s / v
                px, py = ax + ex * s, ay + ey * s
                # terrain (P6): the cell's risk, and no-go cells (dilated) as a violation
                ti = min(max(int(math.floor(px / terrain_cell)), 0), tnx - 1)
                tj = min(max(int(math.floor(py / terrain_cell)), 0), tny - 1)
                risk = terrain_risk[tj, ti]
                if terrain_nogo[tj, ti] > 0.0:
                    viol += h
                for i in range(ns):
                    d = math.sqrt((px - sc[i, 0]) ** 2 + (py - sc[i, 1]) ** 2) - sr[i]
                    if d < 0.0:
                        d = 0.0
                    e = kappa * d * d
                    if e < 40.0:
                        risk += math.exp(-e)
                if nm > 0:
                    f = (ts - moving_t0) / moving_dt
                    g = int(math.floor(f))
                    if g < 0:
                        g, f = 0, 0.0
                    if g >= nt - 1:
                        g, f = nt - 2, 1.0
                    else:
                        f -= g
                    for i in range(nm):
                        ox = moving_pos[g, i, 0] * (1 - f) + moving_pos[g + 1, i, 0] * f
                        oy = moving_pos[g, i, 1] * (1 - f) + moving_pos[g + 1, i, 1] * f
                        d = math.sqrt((px - ox) ** 2 + (py - oy) ** 2) - mr[i]
                        if d - footprint < clear:
                            clear = d - footprint
                        if d < required:
                            viol += (required - d) * h
                        if d < 0.0:
                            d = 0.0
                        e = kappa * d * d
                        if e < 40.0:
                            risk += math.exp(-e)
                if ts <= horizon:
                    j2 += risk * h / v
            t += L / v
        ex_, ey_ = paths[p, n - 1, 0] - goal[0], paths[p, n - 1, 1] - goal[1]
        if t < horizon:
            j1 += (horizon - t) * (ex_ * ex_ + ey_ * ey_)
        # the length term counts the leg to the goal, the way the path is returned
        leg = math.sqrt(ex_ * ex_ + ey_ * ey_) / v if goal_leg else 0.0
        out[p, 0] = w1 * j1 / j1_ref + w2 * j2 / t_ref + wl * (t + leg) / t_ref + penalty * viol
        out[p, 1] = j1
        out[p, 2] = j2
        out[p, 3] = viol
        out[p, 4] = clear


@dataclasses.dataclass
class PlanningProblem:
    """Start, goal, field and obstacles of one planning call, with the cost's parameters.

    obstacles: :class:`Obstacle` (static or moving) and :class:`EntrapmentRegion` (static
    no-go circles). t0: the absolute time at which the rover leaves ``start`` (re-planning);
    moving obstacles are where their model puts them when the rover passes. start_speed
    (m/s) and accel (m/s^2): a rover that leaves ``start`` slower than ``speed`` reaches it
    at ``accel`` (P1: the arrival time at arc length S is t0 + tau(S)); None: at ``speed``
    from t0 on, tau(S) = S / speed.
    """

    start: tuple
    goal: tuple
    obstacles: tuple = ()
    bounds: tuple = FIELD
    speed: float = 1.0
    horizon: float | None = None
    kappa: float = 0.5
    w1: float = 0.5
    w2: float = 0.5
    w_length: float = 1.0
    footprint: float = ROVER_FOOTPRINT
    margin: float = 0.5
    penalty: float = 100.0
    ds: float = 1.0
    t0: float = 0.0
    moving_dt: float = 0.1
    start_speed: float | None = None
    accel: float | None = None
    terrain: object = None  # a planning.traversability.Traversability (P6), or None

    def __post_init__(self):
        self.start = np.array(self.start, dtype=np.float64).reshape(2)
        self.goal = np.array(self.goal, dtype=np.float64).reshape(2)
        self.bounds = np.array(self.bounds, dtype=np.float64).reshape(2)
        for name in ("speed", "kappa", "ds", "moving_dt"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        for name in ("w1", "w2", "w_length", "footprint", "margin", "penalty"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        for name, point in (("start", self.start), ("goal", self.goal)):
            if not (
                np.all(np.isfinite(point)) and np.all(point >= 0) and np.all(point <= self.bounds)
            ):
                raise ValueError(
                    f"{name} {point.tolist()} is outside the field {self.bounds.tolist()}"
                )
        static_c, static_r, moving = [], [], []
        for i, o in enumerate(self.obstacles):
            if isinstance(o, EntrapmentRegion) or (isinstance(o, Obstacle) and o.is_static):
                static_c.append(o.center)
                static_r.append(o.radius)
            elif isinstance(o, Obstacle):
                moving.append(o)
            else:
                raise ValueError(f"obstacles[{i}] must be an Obstacle or EntrapmentRegion")
        self.obstacles = tuple(self.obstacles)
        self.static_centers = np.array(static_c, dtype=np.float64).reshape(-1, 2)
        self.static_radii = np.array(static_r, dtype=np.float64)
        self.moving = tuple(moving)
        self.distance = float(np.linalg.norm(self.goal - self.start))
        if self.distance == 0.0:
            raise ValueError("start and goal coincide")
        self.t_ref = self.distance / self.speed
        if self.horizon is None:
            self.horizon = 1.6 * self.t_ref
        if not self.horizon >= self.t_ref:
            raise ValueError("horizon must be at least the straight-line travel time")
        self.j1_ref = self.distance**3 / (3.0 * self.speed)
        if self.start_speed is not None:
            if not (math.isfinite(self.start_speed) and self.start_speed >= 0):
                raise ValueError(f"start_speed must be finite and >= 0, got {self.start_speed!r}")
            if self.accel is None or not (math.isfinite(self.accel) and self.accel > 0):
                raise ValueError(
                    f"accel must be finite and > 0 with start_speed, got {self.accel!r}"
                )
        self._tabulate_moving()
        if self.terrain is None:
            self._terrain_arrays = (np.zeros((1, 1)), np.zeros((1, 1)), 1.0)
        else:
            reach = self.required_clearance + 0.5 * self.ds  # no sample may miss a no-go cell
            self._terrain_arrays = (
                np.ascontiguousarray(self.terrain.risk, dtype=np.float64),
                self.terrain.kernel_mask(reach),
                float(self.terrain.cell),
            )

    def arrival_time(self, arc) -> np.ndarray:
        """Absolute time (s) at which the rover reaches arc length ``arc`` (m) of a path (P1)."""
        arc = np.asarray(arc, dtype=np.float64)
        v = self.speed
        if self.start_speed is None or self.start_speed >= v:
            return self.t0 + arc / v
        v0, a = self.start_speed, self.accel
        ramp = (v * v - v0 * v0) / (2.0 * a)  # m to reach the nominal speed
        early = (np.sqrt(v0 * v0 + 2.0 * a * np.minimum(arc, ramp)) - v0) / a
        return self.t0 + early + np.maximum(arc - ramp, 0.0) / v

    def _tabulate_moving(self):
        """Positions of the moving obstacles on the kernel's time grid from t0 (any motion
        model). The kernel times a path at the nominal speed (t0 + S / v); the grid holds the
        obstacles where they are when the rover really arrives at that S (P1)."""
        span = self.horizon * 3.0  # long detours take longer than the horizon
        times = self.t0 + np.arange(0.0, span + self.moving_dt, self.moving_dt)
        if self.moving:
            real = self.arrival_time((times - self.t0) * self.speed)
            pos = np.stack([o.position(real, tuple(self.bounds)) for o in self.moving], axis=1)
        else:
            pos = np.zeros((2, 0, 2))
            times = np.array([self.t0, self.t0 + self.moving_dt])
        self.moving_times = times
        self.moving_positions = np.ascontiguousarray(pos)
        self.moving_radii = np.array([o.radius for o in self.moving], dtype=np.float64)

    @property
    def required_clearance(self) -> float:
        """Distance (m) the path's centre line keeps from every obstacle surface."""
        return self.footprint + self.margin

    def static_only(self) -> PlanningProblem:
        """The same problem without the moving obstacles (stage 1 of the planner)."""
        return dataclasses.replace(
            self,
            obstacles=tuple(
                o for o in self.obstacles if not (isinstance(o, Obstacle) and not o.is_static)
            ),
            horizon=self.horizon,
        )

    def goal_cost(self, points) -> np.ndarray:
        """J1's integrand at ``points`` (..., 2): |X - X_g|^2, m^2 (Fig. 4)."""
        return np.sum((np.asarray(points, dtype=np.float64) - self.goal) ** 2, axis=-1)

    def risk(self, points, t=None) -> np.ndarray:
        """J2's integrand at ``points`` (..., 2): sum_i exp(-kappa d_i^2), d_i the distance
        (m, 0 inside) to the surface of obstacle or region i, moving ones where they are at
        absolute time t (s, default t0) (Fig. 5). The kernel's cut-off (kappa d^2 >= 40
        counts 0) is kept."""
        pts = np.asarray(points, dtype=np.float64)
        t = self.t0 if t is None else float(t)
        centres = [self.static_centers]
        if self.moving:
            centres.append(np.array([o.position(t, tuple(self.bounds)) for o in self.moving]))
        centres = np.vstack(centres).reshape(-1, 2)
        radii = np.concatenate([self.static_radii, self.moving_radii])
        d = np.maximum(np.linalg.norm(pts[..., None, :] - centres, axis=-1) - radii, 0.0)
        e = self.kappa * d * d
        total = np.where(e < 40.0, np.exp(-np.minimum(e, 40.0)), 0.0).sum(axis=-1)
        if self.terrain is not None:  # P6's terrain risk of the cell
            total = total + self.terrain.risk[self.terrain.at(pts[..., 0], pts[..., 1])]
        return total

    def evaluate(self, paths, goal_leg=True) -> np.ndarray:
        """(P, 5) columns cost, J1, J2, violation, min_clearance for paths (P, n, 2)."""
        paths = np.ascontiguousarray(paths, dtype=np.float64)
        if paths.ndim == 2:
            paths = paths[None]
        out = np.empty((paths.shape[0], 5))
        _path_costs(
            paths,
            self.goal,
            self.speed,
            self.horizon,
            self.kappa,
            self.w1,
            self.w2,
            self.w_length,
            self.j1_ref,
            self.t_ref,
            self.required_clearance,
            self.penalty,
            self.ds,
            self.static_centers,
            self.static_radii,
            self.moving_times[0],
            self.moving_dt,
            self.moving_positions,
            self.moving_radii,
            self.footprint,
            goal_leg,
            *self._terrain_arrays,
            out,
        )
        return out

    def paths_from(self, x) -> np.ndarray:
        """Swarm positions (P, 2(K+1)) -> paths (P, K+2, 2) starting at ``start``."""
        x = np.asarray(x, dtype=np.float64)
        pts = x.reshape(x.shape[0], -1, 2)
        start = np.broadcast_to(self.start, (x.shape[0], 1, 2))
        return np.concatenate([start, pts], axis=1)

    def cost(self, x) -> np.ndarray:
        """The swarm's objective: E26 plus the clearance penalty, (P, D) -> (P,)."""
        return self.evaluate(self.paths_from(x))[:, 0]
