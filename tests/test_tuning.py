"""``terramj tune``: the same optimizer, budget and objective for every controller, on seeds
the benchmark never evaluates; the shipped gains load and beat the defaults."""

import json
import math
import pathlib

import pytest

from terramj.benchmark import tuning
from terramj.benchmark.compare import _gains
from terramj.cli import main
from terramj.control import CONTROLLERS, make
from terramj.control.gains import Gain
from terramj.experiment import ExperimentConfig

SHIPPED = sorted(p.stem for p in tuning.TUNED_DIR.glob("*.json"))


def test_every_controller_has_a_search_space_of_its_own_keywords():
    assert set(tuning.SPACES) == set(CONTROLLERS)
    for name, space in tuning.SPACES.items():
        point = tuning.default_point(name)
        assert all(0.0 <= u <= 1.0 for u in point)
        gains = tuning.gains_at(name, point)
        make(name, **gains)  # every gain is a constructor keyword
        # the first member of the population is the constructor's defaults
        for g in space:
            default = make(name)
            value = getattr(default, g.name, None)
            if value is not None and not hasattr(value, "__len__"):
                assert gains[g.name] == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize("log", [False, True])
def test_a_gain_maps_the_unit_interval_onto_its_range_and_back(log):
    g = Gain("x", 0.1, 10.0, log=log)
    assert g.value(0.0) == pytest.approx(0.1) and g.value(1.0) == pytest.approx(10.0)
    mid = g.value(0.5)
    assert mid == pytest.approx(1.0 if log else 5.05)  # geometric or arithmetic midpoint
    for u in (0.0, 0.3, 0.77, 1.0):
        assert g.unit(g.value(u)) == pytest.approx(u)
    assert Gain("y", 1.0, 2.0, pair=True).value(0.5) == (1.5, 1.5)


def test_the_objective_of_a_run_is_its_documented_sum():
    run = {"status": "ok", "collisions": 0, "contour_rms_m": 0.03}
    run.update(governor_delay_s=2.0, control_effort=0.09)
    assert tuning.run_objective(run) == pytest.approx(0.6 + 0.4 + 0.09)
    assert tuning.run_objective({**run, "collisions": 1}) == tuning.FAILED_RUN
    assert tuning.run_objective({"status": "error"}) == tuning.FAILED_RUN


def test_training_seeds_never_overlap_the_benchmark_seeds():
    assert set(tuning.TRAINING_SEEDS).isdisjoint(range(10))
    assert len(tuning.TRAINING_SEEDS) == 20


def test_the_training_set_is_the_nominal_seeds_then_each_extra_condition(monkeypatch):
    """``--also``: the runs in order, repeats dropped; the objective is the mean of T1 over
    all of them (synthetic runs whose contour rms says which run they are: closed form)."""
    got = tuning.training_set((100, 101), (("fast", (100,)), ("reference", (3, 3))))
    assert got == (("nominal", 100), ("nominal", 101), ("fast", 100), ("reference", 3))
    with pytest.raises(ValueError, match="condition"):
        tuning.training_set((100,), (("fastest", (1,)),))
    with pytest.raises(ValueError, match="seed"):
        tuning.training_set(())

    def fake(function, tasks, **runner):
        return [
            {"status": "ok", "collisions": 0, "contour_rms_m": 0.05 * (s + (c == "fast"))}
            | {"governor_delay_s": 0.0, "control_effort": 0.0}
            for c, _, s, _ in tasks
        ]

    monkeypatch.setattr(tuning, "run_tasks", fake)
    (value,) = tuning.objective("kanayama", [{}], seeds=got)
    assert value == pytest.approx((100 + 101 + 101 + 3) / 4)
    from types import SimpleNamespace

    from terramj.cli.args import seed_list
    from terramj.cli.benchmark import _tune_command

    args = SimpleNamespace(
        controller="kanayama",
        budget=96,
        out="k.json",
        seeds=tuning.TRAINING_SEEDS,
        also=[("fast", seed_list("100-102"))],
        duration=tuning.TRAINING_DURATION,
        extend=None,
    )
    assert _tune_command(args) == (
        "terramj tune kanayama --budget 96 --out k.json --also fast=100,101,102"
    )
    args.budget, args.extend = 144, "k96.json"
    assert _tune_command(args) == (
        "terramj tune kanayama --budget 144 --out k.json --also fast=100,101,102 --extend k96.json"
    )


