"""``terramj tune``: every controller's documented gains tuned with the same optimizer, the
same budget and the same objective, on training seeds the benchmark never evaluates on
(docs/model.md T1-T2).

  * Training set: the ``nominal`` condition, seeds 100-119 (``TRAINING_SEEDS``; the
    benchmark evaluates seeds 0-9), each run for its first ``TRAINING_DURATION`` = 25 s
    (the standing start, the obstacle cluster near the start and its turns, the push).
  * Objective (T1), per run: J = contour_rms / 0.05 m + governor_delay / 5 s +
    control_effort / (1 N^2 m^2); a run that fails (an error, or a contact with an
    obstacle) scores ``FAILED_RUN`` = 10. The objective is the mean over the training seeds.
  * Optimizer (T2): scipy's differential evolution (best1bin, mutation (0.5, 1),
    recombination 0.7, seed 0) in the unit cube of each controller's ``SPACES`` (log-scaled
    where a gain spans decades), a population of ``POPULATION`` = 8 whose first member is
    the constructor's defaults, the rest a Latin hypercube; ``budget`` objective
    evaluations in all: the initial population and budget / 8 - 1 generations, no
    polishing, no early stop. Every controller gets the same budget.

The result (``tune_result``) is a JSON file: the gains, the tuned and the default's
objective, every evaluation and the command that produced it. The shipped results sit in
``terramj/data/tuned/CONTROLLER.json``, and ``terramj compare`` uses them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import time

import numpy as np
from scipy import optimize
from scipy.stats import qmc

__all__ = [
    "SPACES",
    "TRAINING_SEEDS",
    "TRAINING_DURATION",
    "POPULATION",
    "FAILED_RUN",
    "Gain",
    "run_objective",
    "objective",
    "tune",
    "tuned_gains",
    "TUNED_DIR",
]

#: Training seeds of the nominal condition (never evaluated by ``terramj compare``).
TRAINING_SEEDS = tuple(range(100, 120))
#: Simulated seconds of each training run.
TRAINING_DURATION = 25.0
#: Differential evolution's population (the same for every controller).
POPULATION = 8
#: The objective of a run that fails (an error or a contact).
FAILED_RUN = 10.0
#: Where the shipped tunings are.
TUNED_DIR = pathlib.Path(__file__).resolve().parents[1] / "data" / "tuned"


@dataclasses.dataclass(frozen=True)
class Gain:
    """A tuned gain: the constructor keyword, its bounds, log-scaled or not, and whether the
    keyword takes one value per channel (v_x, r): then both get the tuned value."""

    name: str
    low: float
    high: float
    log: bool = False
    pair: bool = False

    def value(self, u: float):
        """The gain at u in [0, 1]."""
        if self.log:
            x = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            x = self.low + u * (self.high - self.low)
        return (x, x) if self.pair else x

    def unit(self, x) -> float:
        """u in [0, 1] of the gain x (a pair: its first channel)."""
        x = float(x[0] if isinstance(x, (tuple, list, np.ndarray)) else x)
        if self.log:
            u = (math.log(x) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        else:
            u = (x - self.low) / (self.high - self.low)
        return min(max(u, 0.0), 1.0)


_OUTER = Gain("k_position", 0.4, 3.0)  # K2's position gain (1/s)
_SLIDING = (
    _OUTER,
    Gain("lam", 0.5, 6.0, pair=True),
    Gain("k", 0.5, 8.0, pair=True),
    Gain("theta", 0.1, 10.0, log=True),
)
#: The documented gains of every controller (docs/model.md K2-K10) and their ranges.
SPACES = {
    "eismc_rbf": (*_SLIDING, Gain("sigma1", 0.3, 3.0)),
    "type2_fuzzy": (*_SLIDING, Gain("gain", 0.1, 2.0, pair=True)),
    "gwnn": (*_SLIDING, Gain("gain", 0.1, 2.0, pair=True)),
    "kanayama": (Gain("kx", 0.2, 4.0), Gain("ky", 0.05, 2.0, log=True), Gain("ktheta", 0.5, 6.0)),
    "pure_pursuit": (
        Gain("lookahead_min", 0.5, 4.0),
        Gain("lookahead_gain", 0.2, 2.0),
        Gain("k_speed", 0.3, 3.0),
    ),
    "stanley": (
        Gain("k_cross", 0.2, 5.0, log=True),
        Gain("soft_speed", 0.1, 2.0, log=True),
        Gain("k_speed", 0.3, 3.0),
    ),
    "mpc": (
        Gain("q_position", 2.0, 200.0, log=True),
        Gain("q_heading", 0.05, 5.0, log=True),
        Gain("r_torque", 0.005, 0.5, log=True),
        Gain("r_rate", 0.05, 5.0, log=True),
    ),
}


def _space(controller: str):
    if controller not in SPACES:
        valid = ", ".join(SPACES)
        raise ValueError(f"unknown controller {controller!r}; valid controllers: {valid}")
    return SPACES[controller]


def gains_at(controller: str, u) -> dict:
    """The controller's gains at the point u of its unit cube."""
    return {g.name: g.value(float(x)) for g, x in zip(_space(controller), u, strict=True)}


