"""The benchmark's statistics and report against closed forms on synthetic runs: the
signed-rank distribution, the Hodges-Lehmann shift and its exact interval, the smallest
p-value, the ranking, the failure counts, and what the report shows."""

import itertools
import math

import numpy as np
import pytest

from terramj.benchmark.compare import FAILURES, ranking, summarize
from terramj.benchmark.paired import (
    hodges_lehmann,
    min_p_value,
    paired_test,
    shift_interval,
    signed_rank_distribution,
)
from terramj.benchmark.report import markdown, write_comparison


def test_the_signed_rank_distribution_counts_every_sign_pattern():
    for n in (1, 4, 7):
        sums = [
            sum(r for r, s in zip(range(1, n + 1), signs) if s)
            for signs in itertools.product([0, 1], repeat=n)
        ]
        counts = np.bincount(sums, minlength=n * (n + 1) // 2 + 1) / 2**n
        np.testing.assert_allclose(signed_rank_distribution(n), counts, rtol=0, atol=1e-15)
    # the tables' value: n = 10, P(T+ <= 8) = 25 / 1024 (the two-sided 5 % critical value 8)
    assert np.cumsum(signed_rank_distribution(10))[8] == pytest.approx(25 / 1024, rel=1e-12)


def test_hodges_lehmann_and_its_interval_against_closed_forms():
    # Walsh averages of (1, 2, 3): 1, 1.5, 2, 2, 2.5, 3 -> median 2
    assert hodges_lehmann([1.0, 2.0, 3.0]) == 2.0
    assert hodges_lehmann([]) is None
    # n = 10: k = 9, the 9th smallest and 9th largest of the 55 Walsh averages, coverage
    # 1 - 2 * 25/1024
    d = np.array([-0.3, 0.1, 0.4, 0.7, 1.0, 1.2, 1.5, 2.1, 2.6, 3.3])
    i, j = np.triu_indices(10)
    walsh = np.sort((d[i] + d[j]) / 2)
    ci = shift_interval(d)
    assert (ci["low"], ci["high"]) == (walsh[8], walsh[46])
    assert ci["coverage"] == pytest.approx(1 - 2 * 25 / 1024)
    # n = 5: no 95 % interval exists; the full range, covering 1 - 2 / 32 = 0.9375
    ci = shift_interval([0.5, -0.2, 0.1, 0.9, 0.3])
    assert (ci["low"], ci["high"], ci["coverage"]) == (-0.2, 0.9, 0.9375)
    # a shift by c moves the estimate and the interval by c
    moved = shift_interval(d + 5.0)
    assert moved["low"] == pytest.approx(walsh[8] + 5.0)
    assert hodges_lehmann(d + 5.0) == pytest.approx(hodges_lehmann(d) + 5.0)


def test_the_smallest_p_is_what_the_pairs_allow():
    assert min_p_value(5) == 0.0625  # the "every p is 0.0625 with 5 seeds"
    assert min_p_value(10) == pytest.approx(2 / 1024)
    assert min_p_value(0) is None
    every = paired_test([1.0] * 5, [2.0, 3.0, 4.0, 5.0, 6.0])  # all one way: the smallest
    assert every["p_value"] == pytest.approx(every["min_p"]) and every["min_p"] == 0.0625
    assert every["hodges_lehmann"] == -3.0  # the differences -1..-5: median Walsh -3


def _runs(condition, table):
    """Synthetic runs: {controller: [(contour rms or None, failure), ...]} per seed."""
    runs = []
    for name, per_seed in table.items():
        for seed, (contour, failure) in enumerate(per_seed):
            runs.append(
                {
                    "condition": condition,
                    "controller": name,
                    "seed": seed,
                    "status": "error" if failure in ("planning", "error") else "ok",
                    "failure": failure,
                    "reached_goal": failure in (None, "collision"),
                    "collisions": int(failure == "collision"),
                    "contour_rms_m": contour,
                }
            )
    return runs


def _summary():
    table = {
        "eismc_rbf": [(0.02, None), (0.03, None), (0.5, "stall"), (0.025, None)],
        "kanayama": [(0.04, None), (0.05, None), (0.06, None), (0.045, None)],
        "stanley": [(0.01, None), (0.2, "collision"), (None, "error"), (0.3, "timeout")],
        "mpc": [(0.035, None), (0.03, None), (0.04, None), (0.02, None)],
    }
    return summarize(_runs("nominal", table), ("nominal",), tuple(table), range(4))


def test_the_ranking_puts_arrivals_first_then_the_median_contour():
    block = _summary()["conditions"]["nominal"]
    order = [(r["controller"], r["arrivals"], r["contour_rms_median_m"]) for r in block["ranking"]]
    # arrivals: kanayama 4, mpc 4, eismc_rbf 3, stanley 1 (its collision does not count)
    assert order == [
        ("mpc", 4, pytest.approx(np.median([0.035, 0.03, 0.04, 0.02]))),
        ("kanayama", 4, pytest.approx(0.0475)),
        ("eismc_rbf", 3, pytest.approx(0.0275)),
        ("stanley", 1, pytest.approx(0.2)),
    ]
    counts = block["controllers"]["stanley"]["failures"]
    assert counts == {"stall": 0, "collision": 1, "timeout": 1, "planning": 0, "error": 1}
    assert set(counts) == set(FAILURES)
    assert ranking({}) == []


def test_the_report_ranks_says_failures_and_bolds_only_intervals_that_exclude_zero(tmp_path):
    text = markdown(_summary())
    rows = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line]
    assert [r.split("|")[2].strip() for r in rows[1:]] == [
        "mpc",
        "kanayama",
        "eismc_rbf",
        "stanley",
    ]
    assert "collision 1, timeout 1, error 1" in text
    assert "stall 1" in text
    # 4 pairs: no interval excludes zero at 4 pairs' best coverage (1 - 2/16), nothing bold
    assert "**" not in text and "87.50%" in text and "(>= 0.25)" in text
    # no baseline among the controllers: no test column and no footnote of it
    block = _summary()
    block["conditions"]["nominal"]["tests"] = {}
    plain = markdown(block)
    assert "shift" not in plain and "Wilcoxon" not in plain
    write_comparison(tmp_path, _summary())
    assert (tmp_path / "overview.png").stat().st_size > 0
    assert (tmp_path / "box_nominal.png").stat().st_size > 0


def test_bold_marks_an_interval_that_excludes_zero():
    a = [0.01 * k for k in range(1, 11)]
    b = [x + 0.05 + 0.001 * k for k, x in enumerate(a)]  # b higher on every seed
    test = paired_test(a, b)
    assert test["ci95"]["high"] < 0 and math.isclose(test["min_p"], 2 / 1024)
    from terramj.benchmark.report import _effect

    assert _effect(test).startswith("**-54.50 [")  # mm: the median of -50.0 .. -59.0