def test_the_budget_must_be_whole_generations():
    for bad in (8, 20, 0, 16.0):
        with pytest.raises(ValueError, match="budget"):
            tuning.check_budget(bad)
    tuning.check_budget(16)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_tunings_are_complete_and_loaded_by_compare(name):
    doc = json.loads((tuning.TUNED_DIR / f"{name}.json").read_text())
    assert doc["controller"] == name and name in CONTROLLERS
    budgets = {json.loads((tuning.TUNED_DIR / f"{n}.json").read_text())["budget"] for n in SHIPPED}
    budget = budgets.pop()
    assert not budgets  # equal budgets for every shipped tuning
    assert doc["budget"] == doc["evaluations"] == len(doc["history"]) == budget
    # one training set for all (the budget-144 campaign's mixed one, tuning/budget144/)
    trainings = {
        json.dumps(json.loads((tuning.TUNED_DIR / f"{n}.json").read_text())["training"])
        for n in SHIPPED
    }
    assert len(trainings) == 1 and len(tuning.training_set(*_training(doc))) == 20
    assert doc["command"].startswith(f"terramj tune {name} --budget {budget} ")
    # the result is the best of its own history, and the first member the defaults
    best = min(h["objective"] for h in doc["history"])
    assert doc["objective"] == best <= doc["default_objective"]
    assert doc["history"][0]["objective"] == doc["default_objective"]
    # within the search space, and not at a bound of its present ranges (T2: they hold the
    # optimum)
    point = []
    for g in tuning.SPACES[name]:
        v = doc["gains"][g.name]
        v = v[0] if isinstance(v, list) else v
        assert g.low * (1 - 1e-9) <= v <= g.high * (1 + 1e-9)
        point.append(g.unit(v))
    assert tuning.gains_at_bounds(name, point) == []
    params = _gains(name, "tuned")["controller_params"]
    config = ExperimentConfig(controller=name, controller_params=params)
    assert config.controller_params == tuning.tuned_gains(name)
    assert _gains(name, "default") == {}


def test_controller_params_are_checked_by_name():
    with pytest.raises(ValueError, match="controller_params"):
        ExperimentConfig(controller="kanayama", controller_params={"kz": 1.0})


