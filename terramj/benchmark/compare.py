"""``terramj compare``: conditions x controllers x seeds, the same scenario for every
controller, statistics and paired tests.

Every run is independent (a condition, a controller, a seed: ``conditions.run_one``), so the
runs are tasks of :mod:`terramj.benchmark.executor` (a local Ray instance, a Ray cluster by
address, or a local process pool). The results do not depend on the backend or the number
of workers (the runs are seeded and deterministic, and they are ordered by condition,
controller and seed whatever order they finish in). A run that fails is recorded with its
error, never dropped.

``comparison.json``::

    {"conditions": {COND: {"description": ...,
                           "controllers": {NAME: {METRIC: {"mean", "std", "ci95", "values"},
                                                  "reached": k, "collision_free": k,
                                                  "failures": {CAUSE: k}, "runs": n}},
                           "tests": {NAME: {METRIC: {"vs", "p_value", "min_p",
                                                     "median_difference", "hodges_lehmann",
                                                     "ci95": {"low", "high", "coverage"},
                                                     "pairs"}}},
                           "ranking": [{"controller", "arrivals", "runs",
                                        "contour_rms_median_m"}, ...]}},
     "runs": [{"condition", "controller", "seed", "status", "error", "failure", METRIC...}],
     "seeds": [...], "controllers": [...]}

``values`` are per seed, in the order of ``seeds`` (None where a run has no value: no time
to goal when it did not arrive, nothing when it failed); mean, std and the 95 % confidence
half-width (Student t) are over the values there are. Each run's ``failure`` is None (at the
goal, no collision) or one of :data:`FAILURES` ("stall", "collision", "timeout" from its
metrics; "planning" where no safe first plan was found, "error" for any other exception,
its text in ``error``), counted per controller in ``failures``. ``tests``: paired two-sided
Wilcoxon signed-rank tests (scipy) of ``eismc_rbf`` against every other controller over the
seeds where both have a value, with the effect (``benchmark.paired``): the median
difference and the Hodges-Lehmann shift, eismc_rbf minus the other (negative: lower for
eismc_rbf), its exact 95 % interval and the smallest p the pairs allow. ``ranking``: every
controller, best first (:func:`ranking`). :mod:`terramj.benchmark.report` writes
``comparison.md``, the box plots and the overview figure.
"""

from __future__ import annotations

import math
import statistics

import numpy as np
from scipy import stats as scipy_stats

from terramj.benchmark.conditions import CONDITIONS, run_one
from terramj.benchmark.executor import run_tasks
from terramj.benchmark.paired import paired_test
from terramj.benchmark.tuning import tuned_gains
from terramj.control import CONTROLLERS
from terramj.util.names import unknown_name

__all__ = [
    "REFERENCE_TABLE3",
    "METRICS",
    "TESTED_METRICS",
    "run_comparison",
    "paired_test",
    "summarize",
    "ranking",
    "FAILURES",
    "BASELINE",
]

#: The reference's Table 3 as printed (docs/model.md): rms X (m), rms Y (m), time (s).
REFERENCE_TABLE3 = {
    "eismc_rbf": (0.07, 0.09, 5.42),
    "type2_fuzzy": (0.13, 0.11, 5.16),
    "gwnn": (0.21, 0.18, 6.03),
}
METRICS = (
    "rms_x_m",
    "rms_y_m",
    "contour_rms_m",
    "contour_max_m",
    "along_track_rms_m",
    "cross_track_rms_m",
    "max_error_m",
    "time_to_goal_s",
    "governor_delay_s",
    "control_effort",
    "slip_mean",
    "min_clearance_m",
    "collisions",
    "yields",
    "replans",
    "wall_time_s",
    "controller_ms_median",
)
#: Metrics tested pairwise (Wilcoxon) against eismc_rbf.
TESTED_METRICS = ("contour_rms_m", "rms_x_m", "rms_y_m", "time_to_goal_s", "control_effort")
BASELINE = "eismc_rbf"
#: A run's ``failure``: None (at the goal without a collision) or one of these.
FAILURES = ("stall", "collision", "timeout", "planning", "error")
#: Fields that measure the machine, not the run: they differ between identical runs.
TIMING_FIELDS = ("wall_time_s", "planner_time_s", "controller_ms_median", "controller_ms_max")


