"""The benchmark: conditions, paired tests, worker-count independence, failed runs kept."""

import dataclasses
import itertools
import json
import re

import numpy as np
import pytest

from terramj.benchmark.compare import TIMING_FIELDS, paired_test, run_comparison, summarize
from terramj.benchmark.conditions import CONDITIONS, PATCHES, PUSH_LIMIT_SHARE, resolve, run_one
from terramj.vehicle.mobility import envelope
from terramj.world.disturbance import DISTURBANCES


def _changed(condition):
    nominal = dataclasses.asdict(CONDITIONS["nominal"].config("eismc_rbf", 3))
    other = dataclasses.asdict(CONDITIONS[condition].config("eismc_rbf", 3))
    return {k: v for k, v in other.items() if v != nominal[k]}


def test_conditions_differ_where_they_should_and_nowhere_else():
    assert _changed("nominal") == {}
    assert _changed("no_disturbance") == {"disturbance": "none"}
    assert _changed("reference") == {"disturbance": "reference"}
    assert _changed("soil_mismatch_firm") == {"soil": "sandy_loam", "assumed_soil": "seed_sand"}
    assert _changed("soil_mismatch_loose") == {"assumed_soil": "sandy_loam"}  # true: seed_sand
    assert _changed("soil_mismatch_patchy") == {"soil": "sandy_loam", "soil_patches": PATCHES}
    assert _changed("fast") == {"soil": "sandy_loam", "speed": 3.0}
    push = _changed("push_limit")
    assert set(push) == {"disturbance"}
    limit = envelope("seed_sand", speed=2.0).max_push_N
    assert push["disturbance"]["amplitude"] == pytest.approx(PUSH_LIMIT_SHARE * limit, abs=0.05)
    assert {k: v for k, v in push["disturbance"].items() if k != "amplitude"} == {
        k: v for k, v in dataclasses.asdict(DISTURBANCES["default"]).items() if k != "amplitude"
    }
    assert resolve(["soil_mismatch", "nominal", "soil_mismatch_firm"]) == (
        "soil_mismatch_firm",
        "soil_mismatch_loose",
        "soil_mismatch_patchy",
        "nominal",
    )
    with pytest.raises(ValueError, match="valid conditions: nominal"):
        resolve(["mud"])


def _exact_two_sided_p(diff):
    """The signed-rank test by enumeration of every sign pattern (no ties, no zeros)."""
    ranks = np.argsort(np.argsort(np.abs(diff))) + 1
    observed = ranks[diff > 0].sum()
    stats = [
        sum(r for r, s in zip(ranks, signs) if s)
        for signs in itertools.product([0, 1], repeat=len(diff))
    ]
    stats = np.array(stats)
    tail = min(np.mean(stats >= observed), np.mean(stats <= observed))
    return min(1.0, 2 * tail)


