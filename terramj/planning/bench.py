"""``terramj plan-bench``: CAPSO against APSO, PSO, pyswarms and OMPL RRT* on seeded fields.

Every method plans on the same fields, with the same clearance (footprint + margin), and is
scored by the same code: success (the returned path ends at the goal and keeps the clearance
from every obstacle along its time parameterization, moving obstacles included), path length
over the optimum (the visibility-graph shortest path among the static obstacles and regions;
on dynamic fields a lower bound), minimum clearance, final cost (the E26 cost of the returned
path, ``PlanningProblem.evaluate``) and wall time.

* pyswarms ``GlobalBestPSO`` minimizes the same cost with the same number of cost
  evaluations as CAPSO (single stage: the full cost), from the same initial swarm as
  CAPSO's straight-line swarm (``pyswarms``) or as its swarm of the shortest corridor, with
  that swarm's encoding (``pyswarms_corridor``, P7).
* OMPL RRT* plans in the plane among the static circles inflated by the clearance, with the
  path-length objective, for a fixed time (1 s by default: about CAPSO's slowest plan); it
  knows nothing of time, so on dynamic fields its path is checked like the others'.

Fields (``FIELD_KINDS``): "mixed" (reference and random layouts in turn), "random",
"corridor" (``make_world``'s cluttered corridor: the straight line blocked many times over).
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import statistics
import tempfile
import time

import numpy as np

from terramj.planning import planner
from terramj.planning.cost import PlanningProblem
from terramj.planning.visibility import shortest_path
from terramj.world.obstacles import make_world

SPEED = 6.6  # m/s, the reference's travel speed


#: plan-bench's kinds of field: "mixed" alternates the reference layout and random ones (all
#: random with more than the reference layout's 8 static obstacles, which its clusters cannot
#: hold); the others are make_world's layouts of that name.
FIELD_KINDS = ("mixed", "random", "corridor")


def _fields(n, seed0=0, n_static=8, layout="mixed"):
    """Seeded fields of ``layout`` (``FIELD_KINDS``), n static and n with 3 moving obstacles."""
    for kind, n_moving in (("static", 0), ("dynamic", 3)):
        for k in range(n):
            name = layout
            if layout == "mixed":
                name = "reference" if k % 2 == 0 and n_static <= 8 else "random"
            world = make_world(seed0 + k, layout=name, n_static=n_static, n_moving=n_moving)
            yield kind, name, seed0 + k, world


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


@contextlib.contextmanager
def _quiet_pyswarms():
    """pyswarms' reporter, made when pyswarms is imported and with every optimizer, would
    configure the root logger (an INFO handler on stderr) and write report.log into the
    working folder unless ``LOG_CFG`` names a logging configuration: it names one that
    configures nothing while pyswarms is imported and the optimizer made."""
    with tempfile.TemporaryDirectory() as folder:
        config = pathlib.Path(folder) / "logging.yaml"
        config.write_text("version: 1\nincremental: true\n")  # changes nothing
        before = os.environ.get("LOG_CFG")
        os.environ["LOG_CFG"] = str(config)
        try:
            yield
        finally:
            if before is None:
                del os.environ["LOG_CFG"]
            else:
                os.environ["LOG_CFG"] = before


def _pyswarms(problem, budget, n_particles, waypoints, seed, corridor=False):
    """pyswarms' GlobalBestPSO on the same cost with ``budget`` evaluations, from CAPSO's
    straight-line swarm, or (``corridor``) from the swarm CAPSO seeds from the shortest
    corridor (P7), with its encoding."""
    from terramj.planning.corridors import corridors

    n_points = waypoints + 1
    rng = np.random.default_rng(seed)
    found = corridors(problem, 1) if corridor else []
    if found:
        init, n_points = planner._corridor_swarm(
            problem, found[0], n_points, n_particles, rng, planner.PlanOptions.corridor_spread
        )
    else:
        init = planner._initial_swarm(problem, n_points, n_particles, rng)
    lo, hi = planner._box(problem, n_points)
    with _quiet_pyswarms():
        import pyswarms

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
    n_fields=20,
    ompl_seconds=1.0,
    seed=0,
    methods=("capso", "apso", "pso"),
    n_static=8,
    layout="mixed",
):
    rows = []
    for kind, layout_name, field_seed, world in _fields(n_fields, seed, n_static, layout):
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
        row = {"kind": kind, "layout": layout_name, "seed": field_seed, "optimum_m": optimum}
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
        budget = budget or 72000
        for name, fn in (
            ("pyswarms", lambda: _pyswarms(problem, budget, 40, 3, field_seed)),
            ("pyswarms_corridor", lambda: _pyswarms(problem, budget, 40, 3, field_seed, True)),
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
        "layout": layout,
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
        for rival in ("pyswarms", "pyswarms_corridor"):
            if not all(n in names for n in ("capso", rival)):
                continue
            pairs = [
                (r["capso"], r[rival])
                for r in subset
                if "unavailable" not in r[rival] and r["capso"]["success"] and r[rival]["success"]
            ]
            summary[f"{kind}/capso_vs_{rival}"] = {
                "fields_both_succeed": len(pairs),
                "capso_lower_cost": sum(a["cost"] < b["cost"] for a, b in pairs),
                "cost_ratio_median": (
                    statistics.median([a["cost"] / b["cost"] for a, b in pairs]) if pairs else None
                ),
            }
    return summary


def format_summary(summary) -> str:
    head = (
        f"{'field/method':<26} {'success':>7} {'L/opt med':>9} {'L/opt max':>9} "
        f"{'<=3%':>5} {'clear m':>7} {'cost med':>8} {'t med s':>7} {'t max s':>7}"
    )
    lines = [head, "-" * len(head)]

    def fmt(value, spec):
        return format(value, spec) if value is not None else "-"

    for key, s in summary.items():
        if "capso_vs" in key or s.get("unavailable"):
            continue
        lines.append(
            f"{key:<26} {s['success_rate']:7.0%} {fmt(s['length_ratio_median'], '9.4f')} "
            f"{fmt(s['length_ratio_max'], '9.4f')} {fmt(s['within_3pct'], '5.0%')} "
            f"{fmt(s['min_clearance_m'], '7.2f')} {fmt(s['cost_median'], '8.4f')} "
            f"{s['time_s_median']:7.2f} {s['time_s_max']:7.2f}"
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
    for name, module in (
        ("pyswarms", "pyswarms"),
        ("pyswarms_corridor", "pyswarms"),
        ("ompl_rrtstar", "ompl"),
    ):
        if importlib.util.find_spec(module) is None:
            missing[name] = f'the {module} package is not installed (pip install ".[bench]")'
    return missing


def main(out_path, n_fields=20, ompl_seconds=1.0, stream=None, n_static=8, layout="mixed"):
    import sys

    stream = stream or sys.stderr
    for name, why in missing_baselines().items():
        stream.write(f"terramj plan-bench: {name} left out: {why}\n")
    result = run_plan_bench(
        n_fields=n_fields, ompl_seconds=ompl_seconds, n_static=n_static, layout=layout
    )
    with open(out_path, "w") as f:
        json.dump(result, f, indent=2)
    print(format_summary(result["summary"]))
    return result