def default_point(controller: str) -> np.ndarray:
    """The constructor's defaults in the unit cube (clipped to the ranges)."""
    import inspect

    from terramj.control import CONTROLLERS

    cls = CONTROLLERS[controller]
    defaults = {}
    for klass in reversed(cls.__mro__):
        if "__init__" in vars(klass):
            for p in inspect.signature(klass.__init__).parameters.values():
                if p.default is not inspect.Parameter.empty:
                    defaults[p.name] = p.default
    return np.array([g.unit(defaults[g.name]) for g in _space(controller)])


def run_objective(run: dict) -> float:
    """T1 of one training run (a ``compare.run_one`` result)."""
    if run["status"] != "ok" or run.get("collisions", 0) > 0:
        return FAILED_RUN
    return run["contour_rms_m"] / 0.05 + run["governor_delay_s"] / 5.0 + run["control_effort"] / 1.0


def _tasks(controller, gains_list, seeds, duration):
    extra = {"duration": duration}
    return [
        ("nominal", controller, int(seed), {**extra, "controller_params": gains})
        for gains in gains_list
        for seed in seeds
    ]


def objective(
    controller: str,
    gains_list,
    seeds=TRAINING_SEEDS,
    duration: float = TRAINING_DURATION,
    **runner,
) -> list[float]:
    """The training objective (mean of T1 over the training seeds) of each gains dict, the
    runs spread over ``runner``'s workers (``compare.run_tasks`` keywords)."""
    from terramj.benchmark.compare import run_tasks

    runs = run_tasks(_tasks(controller, gains_list, seeds, duration), **runner)
    n = len(seeds)
    return [
        float(np.mean([run_objective(r) for r in runs[i * n : (i + 1) * n]]))
        for i in range(len(gains_list))
    ]


def tune(
    controller: str,
    budget: int,
    seeds=TRAINING_SEEDS,
    duration: float = TRAINING_DURATION,
    workers=None,
    backend=None,
    address=None,
    progress=None,
    command: str = "",
) -> dict:
    """T2 with ``budget`` objective evaluations (a multiple of POPULATION, >= 2 of them) on
    the nominal condition's ``seeds``, each run for ``duration`` s (default: T1's training
    set, which the shipped tunings use)."""
    space = _space(controller)
    check_budget(budget)
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds must name at least one training seed")
    from terramj.benchmark.compare import _backend, ray_session

    backend = _backend(backend, address)
    history = []
    started = time.perf_counter()
    generations = budget // POPULATION - 1

    def evaluate_population(_func, points):
        points = [np.asarray(p, dtype=np.float64) for p in points]
        gains = [gains_at(controller, p) for p in points]

        def report(done, total, t0):
            if progress is not None:
                runs = len(seeds)
                progress(len(history) * runs + done, budget * runs, started)

        values = objective(
            controller,
            gains,
            seeds,
            duration,
            workers=workers,
            backend=backend,
            address=address,
            progress=report,
        )
        for p, g, v in zip(points, gains, values, strict=True):
            history.append({"point": p.tolist(), "gains": g, "objective": v})
        return values

    init = qmc.LatinHypercube(d=len(space), seed=0).random(POPULATION)
    init[0] = default_point(controller)

    def run_de():
        return optimize.differential_evolution(
            lambda u: math.nan,  # never called: the population map below evaluates
            bounds=[(0.0, 1.0)] * len(space),
            init=init,
            maxiter=generations,
            popsize=POPULATION,  # ignored with an init array; kept for the record
            tol=0.0,
            atol=0.0,
            polish=False,
            updating="deferred",
            workers=evaluate_population,
            seed=0,
        )

    if backend == "ray" and ((workers or 2) > 1 or address):
        import os

        with ray_session(max(1, int(workers or os.cpu_count() or 1)), address):
            result = run_de()
    else:
        result = run_de()
    best = min(history, key=lambda h: h["objective"])
    return {
        "controller": controller,
        "gains": best["gains"],
        "objective": best["objective"],
        "default_objective": history[0]["objective"],
        "default_gains": history[0]["gains"],
        "budget": budget,
        "evaluations": len(history),
        "generations": generations,
        "optimizer": "scipy.optimize.differential_evolution (best1bin, deferred updating, "
        f"population {POPULATION}, seed 0, no polish)",
        "training": {
            "condition": "nominal",
            "seeds": list(seeds),
            "duration_s": float(duration),
            "objective": "mean over seeds of contour_rms/0.05 m + governor_delay/5 s + "
            f"control_effort/(1 N^2 m^2); {FAILED_RUN} for a failed run",
        },
        "space": [dataclasses.asdict(g) for g in space],
        "history": history,
        "wall_time_s": time.perf_counter() - started,
        "scipy_message": str(result.message),
        "command": command,
    }


def check_budget(budget) -> None:
    """ValueError unless ``budget`` is a multiple of POPULATION, at least two of them."""
    if not isinstance(budget, int) or budget < 2 * POPULATION or budget % POPULATION:
        raise ValueError(
            f"budget must be a multiple of {POPULATION} and >= {2 * POPULATION}, got {budget!r}"
        )


def tuned_gains(controller: str) -> dict:
    """The shipped tuned gains of ``controller`` ({} where none is shipped)."""
    path = TUNED_DIR / f"{controller}.json"
    if not path.exists():
        return {}
    gains = json.loads(path.read_text())["gains"]
    return {k: tuple(v) if isinstance(v, list) else v for k, v in gains.items()}
