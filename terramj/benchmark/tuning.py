"""``terramj tune``: every controller's documented gains tuned with the same optimizer, the
same budget and the same objective, on training seeds the benchmark never evaluates on
(docs/model.md T1-T2).

  * Training set: the ``nominal`` condition, seeds 100-119 (``TRAINING_SEEDS``; the
    benchmark evaluates seeds 0-9), each run for its first ``TRAINING_DURATION`` = 25 s
    (the standing start, the obstacle cluster near the start and its turns, the push);
    ``extra`` adds runs of other conditions on seeds of their own (``training_set``).
  * Objective (T1), per run: J = contour_rms / 0.05 m + governor_delay / 5 s +
    control_effort / (1 N^2 m^2); a run that fails (an error, or a contact with an
    obstacle) scores ``FAILED_RUN`` = 10. The objective is the mean over the training runs.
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

from terramj.benchmark.conditions import run_one
from terramj.benchmark.executor import (
    choose_backend,
    process_pool,
    ray_session,
    run_tasks,
    worker_count,
)
from terramj.control import CONTROLLERS, parameters
from terramj.util.names import check_name

__all__ = [
    "SPACES",
    "TRAINING_SEEDS",
    "TRAINING_DURATION",
    "POPULATION",
    "FAILED_RUN",
    "run_objective",
    "objective",
    "tune",
    "tuned_gains",
    "TUNED_DIR",
    "convergence",
    "convergence_figure",
    "CONVERGED_WITHIN",
    "gains_at_bounds",
    "AT_BOUND",
    "training_set",
]

#: Training seeds of the nominal condition (never evaluated by ``terramj compare``).
TRAINING_SEEDS = tuple(range(100, 120))
#: Simulated seconds of each training run.
TRAINING_DURATION = 25.0
#: Differential evolution's population (the same for every controller).
POPULATION = 8
#: A tuning has converged when the last third of its evaluations improved the best
#: objective found before them by at most this share (the benchmark issue's 2 %).
CONVERGED_WITHIN = 0.02
#: A tuned gain within this share of its range from either end sits at a bound: its range
#: does not hold the optimum (docs/model.md T2).
AT_BOUND = 0.02
#: The objective of a run that fails (an error or a contact).
FAILED_RUN = 10.0
#: Where the shipped tunings are.
TUNED_DIR = pathlib.Path(__file__).resolve().parents[1] / "data" / "tuned"


#: The documented gains of every controller and their ranges (each class's ``GAINS``,
#: docs/model.md K2-K10).
SPACES = {name: cls.GAINS for name, cls in CONTROLLERS.items()}


def _space(controller: str):
    return SPACES[check_name("controller", controller, SPACES)]


def gains_at(controller: str, u) -> dict:
    """The controller's gains at the point u of its unit cube."""
    return {g.name: g.value(float(x)) for g, x in zip(_space(controller), u, strict=True)}


def default_point(controller: str) -> np.ndarray:
    """The constructor's defaults in the unit cube (clipped to the ranges)."""
    defaults = {n: p.default for n, p in parameters(controller).items() if p.default is not p.empty}
    return np.array([g.unit(defaults[g.name]) for g in _space(controller)])


def gains_at_bounds(controller: str, u) -> list[str]:
    """The names of the gains whose value at the point u of the unit cube lies within
    AT_BOUND of either end of its range (log-scaled gains in their log scale)."""
    return [
        g.name
        for g, x in zip(_space(controller), u, strict=True)
        if not AT_BOUND <= x <= 1 - AT_BOUND
    ]


def run_objective(run: dict) -> float:
    """T1 of one training run (a ``conditions.run_one`` result)."""
    if run["status"] != "ok" or run.get("collisions", 0) > 0:
        return FAILED_RUN
    return run["contour_rms_m"] / 0.05 + run["governor_delay_s"] / 5.0 + run["control_effort"] / 1.0


def training_set(seeds=TRAINING_SEEDS, extra=()) -> tuple[tuple[str, int], ...]:
    """The training runs' (condition, seed): the ``nominal`` condition's ``seeds`` (or
    (condition, seed) pairs, kept), then each (condition, seeds) of ``extra``; ValueError
    naming an unknown condition or an empty set."""
    from terramj.benchmark.conditions import CONDITIONS

    runs = [("nominal", int(s)) if np.ndim(s) == 0 else (str(s[0]), int(s[1])) for s in seeds]
    for condition, condition_seeds in extra:
        runs.extend((condition, int(s)) for s in condition_seeds)
    for condition, _ in runs:
        check_name("condition", condition, CONDITIONS)
    if not runs:
        raise ValueError("seeds must name at least one training seed")
    return tuple(dict.fromkeys(runs))


def _tasks(controller, gains_list, training, duration):
    extra = {"duration": duration}
    return [
        (condition, controller, seed, {**extra, "controller_params": gains})
        for gains in gains_list
        for condition, seed in training
    ]