@pytest.mark.parametrize(
    "args,message",
    [
        (["tune", "pid", "--out", "x.json"], "pure_pursuit"),
        (["tune", "kanayama", "--budget", "12", "--out", "x.json"], "multiple of 8"),
        (["tune", "kanayama", "--out", "/no/such/folder/x.json"], "cannot write"),
        (["tune", "kanayama", "--also", "bogus=1", "--out", "x.json"], "valid conditions"),
        (["tune", "kanayama", "--also", "fast", "--out", "x.json"], "CONDITION=SEEDS"),
    ],
)
def test_bad_tune_arguments_exit_2(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        status = main(args)
    except SystemExit as exc:
        status = exc.code
    assert status == 2
    assert message in capsys.readouterr().err


def test_tune_refuses_to_replace_a_file_without_force(tmp_path, capsys):
    out = tmp_path / "k.json"
    out.write_text("{}")
    assert main(["tune", "kanayama", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and out.read_text() == "{}"


def _training(doc):
    """A tuning result's training set as ``training_set``'s arguments."""
    training = doc["training"]
    return training["seeds"], tuple(training.get("extra", {}).items())


@pytest.mark.slow
def test_tuned_gains_beat_the_defaults_on_the_training_objective():
    """The shipped pure-pursuit tuning, re-evaluated on its 20 training runs: its objective
    is the one the tuning recorded and tests/data/training_objective.json stores (the runs
    are deterministic, so this is the check that the loop under them has not changed since
    the tuning) and below the defaults' recorded one."""
    name = "pure_pursuit"
    doc = json.loads((tuning.TUNED_DIR / f"{name}.json").read_text())
    stored = json.loads(
        (pathlib.Path(__file__).parent / "data" / "training_objective.json").read_text()
    )
    assert stored[name]["recorded_by_the_tuning"] == doc["objective"]
    (tuned,) = tuning.objective(
        name,
        [tuning.tuned_gains(name)],
        seeds=tuning.training_set(*_training(doc)),
        workers=2,
        backend="processes",
        progress=lambda *a: 0,
    )
    assert math.isclose(tuned, stored[name]["objective"], rel_tol=1e-9)
    assert tuned < 0.9 * doc["default_objective"]


@pytest.mark.slow
def test_an_interrupted_then_resumed_tuning_equals_an_uninterrupted_one(tmp_path):
    """The journal keeps every training run; a resumed tuning reruns none of them and
    writes the uninterrupted tuning (its wall time aside)."""
    from terramj.benchmark.journal import Journal

    kwargs = dict(seeds=(100,), duration=0.3, workers=1)
    whole = tuning.tune("kanayama", 16, **kwargs)
    calls = []

    def stop(done, total):
        calls.append(done)
        if len(calls) == 5:
            raise KeyboardInterrupt

    journal = Journal(tmp_path / "t.runs.jsonl")
    with pytest.raises(KeyboardInterrupt):
        tuning.tune("kanayama", 16, progress=stop, journal=journal, **kwargs)
    assert len(journal.done) == 5
    resumed = tuning.tune(
        "kanayama", 16, journal=Journal(tmp_path / "t.runs.jsonl", resume=True), **kwargs
    )
    whole.pop("wall_time_s"), resumed.pop("wall_time_s")
    assert json.dumps(resumed) == json.dumps(whole)


def test_convergence_is_the_last_thirds_improvement_of_the_best():
    from terramj.benchmark.tuning import CONVERGED_WITHIN, convergence

    rows = [{"objective": v} for v in (3.0, 2.0, 2.5, 1.0, 1.2, 0.99)]  # last third: 1.2, 0.99
    c = convergence(rows)
    assert c["best_so_far"] == [3.0, 2.0, 2.0, 1.0, 1.0, 0.99]
    assert c["best_before_last_third"] == 1.0 and c["best_at_end"] == 0.99
    assert c["improvement_in_last_third"] == pytest.approx(0.01)
    assert c["converged"] and CONVERGED_WITHIN == 0.02
    late = convergence([{"objective": v} for v in (3.0, 2.0, 2.5, 1.0, 1.2, 0.9)])
    assert late["improvement_in_last_third"] == pytest.approx(0.1) and not late["converged"]
    # each shipped tuning records the convergence its own history gives
    for name in SHIPPED:
        shipped = json.loads((tuning.TUNED_DIR / f"{name}.json").read_text())
        assert convergence(shipped["history"]) == shipped["convergence"]
    with pytest.raises(ValueError, match="3 evaluations"):
        convergence(rows[:2])


def test_gains_at_the_bounds_of_their_ranges_are_named():
    """A tuned gain within 2 % of its range's ends (in the unit cube: below 0.02, above 0.98)
    sits at a bound; exactly 0.02 or 0.98 does not."""
    names = [g.name for g in tuning.SPACES["eismc_rbf"]]
    assert names == ["k_position", "lam", "k", "theta", "sigma1"]
    assert tuning.gains_at_bounds("eismc_rbf", [0.99, 0.5, 0.5, 0.01, 0.5]) == [
        "k_position",
        "theta",
    ]
    assert tuning.gains_at_bounds("eismc_rbf", [0.02, 0.98, 0.5, 0.5, 1.0]) == ["sigma1"]
    assert tuning.gains_at_bounds("kanayama", [0.5, 0.5, 0.5]) == []
    # the point of a value: k_position 14.8 of [0.4, 15] is at the bound, 13 is not
    gain = tuning.SPACES["eismc_rbf"][0]
    assert tuning.gains_at_bounds("eismc_rbf", [gain.unit(14.8), 0.5, 0.5, 0.5, 0.5]) == [
        "k_position"
    ]
    assert tuning.gains_at_bounds("eismc_rbf", [gain.unit(13.0), 0.5, 0.5, 0.5, 0.5]) == []


def _bowl(gains) -> float:
    """A closed-form stand-in for the training objective: smooth, its minimum inside."""
    return float(sum(math.log(v) ** 2 for v in gains.values()))


def test_an_extended_tuning_is_the_longer_one_with_the_earlier_evaluations_replayed(
    monkeypatch,
):
    """Differential evolution is seeded and does not read the budget: a budget-24 tuning
    extending a budget-16 one equals the budget-24 tuning from scratch in every evaluation
    (a second method), runs only its 8 new evaluations and the earlier best once more (the
    check that the loop has not changed), and replays the other 16; where the objective
    has changed since, it refuses."""
    calls, shift = [], [0.0]

    def fake(controller, gains_list, seeds, duration, **runner):
        calls.append(len(gains_list))
        return [_bowl(g) + shift[0] for g in gains_list]

    monkeypatch.setattr(tuning, "objective", fake)
    kwargs = dict(backend="processes", workers=1)
    short = tuning.tune("kanayama", 16, **kwargs)
    scratch = tuning.tune("kanayama", 24, **kwargs)
    calls.clear()
    longer = tuning.tune("kanayama", 24, extend=json.loads(json.dumps(short)), **kwargs)
    assert calls == [1, 8] and longer["replayed"] == 16 and scratch["replayed"] == 0
    assert longer["history"] == scratch["history"] and longer["history"][:16] == short["history"]
    assert longer["gains"] == scratch["gains"] and longer["convergence"] == scratch["convergence"]
    shift[0] = 1e-6  # the loop changed since the short tuning
    with pytest.raises(ValueError, match="loop changed"):
        tuning.tune("kanayama", 24, extend=short, **kwargs)
    for change, field in (
        (dict(controller="stanley"), "controller"),
        (dict(seeds=(100, 101)), "training.seeds"),
        (dict(extra=(("fast", (100,)),)), "training.extra"),
        (dict(duration=10.0), "training.duration_s"),
        (dict(budget=16), "budget must exceed"),
    ):
        args = dict(controller="kanayama", budget=24, extend=short, **kwargs) | change
        with pytest.raises(ValueError, match=field.replace(".", r"\.")):
            tuning.tune(args.pop("controller"), args.pop("budget"), **args)


def test_tune_extend_names_what_does_not_match(tmp_path, capsys):
    earlier = tmp_path / "k16.json"
    earlier.write_text(json.dumps({"controller": "stanley", "training": {}, "history": []}))
    out = str(tmp_path / "k.json")
    assert main(["tune", "kanayama", "--extend", str(earlier), "--out", out]) == 2
    assert "--extend" in (err := capsys.readouterr().err) and "controller" in err
    assert main(["tune", "kanayama", "--extend", str(tmp_path / "none"), "--out", out]) == 2
    assert "No such file" in capsys.readouterr().err


def test_tune_extend_refuses_a_tuning_the_loop_no_longer_reproduces(tmp_path, capsys, monkeypatch):
    shift = [0.0]
    monkeypatch.setattr(
        tuning, "objective", lambda c, gains, *a, **k: [_bowl(g) + shift[0] for g in gains]
    )
    earlier = tmp_path / "k16.json"
    earlier.write_text(json.dumps(tuning.tune("kanayama", 16, backend="processes", workers=1)))
    shift[0] = 1e-3
    out = tmp_path / "k24.json"
    args = ["tune", "kanayama", "--budget", "24", "--extend", str(earlier), "--out", str(out)]
    assert main([*args, "--backend", "processes", "--workers", "1"]) == 2
    assert "loop changed" in capsys.readouterr().err
    assert not out.exists() and not out.with_suffix(".runs.jsonl").exists()


def _pid_and_calls(_):
    """A worker's process id and how many tasks that process has run (module state)."""
    import os

    _pid_and_calls.count = getattr(_pid_and_calls, "count", 0) + 1
    return os.getpid(), _pid_and_calls.count


def test_a_process_pool_block_keeps_its_workers_across_calls():
    """Inside ``executor.process_pool`` the calls share one pool, whose workers keep their
    state (a tuning's generations then plan each training seed once per worker); outside it
    each call starts new workers."""
    from terramj.benchmark import executor
    from terramj.benchmark.executor import process_pool, run_tasks

    tasks = [(i,) for i in range(8)]
    with process_pool(2):
        first = run_tasks(_pid_and_calls, tasks, workers=2, backend="processes")
        second = run_tasks(_pid_and_calls, tasks, workers=2, backend="processes")
        # the block's pool (one worker may have run every task of a call: they are short)
        workers = set(executor._SHARED["pool"]._processes)
    both = first + second
    assert {pid for pid, _ in both} <= workers
    for pid in workers:  # each worker's count went on from one call to the next, never reset
        counts = sorted(n for p, n in both if p == pid)
        assert counts == list(range(1, len(counts) + 1))
    third = run_tasks(_pid_and_calls, tasks, workers=2, backend="processes")
    assert not {pid for pid, _ in third} & workers


def test_a_tuning_on_a_shared_pool_equals_the_serial_one():
    kwargs = dict(seeds=(100, 101), duration=0.3)
    serial = tuning.tune("kanayama", 16, workers=1, backend="processes", **kwargs)
    pooled = tuning.tune("kanayama", 16, workers=2, backend="processes", **kwargs)
    assert [h["objective"] for h in pooled["history"]] == [
        h["objective"] for h in serial["history"]
    ]
    assert pooled["gains"] == serial["gains"]