def test_wilcoxon_matches_the_exact_signed_rank_distribution():
    a = [0.031, 0.029, 0.040, 0.033, 0.036, 0.030, None]
    b = [0.050, 0.037, 0.061, 0.047, 0.042, 0.028, 0.045]  # the 7th pair is missing
    out = paired_test(a, b)
    diff = np.array([x - y for x, y in zip(a[:6], b[:6])])
    assert out["pairs"] == 6
    assert out["p_value"] == pytest.approx(_exact_two_sided_p(diff), rel=1e-9)
    assert out["median_difference"] == pytest.approx(np.median(diff))
    every = paired_test([1.0] * 6, [2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    assert every["p_value"] == pytest.approx(2 / 2**6)  # all six one way: 2 / 64
    assert paired_test([1.0, 2.0], [1.0, 2.0])["p_value"] is None  # no difference to test


def _strip_timings(comparison):
    c = json.loads(json.dumps(comparison))
    for run in c["runs"]:
        for field in TIMING_FIELDS:
            run.pop(field)
    for block in c["conditions"].values():
        for entry in block["controllers"].values():
            for field in TIMING_FIELDS:
                entry.pop(field, None)
    return c


def test_one_and_two_workers_give_the_same_comparison():
    kwargs = dict(
        conditions=("nominal", "no_disturbance"),
        controllers=("eismc_rbf", "kanayama"),
        seeds=(0, 1),
        extra={"duration": 2.0},
        progress=lambda *a: None,
    )
    one = run_comparison(workers=1, **kwargs)
    two = run_comparison(workers=2, backend="processes", **kwargs)

    assert _strip_timings(one) == _strip_timings(two)
    assert [(r["condition"], r["controller"], r["seed"]) for r in one["runs"]] == [
        (c, n, s) for c in kwargs["conditions"] for n in kwargs["controllers"] for s in (0, 1)
    ]
    # the two conditions really differ (the push), the same seed gives the same world
    nominal, calm = one["runs"][0], one["runs"][4]
    assert nominal["disturbance_peak_N"] == 25.0 and calm["disturbance_peak_N"] == 0.0


@pytest.mark.slow
def test_the_ray_backend_gives_the_same_comparison():
    """A local Ray instance (2 CPUs), for real: the same runs as in this process."""
    pytest.importorskip("ray")
    kwargs = dict(
        conditions=("nominal",),
        controllers=("eismc_rbf",),
        seeds=(0, 1),
        extra={"duration": 2.0},
        progress=lambda *a: None,
    )
    local = run_comparison(workers=1, **kwargs)
    on_ray = run_comparison(workers=2, backend="ray", **kwargs)
    strip = lambda c: [  # noqa: E731
        {k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in c["runs"]
    ]
    assert strip(local) == strip(on_ray) and len(strip(on_ray)) == 2
    assert all(r["status"] == "ok" for r in on_ray["runs"])
    with pytest.raises(ValueError, match="ray backend"):
        run_comparison(backend="processes", address="ray://nowhere:10001", **kwargs)


@pytest.mark.parametrize("condition", ["push_limit", "nominal"])
def test_every_condition_takes_every_controllers_tuned_gains(condition):
    """A condition's scenario is built with the controller's own gains (push_limit's
    envelope once refused the type-2 fuzzy law's tuned keywords for eismc_rbf's)."""
    from terramj.benchmark.compare import _gains
    from terramj.benchmark.conditions import CONDITIONS

    for name in ("type2_fuzzy", "kanayama", "mpc"):
        extra = {"duration": 0.1, **_gains(name, "tuned")}
        config = CONDITIONS[condition].config(name, 0, **extra)
        assert config.controller == name and config.controller_params == extra["controller_params"]
    run = run_one(condition, "kanayama", 0, extra={"duration": 0.1, **_gains("kanayama", "tuned")})
    assert run["status"] == "ok", run["error"]


def test_a_failed_run_is_recorded_not_dropped():
    bad = run_one("nominal", "eismc_rbf", 0, extra={"layout": "maze"})
    assert bad["status"] == "error" and "layout" in bad["error"]
    summary = summarize([bad], ("nominal",), ("eismc_rbf",), (0,))
    entry = summary["conditions"]["nominal"]["controllers"]["eismc_rbf"]
    assert entry["errors"] == 1 and entry["runs"] == 1 and entry["reached"] == 0
    assert entry["contour_rms_m"]["values"] == [None] and entry["contour_rms_m"]["mean"] is None


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["processes", "ray"])
def test_an_interrupted_compare_leaves_no_worker_behind(tmp_path, backend):
    """SIGTERM to `terramj compare --workers 2`: exit status 143, no comparison written, and
    no worker process still running its runs."""
    if backend == "ray":
        pytest.importorskip("ray")
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "cmp"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "terramj",
            "compare",
            "--out",
            str(out),
            "--workers",
            "2",
            "--backend",
            backend,
            "--conditions",
            "nominal",
            "--seeds",
            "0-3",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,  # the installed package, not the checkout's sources
    )
    # SIGTERM once the first run has finished (the progress bar says so): the backend is up
    # and the workers are busy with the next runs, however long Ray took to start
    import threading

    chunks, started = [], threading.Event()

    def read():
        while True:
            block = proc.stderr.read(64)
            if not block:
                break
            chunks.append(block)
            if re.search(r"\] 1/\d+ runs", "".join(chunks)):
                started.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert started.wait(timeout=180), "".join(chunks)[-1000:]
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    reader.join(timeout=10)
    err = "".join(chunks)
    # the lines that say why (a Ray core's fatal check prints a long stack trace after them)
    why = [line for line in err.splitlines() if re.search(r"Check failed|FATAL|Error|\*\*\*", line)]
    assert proc.returncode == 143, "\n".join(why[:20]) + "\n...\n" + err[-1000:]
    assert not (out / "comparison.json").exists()
    # every run that finished is kept, and the message says how many
    kept = (out / "runs.jsonl").read_text().splitlines()
    assert len(kept) >= 1
    assert re.search(rf"{len(kept)} finished runs kept in .*runs.jsonl; --resume", err), err
    time.sleep(1.0)
    mine = str(out).encode()
    left = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if mine in f.read():
                    left.append(pid)
        except OSError:
            continue
    assert not left, left


def test_an_interrupted_then_resumed_comparison_equals_an_uninterrupted_one(tmp_path):
    """Interrupted after two of four runs, the journal holds those two; resumed, only the
    other two run and the comparison is the uninterrupted one's (timings aside)."""
    from terramj.benchmark.journal import Journal

    kwargs = dict(
        conditions=("nominal",),
        controllers=("eismc_rbf", "kanayama"),
        seeds=(0, 1),
        extra={"duration": 1.0},
        workers=1,
    )
    whole = run_comparison(progress=lambda *a: None, **kwargs)

    def stop_after_two(done, total):
        if done == 2:
            raise KeyboardInterrupt

    journal = Journal(tmp_path / "runs.jsonl")
    with pytest.raises(KeyboardInterrupt):
        run_comparison(progress=stop_after_two, journal=journal, **kwargs)
    assert len((tmp_path / "runs.jsonl").read_text().splitlines()) == 2
    resumed = Journal(tmp_path / "runs.jsonl", resume=True)
    assert resumed.resumed == 2
    ran = []
    again = run_comparison(progress=lambda d, t: ran.append(d), journal=resumed, **kwargs)
    assert ran == [2, 3, 4]  # the two kept, then only the two missing runs
    assert _strip_timings(again) == _strip_timings(whole)


#: A planner too weak to find a safe path: a swarm of 2 particles for 1 iteration.
_BLIND = {"iterations": 1, "restarts": 1, "max_restarts": 1, "n_particles": 2, "corridors": 0}


@pytest.mark.slow
def test_each_failure_cause_is_produced_on_purpose_and_recorded_as_such(traced_gains):
    """Every cause of comparison.json's `failure`, made to happen: the blind planner's
    unsafe path driven into an obstacle (collision), no safe first plan (planning), a
    gain that does not exist (error), a run cut short while moving (timeout), a rover held
    by the 150 N push without the recovery, K11 and K12 (stall); and the counts of summarize."""
    unsafe = {"plan_options": {**_BLIND, "raise_on_failure": False}, "replan": False}
    runs = [
        run_one("no_disturbance", "pure_pursuit", 0, extra={**unsafe, "duration": 40.0}),
        run_one("nominal", "kanayama", 0, extra={"plan_options": _BLIND, "duration": 2.0}),
        run_one("nominal", "kanayama", 1, extra={"controller_params": {"nope": 1.0}}),
        run_one("nominal", "kanayama", 2, extra={"duration": 5.0}),
        run_one(
            "reference",
            "stanley",
            0,
            extra={
                "recovery": False,
                "escape": False,
                "pivot": False,
                "controller_params": traced_gains["stanley"],
            },
        ),
    ]
    causes = [r["failure"] for r in runs]
    assert causes == ["collision", "planning", "error", "timeout", "stall"]
    assert runs[0]["collisions"] > 0 and runs[0]["status"] == "ok"
    assert "PlanningError" in runs[1]["error"] and "nope" in runs[2]["error"]
    assert runs[3]["sim_time_s"] == pytest.approx(5.0, abs=0.03) and not runs[3]["reached_goal"]
    kanayama = runs[1:4]  # nominal, seeds 0-2
    summary = summarize(kanayama, ("nominal",), ("kanayama",), (0, 1, 2))
    counts = summary["conditions"]["nominal"]["controllers"]["kanayama"]["failures"]
    assert counts == {"stall": 0, "collision": 0, "timeout": 1, "planning": 1, "error": 1}