def objective(
    controller: str,
    gains_list,
    seeds=TRAINING_SEEDS,
    duration: float = TRAINING_DURATION,
    **runner,
) -> list[float]:
    """The training objective (mean of T1 over the training runs: the nominal condition's
    ``seeds``, or (condition, seed) pairs) of each gains dict, the runs spread over
    ``runner``'s workers (``executor.run_tasks`` keywords)."""
    training = training_set(seeds)
    runs = run_tasks(run_one, _tasks(controller, gains_list, training, duration), **runner)
    n = len(training)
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
    journal=None,
    extra=(),
    extend=None,
) -> dict:
    """T2 with ``budget`` objective evaluations (a multiple of POPULATION, >= 2 of them) on
    the nominal condition's ``seeds``, each run for ``duration`` s (default: T1's training
    set, which the shipped tunings use). ``journal``: a ``benchmark.journal.Journal`` that
    records every training run as it finishes (and holds those an interrupted tuning ran);
    ``extra``: (condition, seeds) pairs of further training runs (``training_set``).
    ``extend``: a finished tuning's result with a smaller budget, the same controller and
    training set: its evaluations are the first of this one (the optimizer is seeded and
    does not read the budget), so their objectives are taken from its history and only the
    rest are run."""
    space = _space(controller)
    check_budget(budget)
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise ValueError("seeds must name at least one training seed")
    extra = tuple((str(c), tuple(int(s) for s in ss)) for c, ss in extra)
    training = training_set(seeds, extra)
    this = (controller, budget, seeds, extra, duration)
    known = None if extend is None else replayed_objectives(extend, *this)
    backend = choose_backend(backend, address)
    started = time.perf_counter()
    runner = dict(workers=workers, backend=backend, address=address, journal=journal)
    history = _History(controller, budget, training, duration, runner, progress, known)
    init = qmc.LatinHypercube(d=len(space), seed=0).random(POPULATION)
    init[0] = default_point(controller)
    generations = budget // POPULATION - 1

    def evolve():
        history.check_replay()
        return _differential_evolution(history, init, generations)

    if backend == "ray" and ((workers or 2) > 1 or address):
        with ray_session(worker_count(workers), address):
            result = evolve()
    else:  # one pool for every generation: its workers plan each training seed once
        with process_pool(worker_count(workers)):
            result = evolve()
    best = min(history.rows, key=lambda h: h["objective"])
    return {
        "controller": controller,
        "gains": best["gains"],
        "objective": best["objective"],
        "default_objective": history.rows[0]["objective"],
        "default_gains": history.rows[0]["gains"],
        "budget": budget,
        "evaluations": len(history.rows),
        "generations": generations,
        "optimizer": "scipy.optimize.differential_evolution (best1bin, deferred updating, "
        f"population {POPULATION}, seed 0, no polish)",
        "training": {
            "condition": "nominal",
            "seeds": list(seeds),
            "extra": {c: list(ss) for c, ss in extra},
            "duration_s": float(duration),
            "objective": "mean over the runs of contour_rms/0.05 m + governor_delay/5 s + "
            f"control_effort/(1 N^2 m^2); {FAILED_RUN} for a failed run",
        },
        "space": [dataclasses.asdict(g) for g in space],
        "history": history.rows,
        "convergence": convergence(history.rows),
        "at_bounds": gains_at_bounds(controller, best["point"]),
        "wall_time_s": time.perf_counter() - started,
        "scipy_message": str(result.message),
        "command": command,
        "replayed": history.replayed,  # evaluations taken from ``extend``'s history
    }


def replayed_objectives(previous: dict, controller, budget, seeds, extra, duration) -> dict:
    """The objectives of a finished tuning ``previous`` by point (``tune``'s ``extend``);
    ValueError naming the field where it is not the start of this tuning."""
    seeds = tuple(int(s) for s in seeds)
    extra = tuple((str(c), tuple(int(s) for s in ss)) for c, ss in extra)
    training = previous.get("training", {})
    expected = {
        "controller": (previous.get("controller"), controller),
        "training.seeds": (tuple(training.get("seeds", ())), seeds),
        "training.extra": (
            tuple((c, tuple(ss)) for c, ss in training.get("extra", {}).items()),
            extra,
        ),
        "training.duration_s": (training.get("duration_s"), float(duration)),
    }
    for field, (theirs, ours) in expected.items():
        if theirs != ours:
            raise ValueError(f"extend: its {field} is {theirs!r}, this tuning's {ours!r}")
    rows = previous.get("history", [])
    if not rows or len(rows) >= budget:
        raise ValueError(
            f"extend: its history holds {len(rows)} evaluations; the budget must exceed it"
        )
    return {tuple(row["point"]): float(row["objective"]) for row in rows}


