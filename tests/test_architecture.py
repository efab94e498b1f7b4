"""The house's shape: the import graph has no cycle (function-local imports included), the
public contract imports from where it is documented, the physics imports no simulator or
renderer, and functions and modules stay within their sizes."""

from __future__ import annotations

import ast
import importlib
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _modules() -> dict[str, pathlib.Path]:
    """terramj's modules by dotted name (the top-level tasks/ is terramj.tasks)."""
    out = {}
    for top, package in (("terramj", "terramj"), ("tasks", "terramj.tasks")):
        for path in (ROOT / top).rglob("*.py"):
            parts = list(path.relative_to(ROOT / top).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


def _imports(name: str, path: pathlib.Path, modules) -> set[str]:
    """The terramj modules ``name`` imports anywhere in its text (a name imported from a
    package counts as its submodule where there is one)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        for target in targets:
            if target.startswith("tasks"):
                target = "terramj." + target
            while target and target not in modules:
                target = target.rsplit(".", 1)[0] if "." in target else ""
            # a module's own package, or a package's own submodules, are no dependency
            if target and target != name and not name.startswith(target + "."):
                if not (path.name == "__init__.py" and target.startswith(name + ".")):
                    found.add(target)
    return found


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in edges:
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_planted_cycle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(edges) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle():
    modules = _modules()
    edges = {name: _imports(name, path, modules) for name, path in modules.items()}
    assert edges["terramj.benchmark.compare"]  # the graph is read (compare imports others)
    assert _cycles(edges) == []


#: The public contract (README and the design card): module path -> names.
CONTRACT = {
    "terramj.soil": ("Soil", "SoilMap", "PRESETS"),
    "terramj.terramechanics": ("Wheel", "wheel_forces", "static_sinkage"),
    "terramj.terrain": ("Heightfield",),
    "terramj.tasks": ("load", "ALL_TASKS"),
    "terramj.planning": ("plan", "Obstacle", "PlanningError"),
    "terramj.control": ("make", "CONTROLLERS", "Controller"),
    "terramj.mobility": ("envelope", "push_balance"),
    "terramj.experiment": ("run_experiment", "ExperimentConfig"),
    "terramj.obstacles": ("make_world", "Obstacle", "EntrapmentRegion"),
    "terramj.coupling": ("SoilCoupling",),
    "terramj.estimation": ("SoilEstimator", "DisturbanceEstimator"),
    "terramj.disturbance": ("Disturbance", "DISTURBANCES"),
    "terramj.envelope_sim": ("pushed_run", "main"),
    "terramj.conditions": ("CONDITIONS", "Condition"),
    "terramj.tuning": ("tune", "tuned_gains", "SPACES"),
    "terramj.cli": ("main",),
}
#: Where each public path's names are defined (the subsystem's module).
HOMES = {
    "terramj.soil": "terramj.physics.soil",
    "terramj.terramechanics": "terramj.physics.terramechanics",
    "terramj.terrain": "terramj.physics.terrain",
    "terramj.mobility": "terramj.vehicle.mobility",
    "terramj.obstacles": "terramj.world.obstacles",
    "terramj.coupling": "terramj.physics.coupling",
    "terramj.estimation": "terramj.vehicle.estimation",
    "terramj.disturbance": "terramj.world.disturbance",
    "terramj.envelope_sim": "terramj.vehicle.envelope_sim",
    "terramj.conditions": "terramj.benchmark.conditions",
    "terramj.tuning": "terramj.benchmark.tuning",
}


@pytest.mark.parametrize("path", sorted(CONTRACT))
def test_the_public_contract_imports_from_where_it_is_documented(path):
    module = importlib.import_module(path)
    home = importlib.import_module(HOMES.get(path, path))
    for name in CONTRACT[path]:
        assert getattr(module, name) is getattr(home, name), (path, name)


def test_the_documented_examples_use_the_contract():
    from terramj.soil import PRESETS
    from terramj.terramechanics import Wheel, static_sinkage, wheel_forces

    wheel = Wheel(radius=0.25, width=0.15)
    h = static_sinkage(PRESETS["seed_sand"], wheel, load=147.0)
    assert wheel_forces(PRESETS["seed_sand"], wheel, sinkage=h, slip=0.0).fz == pytest.approx(
        147.0, rel=1e-3
    )


def test_importing_the_physics_loads_no_simulator_framework_nor_renderer():
    code = (
        "import sys, terramj.soil, terramj.terramechanics\n"
        "print(sorted({m.split('.')[0] for m in sys.modules}"
        " & {'dm_control', 'mujoco', 'OpenGL'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    # and loading the suite does load dm_control (the probe sees what it should)
    code = "import sys, terramj.tasks; print('dm_control' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def _sizes():
    """(long functions, long modules) of terramj: a function over 80 lines (a compiled
    kernel: 150), a module over 500 lines (a command-line module: 400)."""
    functions, modules = [], []
    for name, path in _modules().items():
        text = path.read_text()
        lines = text.count("\n")
        if lines > (400 if name.startswith("terramj.cli") else 500):
            modules.append((name, lines))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                compiled = any("jit" in ast.unparse(d) for d in node.decorator_list)
                if length > (150 if compiled else 80):
                    functions.append((name, node.name, length))
    return functions, modules


def test_functions_and_modules_stay_within_their_sizes():
    functions, modules = _sizes()
    assert functions == []
    assert modules == []


def test_one_seed_gives_one_world_and_terrain_in_the_task_and_the_closed_loop():
    """The closed loop on procedural hills builds the world and the terrain the task of the
    same seed builds (one derivation, in the task), and navigate_terrain the same terrain."""
    import numpy as np

    from terramj import tasks
    from terramj.experiment import run_experiment

    seed = 5
    result = run_experiment(seed=seed, terrain="hills", duration=0.1, n_moving=0)
    env = tasks.load(
        "rover",
        "navigate_dynamic",
        task_kwargs={"random": seed, "layout": "reference", "n_moving": 0, "terrain": "hills"},
    )
    assert result.world == env.physics.world
    terrain = tasks.load(
        "rover", "navigate_terrain", task_kwargs={"random": seed, "layout": "reference"}
    ).physics.ground
    assert np.array_equal(terrain.heights, env.physics.ground.heights)
    from terramj.experiment import ExperimentConfig
    from terramj.physics.soil import get
    from terramj.planning.traversability import traversability

    planned = traversability(terrain, get("seed_sand"), speed=ExperimentConfig().speed)
    assert np.array_equal(result.traversability.slope_deg, planned.slope_deg)
    other = tasks.load(
        "rover", "navigate_terrain", task_kwargs={"random": seed + 1, "layout": "reference"}
    ).physics.ground
    assert not np.array_equal(other.heights, terrain.heights)
