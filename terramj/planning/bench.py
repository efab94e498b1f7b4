"""``terramj plan-bench``: CAPSO against APSO, PSO, pyswarms and OMPL RRT* on seeded fields.

Every method plans on the same fields, with the same clearance (footprint + margin), and is
scored by the same code: success (the returned path ends at the goal and keeps the clearance
from every obstacle along its time parameterization, moving obstacles included), path length
over the optimum (the visibility-graph shortest path among the static obstacles and regions;
on dynamic fields a lower bound), minimum clearance, final cost (the E26 cost of the returned
path, ``PlanningProblem.evaluate``) and wall time.

* pyswarms ``GlobalBestPSO`` minimizes the same cost with the same path encoding, initial
  swarm and number of cost evaluations as CAPSO (single stage: the full cost).
* OMPL RRT* plans in the plane among the static circles inflated by the clearance, with the
  path-length objective, for a fixed time (1 s by default); it knows nothing of time, so on
  dynamic fields its path is checked like the others'.
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np

from terramj.planning import planner
from terramj.planning.cost import PlanningProblem
from terramj.planning.visibility import shortest_path
from terramj.world.obstacles import make_world

SPEED = 6.6  # m/s, the reference's travel speed


def _fields(n, seed0=0, n_static=8):
    """Seeded fields: half on the reference layout, half random (all random with more than
    the reference layout's 8 static obstacles, which its clusters cannot hold)."""
    for kind, n_moving in (("static", 0), ("dynamic", 3)):
        for k in range(n):
            layout = "reference" if k % 2 == 0 and n_static <= 8 else "random"
            world = make_world(seed0 + k, layout=layout, n_static=n_static, n_moving=n_moving)
            yield kind, layout, seed0 + k, world


def _score(problem, path, seconds, optimum):
    if path is None:
        return {
            "success": False,
            "length_ratio": None,
            "min_clearance": None,
            "cost": None,
            "time_s": seconds,
        }
    path = np.asarray(path, dtype=np.float64)
    cols = problem.evaluate(path, goal_leg=False)[0]
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    ends = np.allclose(path[0], problem.start) and np.allclose(path[-1], problem.goal)
    return {
        "success": bool(ends and cols[3] == 0.0),
        "length_ratio": length / optimum,
        "min_clearance": float(cols[4]),
        "cost": float(cols[0]),
        "time_s": seconds,
    }


def _pyswarms(problem, budget, n_particles, waypoints, seed):
    import pyswarms

    n_points = waypoints + 1
    lo, hi = planner._box(problem, n_points)
    rng = np.random.default_rng(seed)
    init = planner._initial_swarm(problem, n_points, n_particles, rng)
    optimizer = pyswarms.single.GlobalBestPSO(
        n_particles=n_particles,
        dimensions=lo.size,
        options={"c1": 0.5, "c2": 0.3, "w": 0.9},
        bounds=(lo, hi),
        init_pos=init,
    )
    _, best = optimizer.optimize(
        problem.cost, iters=max(1, budget // n_particles - 1), verbose=False
    )
    return planner._finish(problem, problem.paths_from(best[None])[0], 0.5)


def _ompl(problem, seconds):
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    centers, radii = problem.static_centers, problem.static_radii + problem.required_clearance
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, 0.0)
    bounds.setLow(1, 0.0)
    bounds.setHigh(0, float(problem.bounds[0]))
    bounds.setHigh(1, float(problem.bounds[1]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)

    def valid(state):
        return bool(np.all(np.hypot(state[0] - centers[:, 0], state[1] - centers[:, 1]) > radii))

    setup.setStateValidityChecker(valid)
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(0.001)
    start, goal = space.allocState(), space.allocState()
    start[0], start[1] = problem.start
    goal[0], goal[1] = problem.goal
    setup.setStartAndGoalStates(start, goal)
    setup.setOptimizationObjective(ob.PathLengthOptimizationObjective(info))
    setup.setPlanner(og.RRTstar(info))
    if not setup.solve(seconds) or not setup.haveExactSolutionPath():
        return None
    path = setup.getSolutionPath()
    return np.array(
        [[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())]
    )


def run_plan_bench(
    n_fields=20, ompl_seconds=1.0, seed=0, methods=("capso", "apso", "pso"), n_static=8
):
    rows = []
    for kind, layout, field_seed, world in _fields(n_fields, seed, n_static):
        obstacles = world.planning_obstacles
        problem = PlanningProblem(
            world.start, world.goal, tuple(obstacles), world.bounds, speed=SPEED
        )
        optimum, _ = shortest_path(
            problem.start,
            problem.goal,
            problem.static_centers,
            problem.static_radii,
            problem.required_clearance,
            problem.bounds,
        )
        row = {"kind": kind, "layout": layout, "seed": field_seed, "optimum_m": optimum}
        budget = None
        for method in methods:
            tic = time.perf_counter()
            result = planner.plan(
                world.start,
                world.goal,
                obstacles,
                world.bounds,
                method=method,
                seed=field_seed,
                speed=SPEED,
                raise_on_failure=False,
            )
            row[method] = _score(
                problem,
                result.waypoints if result.feasible else None,
                time.perf_counter() - tic,
                optimum,
            )
            row[method]["evaluations"] = result.evaluations
            if method == "capso":
                budget = result.evaluations
        for name, fn in (
            ("pyswarms", lambda: _pyswarms(problem, budget or 72000, 40, 3, field_seed)),
            ("ompl_rrtstar", lambda: _ompl(problem, ompl_seconds)),
        ):
            tic = time.perf_counter()
            try:
                path = fn()
            except ImportError as exc:  # optional extra not installed
                row[name] = {"unavailable": str(exc)}
                continue
            row[name] = _score(problem, path, time.perf_counter() - tic, optimum)
        rows.append(row)
    return {
        "speed_m_s": SPEED,
        "static_obstacles": n_static,
        "fields": rows,
        "summary": summarize(rows),
    }


def summarize(rows):
    names = [k for k in rows[0] if isinstance(rows[0][k], dict)]
    summary = {}
    for kind in ("static", "dynamic"):
        subset = [r for r in rows if r["kind"] == kind]
        for name in names:
            scores = [r[name] for r in subset if "unavailable" not in r[name]]
            if not scores:
                summary[f"{kind}/{name}"] = {"unavailable": True}
                continue
            ok = [s for s in scores if s["success"]]
            ratios = [s["length_ratio"] for s in ok]
            summary[f"{kind}/{name}"] = {
                "fields": len(scores),
                "success_rate": len(ok) / len(scores),
                "length_ratio_median": statistics.median(ratios) if ratios else None,
                "length_ratio_max": max(ratios) if ratios else None,
                "within_2pct": (sum(r <= 1.02 for r in ratios) / len(ratios)) if ratios else None,
                "within_3pct": (sum(r <= 1.03 for r in ratios) / len(ratios)) if ratios else None,
                "min_clearance_m": min(s["min_clearance"] for s in ok) if ok else None,
                "cost_median": statistics.median([s["cost"] for s in ok]) if ok else None,
                "time_s_median": statistics.median([s["time_s"] for s in scores]),
                "time_s_max": max(s["time_s"] for s in scores),
            }
        if all(n in names for n in ("capso", "pyswarms")):
            pairs = [
                (r["capso"], r["pyswarms"])
                for r in subset
                if "unavailable" not in r["pyswarms"]
                and r["capso"]["success"]
                and r["pyswarms"]["success"]
            ]
            summary[f"{kind}/capso_vs_pyswarms"] = {
                "fields_both_succeed": len(pairs),
                "capso_lower_cost": sum(a["cost"] < b["cost"] for a, b in pairs),
                "cost_ratio_median": (
                    statistics.median([a["cost"] / b["cost"] for a, b in pairs]) if pairs else None
                ),
            }
    return summary


def format_summary(summary) -> str:
    head = (
        f"{'field/method':<24} {'success':>7} {'L/opt med':>9} {'L/opt max':>9} "
        f"{'<=2%':>5} {'clear m':>7} {'cost med':>8} {'time s':>7}"
    )
    lines = [head, "-" * len(head)]

    def fmt(value, spec):
        return format(value, spec) if value is not None else "-"

    for key, s in summary.items():
        if "capso_vs" in key or s.get("unavailable"):
            continue
        lines.append(
            f"{key:<24} {s['success_rate']:7.0%} {fmt(s['length_ratio_median'], '9.4f')} "
            f"{fmt(s['length_ratio_max'], '9.4f')} {fmt(s['within_2pct'], '5.0%')} "
            f"{fmt(s['min_clearance_m'], '7.2f')} {fmt(s['cost_median'], '8.4f')} "
            f"{s['time_s_median']:7.2f}"
        )
    for key, s in summary.items():
        if "capso_vs" in key and s["fields_both_succeed"]:
            lines.append(
                f"{key}: CAPSO lower cost on {s['capso_lower_cost']} of "
                f"{s['fields_both_succeed']} fields, median cost ratio "
                f"{fmt(s['cost_ratio_median'], '.4f')}"
            )
    return "\n".join(lines)


def missing_baselines() -> dict:
    """The comparison baselines whose packages are not installed: name -> how to get them."""
    import importlib.util

    missing = {}
    for name, module in (("pyswarms", "pyswarms"), ("ompl_rrtstar", "ompl")):
        if importlib.util.find_spec(module) is None:
            missing[name] = f'the {module} package is not installed (pip install ".[bench]")'
    return missing


def main(out_path, n_fields=20, ompl_seconds=1.0, stream=None, n_static=8):
    import sys

    stream = stream or sys.stderr
    for name, why in missing_baselines().items():
        stream.write(f"terramj plan-bench: {name} left out: {why}\n")
    result = run_plan_bench(n_fields=n_fields, ompl_seconds=ompl_seconds, n_static=n_static)
    with open(out_path, "w") as f:
        json.dump(result, f, indent=2)
    print(format_summary(result["summary"]))
    return result