def convergence(history) -> dict:
    """Whether a tuning converged: the best objective after each evaluation
    (``best_so_far``), the best before the last third of the evaluations and at the end, the
    share by which the last third improved it, and ``converged`` (that share at most
    CONVERGED_WITHIN)."""
    objective = np.array([h["objective"] for h in history], dtype=np.float64)
    if objective.size < 3:
        raise ValueError("convergence needs at least 3 evaluations")
    best = np.minimum.accumulate(objective)
    split = objective.size - max(1, int(round(objective.size / 3)))
    before, end = float(best[split - 1]), float(best[-1])
    improvement = (before - end) / before if before > 0 else 0.0
    return {
        "last_third_from": split + 1,  # the first evaluation of the last third (1-based)
        "best_so_far": best.tolist(),
        "best_before_last_third": before,
        "best_at_end": end,
        "improvement_in_last_third": improvement,
        "converged": bool(improvement <= CONVERGED_WITHIN),
    }


def convergence_figure(results: dict, path) -> None:
    """The best objective over the evaluations of each tuning in ``results`` (controller ->
    tune result), as a share of its default gains' objective, the last third shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.0), dpi=110)
    longest = (0, 1)  # (evaluations, the first of the last third) of the longest tuning
    for name, result in results.items():
        c = convergence(result["history"])
        best = np.array(c["best_so_far"])
        longest = max(longest, (best.size, c["last_third_from"]))
        ax.plot(
            np.arange(1, best.size + 1), best / result["default_objective"], "-o", ms=3, label=name
        )
    ax.axvspan(longest[1] - 0.5, longest[0] + 0.5, color="0.9")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("best objective / the default gains'")
    ax.set_title("tuning convergence (shaded: the last third)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)


class _History:
    """Differential evolution's population map: each generation's objectives over the
    executor, every evaluation recorded (its point, gains and objective) in order."""

    def __init__(self, controller, budget, seeds, duration, runner, progress, known=None):
        self.controller, self.budget, self.seeds, self.duration = (
            controller,
            budget,
            seeds,
            duration,
        )
        self.runner, self.progress = runner, progress
        self.known = dict(known or {})  # point -> objective of an earlier tuning (extend)
        self.replayed = 0
        self.rows = []

    def __call__(self, _func, points) -> list[float]:
        points = [np.asarray(p, dtype=np.float64) for p in points]
        gains = [gains_at(self.controller, p) for p in points]
        runs, done_before = len(self.seeds), len(self.rows) * len(self.seeds)

        def report(done, total):
            if self.progress is not None:
                self.progress(done_before + done, self.budget * runs)

        values = [self.known.get(tuple(p.tolist())) for p in points]
        new = [i for i, v in enumerate(values) if v is None]
        self.replayed += len(points) - len(new)
        if new:
            run = objective(
                self.controller,
                [gains[i] for i in new],
                self.seeds,
                self.duration,
                progress=report,
                **self.runner,
            )
            for i, v in zip(new, run, strict=True):
                values[i] = v
        for p, g, v in zip(points, gains, values, strict=True):
            self.rows.append({"point": p.tolist(), "gains": g, "objective": v})
        return values

    def check_replay(self) -> None:
        """The earlier tuning's best point evaluated again (nothing without one): ValueError
        unless it gives its recorded objective (rel 1e-9; the runs are deterministic), as it
        does on the loop the tuning was made on."""
        if not self.known:
            return
        point = min(self.known, key=self.known.get)
        gains = gains_at(self.controller, np.asarray(point, dtype=np.float64))
        (again,) = objective(self.controller, [gains], self.seeds, self.duration, **self.runner)
        recorded = self.known[point]
        if not math.isclose(again, recorded, rel_tol=1e-9):
            raise ValueError(
                f"extend: its best evaluation gives {again:.6g} on this loop, {recorded:.6g} "
                "recorded: the loop changed since that tuning; tune anew"
            )


def _differential_evolution(history: _History, init, generations: int):
    """T2: scipy's differential evolution from ``init``, the population map evaluating."""
    return optimize.differential_evolution(
        lambda u: math.nan,  # never called: the population map evaluates
        bounds=[(0.0, 1.0)] * init.shape[1],
        init=init,
        maxiter=generations,
        popsize=POPULATION,  # ignored with an init array; kept for the record
        tol=0.0,
        atol=0.0,
        polish=False,
        updating="deferred",
        workers=history,
        seed=0,
    )


def check_budget(budget) -> None:
    """ValueError unless ``budget`` is a multiple of POPULATION, at least two of them."""
    if not isinstance(budget, int) or budget < 2 * POPULATION or budget % POPULATION:
        raise ValueError(
            f"budget must be a multiple of {POPULATION} and >= {2 * POPULATION}, got {budget!r}"
        )


def tuned_gains(controller: str, directory=TUNED_DIR) -> dict:
    """The shipped tuned gains of ``controller`` ({} where none is shipped), or those of a
    tuning file ``NAME.json`` in ``directory``."""
    path = pathlib.Path(directory) / f"{controller}.json"
    if not path.exists():
        return {}
    gains = json.loads(path.read_text())["gains"]
    return {k: tuple(v) if isinstance(v, list) else v for k, v in gains.items()}