def _stats(values) -> dict:
    there = [float(v) for v in values if v is not None]
    out = {"mean": None, "std": None, "ci95": None, "values": list(values)}
    if there:
        out["mean"] = statistics.fmean(there)
        out["std"] = statistics.stdev(there) if len(there) > 1 else 0.0
        if len(there) > 1:
            t = float(scipy_stats.t.ppf(0.975, len(there) - 1))
            out["ci95"] = t * out["std"] / math.sqrt(len(there))
    return out


def run_comparison(
    conditions=tuple(CONDITIONS),
    controllers=tuple(CONTROLLERS),
    seeds=tuple(range(10)),
    workers: int | None = None,
    progress=None,
    extra: dict | None = None,
    backend: str | None = None,
    address: str | None = None,
    gains: str = "tuned",
    journal=None,
) -> dict:
    """Every (condition, controller, seed) run and the statistics. ``workers``: processes
    (default: the machine's cores; 1: every run in this process); ``backend``: "ray" (a local
    Ray instance over ``workers`` cores, or the Ray cluster at ``address``) or "processes" (a
    local process pool); default Ray where it is installed. ``extra``: ExperimentConfig fields
    for every run (layout, duration, ...). ``gains``: "tuned" (each controller's shipped
    ``terramj tune`` result, where there is one) or "default". ``progress(done,
    total)`` after each run. ``journal``: a ``benchmark.journal.Journal`` recording each
    finished run (and holding those an interrupted comparison finished)."""
    fields = {n: {**(extra or {}), **_gains(n, gains)} for n in controllers}  # read once
    tasks = [(c, n, int(s), fields[n]) for c in conditions for n in controllers for s in seeds]
    runs = run_tasks(run_one, tasks, workers, backend, address, progress, journal)
    return summarize(runs, conditions, controllers, seeds)


def _gains(controller: str, gains: str) -> dict:
    """ExperimentConfig fields for a controller's gains: "tuned" (the shipped tuning, where
    there is one) or "default" (the constructor's)."""
    if gains not in ("tuned", "default"):
        raise ValueError(unknown_name("gains", gains, ("tuned", "default"), "gains"))
    if gains == "default":
        return {}
    params = tuned_gains(controller)
    return {"controller_params": params} if params else {}


def summarize(runs, conditions, controllers, seeds) -> dict:
    """The statistics and tests of ``runs`` (see the module's docstring)."""
    index = {(r["condition"], r["controller"], r["seed"]): r for r in runs}
    out = {}
    for c in conditions:
        table = {}
        for name in controllers:
            rs = [index[(c, name, int(s))] for s in seeds]
            entry = {key: _stats([r.get(key) for r in rs]) for key in METRICS}
            entry["reached"] = sum(bool(r.get("reached_goal")) for r in rs)
            entry["collision_free"] = sum(
                bool(r.get("reached_goal")) and r.get("collisions") == 0 for r in rs
            )
            entry["errors"] = sum(r["status"] != "ok" for r in rs)
            entry["failures"] = {f: sum(r.get("failure") == f for r in rs) for f in FAILURES}
            entry["runs"] = len(rs)
            table[name] = entry
        tests = {}
        if BASELINE in controllers:
            for name in controllers:
                if name == BASELINE:
                    continue
                tests[name] = {
                    key: {
                        "vs": BASELINE,
                        **paired_test(table[BASELINE][key]["values"], table[name][key]["values"]),
                    }
                    for key in TESTED_METRICS
                }
        out[c] = {
            "description": CONDITIONS[c].description,
            "controllers": table,
            "tests": tests,
            "ranking": ranking(table),
        }
    return {
        "conditions": out,
        "runs": runs,
        "seeds": [int(s) for s in seeds],
        "controllers": list(controllers),
    }


def ranking(table: dict) -> list:
    """The controllers of one condition, best first: most arrivals (at the goal without a
    collision), then the lowest median contour rms over the seeds that have one (none:
    last), then the name. Each: {"controller", "arrivals", "runs", "contour_rms_median_m"}."""
    rows = []
    for name, entry in table.items():
        values = [v for v in entry["contour_rms_m"]["values"] if v is not None]
        median = float(np.median(values)) if values else None
        rows.append(
            {
                "controller": name,
                "arrivals": entry["collision_free"],
                "runs": entry["runs"],
                "contour_rms_median_m": median,
            }
        )
    rows.sort(
        key=lambda r: (
            -r["arrivals"],
            math.inf if r["contour_rms_median_m"] is None else r["contour_rms_median_m"],
            r["controller"],
        )
    )
    return rows
