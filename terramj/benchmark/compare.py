"""``terramj compare``: conditions x controllers x seeds, the same scenario for every
controller, statistics and paired tests.

Every run is independent (a condition, a controller, a seed: :func:`run_one`), so the runs
are tasks: on a local Ray instance over the machine's cores (Ray installed: the ``ray``
extra), on an existing Ray cluster (``address``), or on a local process pool. The results
do not depend on the backend or the number of workers (the runs are seeded and
deterministic, and they are ordered by condition, controller and seed whatever order they
finish in). A run that fails is recorded with its error, never dropped.

``comparison.json``::

    {"conditions": {COND: {"description": ...,
                           "controllers": {NAME: {METRIC: {"mean", "std", "ci95", "values"},
                                                  "reached": k, "runs": n}},
                           "tests": {NAME: {METRIC: {"vs", "p_value",
                                                     "median_difference", "pairs"}}}}},
     "runs": [{"condition", "controller", "seed", "status", "error", METRIC...}, ...],
     "seeds": [...], "controllers": [...]}

``values`` are per seed, in the order of ``seeds`` (None where a run has no value: no time
to goal when it did not arrive, nothing when it failed); mean, std and the 95 % confidence
half-width (Student t) are over the values there are. ``tests``: paired two-sided Wilcoxon
signed-rank tests (scipy) of ``eismc_rbf`` against every other controller over the seeds
where both have a value; ``median_difference`` is eismc_rbf minus the other (negative: lower
for eismc_rbf). ``comparison.md``: a table per condition, the best mean of each column in
bold, the reference's Table 3 beside the ``reference`` condition; ``box_COND.png``: the
contour rms per controller.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import json
import math
import os
import pathlib
import signal
import statistics
import sys
import textwrap
import time

import numpy as np
from scipy import stats as scipy_stats

from terramj.benchmark.conditions import CONDITIONS
from terramj.control import CONTROLLERS
from terramj.experiment import run_experiment
from terramj.util.outdir import write_atomic

__all__ = [
    "REFERENCE_TABLE3",
    "METRICS",
    "TESTED_METRICS",
    "run_one",
    "run_comparison",
    "paired_test",
    "markdown",
    "write_comparison",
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
#: Fields that measure the machine, not the run: they differ between identical runs.
TIMING_FIELDS = ("wall_time_s", "planner_time_s", "controller_ms_median", "controller_ms_max")


def run_one(condition: str, controller: str, seed: int, extra: dict | None = None) -> dict:
    """One run: its metrics, with ``status`` "ok" (it ran to its end, at the goal or not) or
    "error" (the exception's text in ``error``)."""
    head = {"condition": condition, "controller": controller, "seed": int(seed)}
    try:
        config = CONDITIONS[condition].config(controller, seed, **(extra or {}))
        metrics = run_experiment(config).metrics
    except Exception as exc:  # a failed run is a result: recorded, never dropped
        return {**head, "status": "error", "error": f"{type(exc).__name__}: {exc}"}
    return {**head, "status": "ok", "error": None, **metrics}


def _run_task(task):
    return run_one(*task)


def _worker_signals():
    """In a worker: Ctrl-C is the parent's to handle (it stops the workers), SIGTERM ends the
    worker at once (the default action, not the command line's interruption handler)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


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


def paired_test(a, b) -> dict:
    """Two-sided Wilcoxon signed-rank test of paired samples ``a`` and ``b`` (None where a
    value is missing; those pairs are left out). p_value None with fewer than one non-zero
    difference (no test possible)."""
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    diff = np.array([x - y for x, y in pairs], dtype=np.float64)
    out = {"p_value": None, "median_difference": None, "pairs": len(pairs)}
    if len(pairs):
        out["median_difference"] = float(np.median(diff))
    if np.count_nonzero(diff):
        out["p_value"] = float(scipy_stats.wilcoxon(diff).pvalue)
    return out


def _progress_line(done, total, started):
    elapsed = time.perf_counter() - started
    eta = elapsed / done * (total - done) if done else float("nan")
    width = 30
    bar = "#" * int(width * done / total) + "-" * (width - int(width * done / total))
    return f"\r[{bar}] {done}/{total} runs, {elapsed:.0f} s, ETA {eta:.0f} s"


def _backend(backend, address):
    """ "ray" or "processes": the one asked for, else Ray where it is installed."""
    if backend not in (None, "ray", "processes"):
        raise ValueError(f"unknown backend {backend!r}; valid backends: ray, processes")
    if backend is None:
        try:
            import ray  # noqa: F401
        except ImportError:
            backend = "processes"
        else:
            backend = "ray"
    if address is not None and backend != "ray":
        raise ValueError("address (a Ray cluster) needs the ray backend")
    return backend


def _on_processes(tasks, workers, report):
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers, initializer=_worker_signals)
    try:
        futures = {pool.submit(_run_task, task): i for i, task in enumerate(tasks)}
        for future in concurrent.futures.as_completed(futures):
            report(futures[future], future.result())
    except BaseException:  # interrupted (Ctrl-C, SIGTERM): no worker outlives the call
        workers_left = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in workers_left:
            process.terminate()
        for process in workers_left:
            process.join(timeout=5.0)
        raise
    pool.shutdown()


def _remembered(handler, received):
    """``handler`` for SIGTERM, noting in ``received`` that the signal came."""

    def on_signal(signum, frame):
        received.append(signum)
        return handler(signum, frame)

    return on_signal


@contextlib.contextmanager
def ray_session(workers: int, address: str | None = None):
    """A Ray instance for the calls inside: a local one over ``workers`` cores, or the
    cluster at ``address``; one already initialized is used as it is (and left running).
    Yields the SIGTERMs received meanwhile and the caller's handler of them."""
    import ray

    own = not ray.is_initialized()
    handler, terminated = signal.getsignal(signal.SIGTERM), []
    if own:
        options = {"address": address} if address else {"num_cpus": workers}
        ray.init(include_dashboard=False, log_to_driver=False, **options)
        if callable(handler):  # Ray's core aborts on SIGTERM: the caller's handler instead
            signal.signal(signal.SIGTERM, _remembered(handler, terminated))
    try:
        yield terminated, handler
    finally:
        if own:
            ray.shutdown()
            if callable(handler):
                signal.signal(signal.SIGTERM, handler)


def _on_ray(tasks, workers, address, report):
    import ray

    with ray_session(workers, address) as (terminated, handler):
        remote = ray.remote(num_cpus=1)(_run_task)
        refs = {remote.remote(task): i for i, task in enumerate(tasks)}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    report(refs[ref], ray.get(ref))
        except BaseException as exc:
            for ref in pending:
                ray.cancel(ref, force=True)
            if terminated and type(exc) is KeyboardInterrupt:  # Ray re-raised our SIGTERM
                terminated.clear()  # as a plain interrupt: the caller's handler says what
                handler(signal.SIGTERM, None)  # it means
            raise


def _progress_bar(done, total, started):
    sys.stderr.write(_progress_line(done, total, started))
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def run_tasks(tasks, workers=None, backend=None, address=None, progress=None) -> list[dict]:
    """:func:`run_one` of every task (condition, controller, seed, extra), in the tasks'
    order whatever order they finish in: on Ray, a process pool or in this process (see
    :func:`run_comparison`). ``progress(done, total, started)`` after each run."""
    tasks = list(tasks)  # each reported by its index: two tasks may differ only in extra
    workers = max(1, min(int(workers or os.cpu_count() or 1), len(tasks) or 1))
    backend = _backend(backend, address)
    progress = progress or _progress_bar
    started = time.perf_counter()
    results = {}

    def report(key, result):
        results[key] = result
        progress(len(results), len(tasks), started)

    if backend == "ray" and (workers > 1 or address):
        _on_ray(tasks, workers, address, report)
    elif workers > 1:
        _on_processes(tasks, workers, report)
    else:
        for i, task in enumerate(tasks):
            report(i, _run_task(task))
    return [results[i] for i in range(len(tasks))]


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
) -> dict:
    """Every (condition, controller, seed) run and the statistics. ``workers``: processes
    (default: the machine's cores; 1: every run in this process); ``backend``: "ray" (a local
    Ray instance over ``workers`` cores, or the Ray cluster at ``address``) or "processes" (a
    local process pool); default Ray where it is installed. ``extra``: ExperimentConfig fields
    for every run (layout, duration, ...). ``gains``: "tuned" (each controller's shipped
    ``terramj tune`` result, where there is one) or "default". ``progress(done, total,
    started)`` after each run; default a progress bar on stderr."""
    fields = {n: {**(extra or {}), **_gains(n, gains)} for n in controllers}  # read once
    tasks = [(c, n, int(s), fields[n]) for c in conditions for n in controllers for s in seeds]
    runs = run_tasks(tasks, workers, backend, address, progress)
    return summarize(runs, conditions, controllers, seeds)


