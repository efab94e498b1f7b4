"""Two-stage swarm path planner (docs/model.md P1-P5; E26-E31) and receding-horizon
re-planning.

Stage 1 (global): a swarm minimizes E26 (``cost.PlanningProblem``) among the static
obstacles and entrapment regions. Stage 2 (local): the time-parameterized stage-1 path is
checked against the moving obstacles; each segment that comes too close is split (two new
waypoints), and a chaotic APSO with a small step refines only the waypoints of those
sub-paths, on the full cost with the obstacles where they will be when the rover passes.
``replan`` starts the same from the rover's position at time t0, warm-started from the
remaining part of the previous path.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable, Sequence

import numpy as np

from terramj.planning import swarm
from terramj.planning.corridors import corridors as find_corridors
from terramj.planning.corridors import densified
from terramj.planning.cost import PlanningProblem
from terramj.planning.trajectory import Reference, arc_length
from terramj.util.names import unknown_name
from terramj.world.obstacles import FIELD, surface_distance

__all__ = ["plan", "replan", "PlanOptions", "PlanResult", "PlanningError", "METHODS", "DETOURS"]

METHODS = ("capso", "apso", "pso", "pso_inertia")
DETOURS = ("cheapest", "first")
_STEP = {"capso": 0.1, "apso": 0.1}  # alpha0 of the global stage, per method
_REFINE_ALPHA0 = 0.01


class PlanningError(RuntimeError):
    """No path keeps the required clearance; ``best`` is the best (infeasible) result."""

    def __init__(self, message, best=None):
        super().__init__(message)
        self.best = best


@dataclasses.dataclass
class PlanResult:
    waypoints: np.ndarray  # (N, 2), start first, goal last, m
    times: np.ndarray  # (N,), arrival time at each waypoint, s (absolute: from t0)
    cost: float  # E26 cost of the returned path (dimensionless)
    iterations: int  # swarm iterations, both stages
    evaluations: int  # cost evaluations (one per particle per iteration)
    history: np.ndarray  # (iterations, 3): best cost, best path end X, end Y (Fig. 8)
    length: float  # m
    min_clearance: float  # m, from the rover footprint to the nearest obstacle surface
    feasible: bool
    method: str
    planner_time: float  # s, wall clock

    def reference(self) -> Reference:
        """The path on its schedule (linear in time between waypoints, at rest at the goal)."""
        return Reference(self.waypoints, self.times)

    def position(self, t):
        """Point on the path at absolute time(s) t (s)."""
        return self.reference().position(t)


def _box(problem: PlanningProblem, n_points: int):
    lo = np.zeros(2 * n_points)
    hi = np.tile(problem.bounds, n_points)
    return lo, hi


def _initial_swarm(problem, n_points, n_particles, rng, init_path=None, spread=0.15):
    """Straight-line (or warm-start) paths with Gaussian scatter of ``spread`` * distance."""
    if init_path is None:
        f = np.linspace(0.0, 1.0, n_points + 1)[1:]
        base = problem.start + f[:, None] * (problem.goal - problem.start)
    else:
        base = _resample(np.asarray(init_path, dtype=np.float64), n_points + 1)[1:]
    return _scatter(problem, base, n_particles, rng, spread)


def _corridor_swarm(problem, corridor, n_points, n_particles, rng, spread):
    """A corridor's initial swarm (P7): its bends, densified to at least ``n_points`` free
    points, scattered by ``spread`` * distance. Returns (init, free points)."""
    base = densified(corridor, n_points + 1)[1:]
    return _scatter(problem, base, n_particles, rng, spread), len(base)


def _scatter(problem, base, n_particles, rng, spread):
    """Swarm positions (P, 2 K): the free points ``base`` (K, 2) with Gaussian scatter of
    ``spread`` * distance, one particle on ``base`` itself, clipped into the field."""
    noise = rng.normal(0.0, spread * problem.distance, (n_particles,) + base.shape)
    noise[0] = 0.0
    x = (base[None] + noise).reshape(n_particles, -1)
    return np.clip(x, 0.0, np.tile(problem.bounds, len(base)))


def _resample(path, n):
    """n points evenly spaced in arc length along a polyline."""
    s = arc_length(path)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])], axis=1)


def _finish(problem, path, snap):
    """Append (or snap onto) the goal."""
    if np.linalg.norm(path[-1] - problem.goal) <= snap:
        path = path.copy()
        path[-1] = problem.goal
    else:
        path = np.vstack([path, problem.goal])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    return path[keep]


def _conflicts(problem, path):
    """Indices of path segments that violate the clearance to a moving obstacle."""
    bad = []
    arc = 0.0
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        L = float(np.linalg.norm(b - a))
        if L == 0.0:
            continue
        s = np.linspace(0.0, L, max(2, int(np.ceil(L / problem.ds)) + 1))
        d = surface_distance(
            problem.moving,
            a + (b - a) * (s / L)[:, None],
            problem.arrival_time(arc + s),
            tuple(problem.bounds),
        )
        if d.min() < problem.required_clearance:
            bad.append(k)
        arc += L
    return bad


def _refine(problem, path, method, rng, n_particles, iterations, chaos, tol, patience):
    """Stage 2: split conflicting segments, refine their waypoints on the full cost."""
    bad = _conflicts(problem, path)
    if not bad:
        return path, None
    pieces, free = [path[:1]], []
    for k in range(len(path) - 1):
        a, b = path[k], path[k + 1]
        if k in bad:
            mids = a + (b - a) * np.array([[1 / 3], [2 / 3]])
            base = sum(len(p) for p in pieces)
            free.extend([base, base + 1])
            pieces.append(mids)
        pieces.append(b[None])
    full = np.vstack(pieces)
    idx = sorted(set(i for i in free if 0 < i < len(full)))
    fixed = full.copy()
    sub_lo = np.zeros(2 * len(idx))
    sub_hi = np.tile(problem.bounds, len(idx))

    def embed(z):
        paths = np.broadcast_to(fixed, (z.shape[0],) + fixed.shape).copy()
        paths[:, idx] = z.reshape(z.shape[0], -1, 2)
        return paths

    def cost(z):
        return problem.evaluate(embed(z), goal_leg=False)[:, 0]

    z0 = full[idx].ravel()
    span = sub_hi - sub_lo
    init = z0 + rng.normal(0.0, 0.03, (n_particles, z0.size)) * span
    init[0] = z0
    rule = method if method in ("capso", "apso") else "capso"
    result = swarm.minimize(
        cost,
        sub_lo,
        sub_hi,
        rule=rule,
        n_particles=n_particles,
        iterations=iterations,
        seed=int(rng.integers(2**31)),
        init=init,
        alpha0=_REFINE_ALPHA0,
        chaos=chaos,
        tol=tol,
        patience=patience,
    )
    return embed(result.x[None])[0], result


@dataclasses.dataclass(frozen=True)
class PlanOptions:
    """``plan``'s search options; every other keyword is one of the cost's
    (:class:`~terramj.planning.cost.PlanningProblem`: speed, horizon, kappa, w1, w2, w_length,
    footprint, margin, t0, start_speed, accel, ...).

    waypoints: free waypoints K (plus the free end). n_particles, iterations: of each swarm.
    restarts: independent global swarms from the straight line (or ``init_path``; different
    seeds; None: 1 with corridors, else 6), and more, one at a time, while stage 1's best
    path is unsafe, up to ``max_restarts`` in all. corridors (None: 3, and 0 on a
    ``terrain`` with no-go cells, which the corridors' graph does not know): swarms more, each
    seeded from one topologically distinct corridor of a coarse visibility graph (P7,
    ``planning.corridors``), with at least K + 1 free points and one at each of its bends, a
    scatter of ``corridor_spread`` * distance and a step ``corridor_alpha0``; the best swarm
    of all is kept. refine_attempts: stage-2 swarms (fresh draws, ``refine_iterations``
    each) tried, in turn, until one finds a detour around the moving obstacles that keeps
    the clearance; then global swarms on the full cost warm-started from the static path
    (with K + 1 free points, then 2 (K + 1) while none is safe). detour: "cheapest" keeps
    the cheapest safe one of them all, "first" the first safe one (the global swarms only if
    no refinement is safe; the former rule, which zig-zags on a corridor's many short
    segments). chaos, alpha0 (None: the rule's default), gamma, tol, patience:
    the swarm's update (E27-E31). init_path: a path to warm-start from; snap (m): the end
    snapped onto the goal within it. terrain (a ``terramj.terrain.Heightfield``, or its
    ``planning.traversability.Traversability`` computed once) and soil_map: the cost adds
    their traversability (P6: slopes and soft soil add risk, slopes beyond the envelope's
    climb limit are no-go). raise_on_failure: raise PlanningError for an unsafe best path.
    """

    waypoints: int = 3
    n_particles: int = 40
    iterations: int = 300
    restarts: int | None = None
    max_restarts: int = 6
    corridors: int | None = None
    corridor_spread: float = 0.01
    corridor_alpha0: float = 0.01
    refine_iterations: int = 150
    refine_attempts: int = 3
    detour: str = "cheapest"
    chaos: str = "sinusoidal"
    alpha0: float | None = None
    gamma: float = 0.985
    init_path: object = None
    tol: float = 1e-7
    patience: int = 80
    snap: float = 0.5
    raise_on_failure: bool = True
    terrain: object = None
    soil_map: object = None


#: The cost's keywords ``plan`` passes on (PlanningProblem's fields but the call's own).
_COST_OPTIONS = tuple(
    f.name
    for f in dataclasses.fields(PlanningProblem)
    if f.name not in ("start", "goal", "obstacles", "bounds", "terrain")
)


def plan(
    start: Sequence[float],
    goal: Sequence[float],
    obstacles: Iterable,
    bounds: Sequence[float] = FIELD,
    method: str = "capso",
    seed: int = 0,
    **options,
) -> PlanResult:
    """The shortest safe path from ``start`` to ``goal`` (m) among ``obstacles``.

    obstacles: :class:`terramj.obstacles.Obstacle` (static or moving) and
    :class:`terramj.obstacles.EntrapmentRegion`. method: "capso" (default), "apso", "pso"
    (E27-E28) or "pso_inertia" (E29). options: :class:`PlanOptions` (ValueError naming an
    unknown one). Raises :class:`PlanningError` if no path keeps ``footprint + margin`` m
    from every obstacle (unless ``raise_on_failure`` is False, then ``.feasible`` says it).
    """
    search_fields = {f.name for f in dataclasses.fields(PlanOptions)}
    unknown = sorted(set(options) - search_fields - set(_COST_OPTIONS))
    if unknown:
        raise ValueError(
            f"unknown plan option(s) {', '.join(unknown)}; valid: "
            f"{', '.join(sorted(search_fields | set(_COST_OPTIONS)))}"
        )
    o = PlanOptions(**{k: v for k, v in options.items() if k in search_fields})
    cost = {k: v for k, v in options.items() if k not in search_fields}
    if method not in METHODS:
        raise ValueError(unknown_name("method", method, METHODS))
    if int(o.waypoints) != o.waypoints or o.waypoints < 1:
        raise ValueError(f"waypoints must be an integer >= 1, got {o.waypoints!r}")
    tic = time.perf_counter()
    problem = _problem(start, goal, obstacles, bounds, o.terrain, o.soil_map, **cost)
    nogo = problem.terrain is not None and bool(problem.terrain.nogo.any())
    corridors = (0 if nogo else 3) if o.corridors is None else o.corridors
    restarts = (1 if corridors else 6) if o.restarts is None else o.restarts
    o = dataclasses.replace(o, corridors=corridors, restarts=restarts)
    for name in ("restarts", "max_restarts", "corridors"):
        value = getattr(o, name)
        if int(value) != value or value < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    if o.restarts + o.corridors < 1:
        raise ValueError("restarts + corridors must be at least 1 (no swarm would run)")
    if o.detour not in DETOURS:
        raise ValueError(unknown_name("detour", o.detour, DETOURS))
    search = _Search(
        problem,
        method,
        np.random.default_rng(seed),
        n_particles=o.n_particles,
        iterations=o.iterations,
        alpha0=_STEP.get(method, 0.2) if o.alpha0 is None else o.alpha0,
        gamma=o.gamma,
        chaos=o.chaos,
        tol=o.tol,
        patience=o.patience,
        snap=o.snap,
    )
    n_points = int(o.waypoints) + 1
    path = search.stage1(
        n_points,
        (int(o.restarts), int(o.max_restarts)),
        o.init_path,
        int(o.corridors),
        o.corridor_spread,
        o.corridor_alpha0,
    )
    if problem.moving:
        path = search.stage2(
            path, n_points, int(o.refine_attempts), o.refine_iterations, o.detour == "first"
        )
    out = search.result(path, time.perf_counter() - tic)
    if not out.feasible and o.raise_on_failure:
        raise PlanningError(
            f"no collision-free path found by {method}: the best path comes within "
            f"{out.min_clearance:.2f} m of an obstacle (required {problem.margin:.2f} m beyond "
            f"the {problem.footprint:.2f} m rover footprint)",
            best=out,
        )
    return out


def _problem(start, goal, obstacles, bounds, terrain, soil_map, **cost):
    """The PlanningProblem (E26) of ``plan``'s arguments; a heightfield ``terrain`` becomes
    its traversability raster (P6), once."""
    if cost.get("footprint", 0.0) is None:  # None: the rover's
        del cost["footprint"]
    if terrain is not None:
        from terramj.planning.traversability import Traversability, traversability

        if not isinstance(terrain, Traversability):  # a heightfield: its raster, once
            speed = cost.get("speed", PlanningProblem.speed)
            terrain = traversability(terrain, soil_map, speed=speed)
        cost["terrain"] = terrain
    return PlanningProblem(start, goal, tuple(obstacles), bounds, **cost)


class _Search:
    """``plan``'s two stages over one problem and one random stream, with what they cost
    (iterations, evaluations) and the convergence history."""

    def __init__(self, problem, method, rng, snap, **swarm_options):
        self.problem, self.method, self.rng, self.snap = problem, method, rng, snap
        self.options = swarm_options
        self.history, self.iterations, self.evaluations = [], 0, 0

    def _count(self, run) -> None:
        self.iterations += run.iterations
        self.evaluations += run.evaluations

    def global_swarm(self, cost, k, init, swarm_seed, alpha0=None):
        """One global swarm over k free points (stage 1, and stage 2's last resort); alpha0:
        its step (None: the search's)."""
        lo, hi = _box(self.problem, k)
        o = self.options
        return swarm.minimize(
            cost,
            lo,
            hi,
            rule=self.method,
            n_particles=o["n_particles"],
            iterations=o["iterations"],
            seed=swarm_seed,
            init=init,
            alpha0=o["alpha0"] if alpha0 is None else alpha0,
            gamma=o["gamma"],
            chaos=o["chaos"],
            tol=o["tol"],
            patience=o["patience"],
        )

    def _finished(self, run) -> np.ndarray:
        return _finish(self.problem, self.problem.paths_from(run.x[None])[0], self.snap)

    def stage1(self, n_points, restarts, init_path, corridors=0, spread=0.01, alpha0=0.01):
        """The best of the global swarms from the straight line (or ``init_path``), ``restarts``
        = (at first, at most: more while none is safe), and one swarm per corridor (P7), on
        the static cost."""
        problem, rng, n = self.problem, self.rng, self.options["n_particles"]
        stage1 = problem.static_only()
        first, most = restarts
        runs = []

        def straight():
            init = _initial_swarm(problem, n_points, n, rng, init_path)
            runs.append(self.global_swarm(stage1.cost, n_points, init, int(rng.integers(2**31))))

        for _ in range(first):
            straight()
        for corridor in find_corridors(problem, corridors):
            init, k = _corridor_swarm(problem, corridor, n_points, n, rng, spread)
            swarm_seed = int(rng.integers(2**31))
            runs.append(self.global_swarm(stage1.cost, k, init, swarm_seed, alpha0))
        for _ in range(first, most):  # more while the best is unsafe (a terrain's no-go)
            best = self._finished(min(runs, key=lambda r: r.cost))
            if stage1.evaluate(best, goal_leg=False)[0, 3] == 0.0:
                break
            straight()
        result = min(runs, key=lambda r: r.cost)
        self.history.append(np.column_stack([result.history_cost, result.history_x[:, -2:]]))
        for run in runs:
            self._count(run)
        return self._finished(result)

    def _tried(self, tries, candidate) -> bool:
        """Record ``candidate``; True if it keeps its clearance from every obstacle."""
        tries.append((self.problem.evaluate(candidate, goal_leg=False)[0], candidate))
        return tries[-1][0][3] == 0.0

    def stage2(self, static_path, n_points, attempts, refine_iterations, first_safe=False):
        """A detour around the moving obstacles: fresh local swarms until one is safe, then
        global swarms on the full cost from the static path (K + 1, then 2 (K + 1) free
        points while none is safe); the cheapest safe path (``first_safe``: the first one,
        the global swarms only where no local one is safe), else the one that comes least
        close."""
        problem, rng, o = self.problem, self.rng, self.options
        tries = []
        for _ in range(attempts):
            candidate, refined = _refine(
                problem,
                static_path,
                self.method,
                rng,
                o["n_particles"],
                refine_iterations,
                o["chaos"],
                o["tol"],
                o["patience"],
            )
            if refined is None:  # no conflict with a moving obstacle
                break
            end = np.broadcast_to(candidate[-1], (refined.iterations, 2))
            self.history.append(np.column_stack([refined.history_cost, end]))
            self._count(refined)
            if self._tried(tries, candidate):
                break
        if tries and not (first_safe and tries[-1][0][3] == 0.0):
            for k in (n_points, 2 * n_points):
                swarm_seed = int(rng.integers(2**31))
                init = _initial_swarm(problem, k, o["n_particles"], rng, static_path, 0.05)
                run = self.global_swarm(problem.cost, k, init, swarm_seed)
                self._count(run)
                if self._tried(tries, self._finished(run)) or tries[-2][0][3] == 0.0:
                    break
        if not tries:
            return static_path
        if first_safe:
            return min(tries, key=lambda c: (c[0][3] != 0.0, c[0][3]))[1]
        return min(tries, key=lambda c: (c[0][3] != 0.0, c[0][3], c[0][0]))[1]

    def result(self, path, seconds) -> PlanResult:
        problem = self.problem
        cols = problem.evaluate(path, goal_leg=False)[0]
        arc = arc_length(path)
        return PlanResult(
            path,
            problem.arrival_time(arc),
            float(cols[0]),
            self.iterations,
            self.evaluations,
            np.vstack(self.history),
            float(arc[-1]),
            float(cols[4]),
            bool(cols[3] == 0.0),
            self.method,
            seconds,
        )


def replan(
    previous: PlanResult,
    position: Sequence[float],
    t0: float,
    obstacles: Iterable,
    goal: Sequence[float] | None = None,
    bounds: Sequence[float] = FIELD,
    **options,
) -> PlanResult:
    """Receding-horizon re-planning from ``position`` at absolute time ``t0`` (s).

    Warm-started from the part of ``previous`` still ahead (the path from the nearest point
    on it onward); moving obstacles are taken where their model puts them from t0 on.
    """
    position = np.asarray(position, dtype=np.float64)
    goal = previous.waypoints[-1] if goal is None else np.asarray(goal, dtype=np.float64)
    dense = _resample(previous.waypoints, 200)
    k = int(np.argmin(np.linalg.norm(dense - position, axis=1)))
    ahead = np.vstack([position, dense[k:]])
    options.setdefault("iterations", 150)
    return plan(position, goal, obstacles, bounds, t0=t0, init_path=ahead, **options)