def _gains(controller: str, gains: str) -> dict:
    """ExperimentConfig fields for a controller's gains: "tuned" (the shipped tuning, where
    there is one) or "default" (the constructor's)."""
    if gains not in ("tuned", "default"):
        raise ValueError(f"unknown gains {gains!r}; valid gains: tuned, default")
    if gains == "default":
        return {}
    from terramj.benchmark.tuning import tuned_gains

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
        out[c] = {"description": CONDITIONS[c].description, "controllers": table, "tests": tests}
    return {
        "conditions": out,
        "runs": runs,
        "seeds": [int(s) for s in seeds],
        "controllers": list(controllers),
    }


def _fmt(stat, spec=".3f"):
    if stat["mean"] is None:
        return "-"
    return f"{stat['mean']:{spec}} ± {stat['std']:{spec}}"


_COLUMNS = (  # (metric, header, format)
    ("rms_x_m", "rms X (m)", ".3f"),
    ("rms_y_m", "rms Y (m)", ".3f"),
    ("contour_rms_m", "contour rms (m)", ".3f"),
    ("contour_max_m", "contour max (m)", ".2f"),
    ("time_to_goal_s", "time to goal (s)", ".1f"),
    ("control_effort", "effort (N^2 m^2)", ".4f"),
)


def markdown(comparison) -> str:
    lines = []
    seeds = comparison["seeds"]
    for c, block in comparison["conditions"].items():
        table = block["controllers"]
        lines.append(f"### {c}: {block['description']}")
        lines.append("")
        reference = c == "reference"
        head = "| controller | at goal, no collision |"
        head += "".join(f" {h} |" for _, h, _ in _COLUMNS)
        head += " p contour vs eismc_rbf |"
        if reference:
            head += " reference rms X / Y (m) | reference time (s) |"
        lines.append(head)
        lines.append("|" + "---|" * (head.count("|") - 1))
        best = {}
        for key, _, _ in _COLUMNS:
            means = [s[key]["mean"] for s in table.values() if s[key]["mean"] is not None]
            best[key] = min(means) if means else None
        for name, s in table.items():
            cells = []
            for key, _, spec in _COLUMNS:
                text = _fmt(s[key], spec)
                if s[key]["mean"] is not None and s[key]["mean"] == best[key]:
                    text = f"**{text}**"
                cells.append(text)
            test = block["tests"].get(name, {}).get("contour_rms_m")
            p = "-" if not test or test["p_value"] is None else f"{test['p_value']:.3g}"
            row = f"| {name} | {s['collision_free']} of {s['runs']} |" + "".join(
                f" {x} |" for x in cells
            )
            row += f" {p} |"
            if reference:
                rx, ry, rt = REFERENCE_TABLE3.get(name, (None, None, None))
                row += f" {rx} / {ry} | {rt} |" if rx is not None else " - | - |"
            lines.append(row)
        lines.append("")
    lines.append(
        f"Means ± standard deviations over seeds {', '.join(map(str, seeds))} (the values "
        "there are); best mean in bold; p: paired two-sided Wilcoxon signed-rank test of "
        "eismc_rbf against the row's controller. Same scenario, soil, disturbance and seeds "
        "for every controller in a condition."
    )
    return "\n".join(lines)


def _box_plot(path, condition, block):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(block["controllers"])
    data = [
        [v for v in block["controllers"][n]["contour_rms_m"]["values"] if v is not None]
        for n in names
    ]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.boxplot([d if d else [np.nan] for d in data], tick_labels=names)
    ax.set_ylabel("contour rms (m)")
    ax.set_title(
        condition + "\n" + textwrap.shorten(block["description"], 90, placeholder="..."),
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_comparison(out_dir, comparison):
    out = pathlib.Path(out_dir)
    json_text = json.dumps(comparison, indent=2, allow_nan=False)
    md_text = markdown(comparison) + "\n"
    for c, block in comparison["conditions"].items():
        write_atomic(out / f"box_{c}.png", lambda p, c=c, b=block: _box_plot(p, c, b))
    write_atomic(out / "comparison.md", lambda p: p.write_text(md_text))
    write_atomic(out / "comparison.json", lambda p: p.write_text(json_text))
