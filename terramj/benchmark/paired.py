"""Paired comparisons of two controllers over the same seeds: the Wilcoxon signed-rank test,
the Hodges-Lehmann estimate of the difference with its distribution-free confidence
interval, and the smallest p-value the number of pairs allows.

For n paired differences d_i (a minus b, zeros left out), the signed-rank statistic T+ (the
sum of the ranks of |d_i| over the positive d_i) takes each of its values under the null
hypothesis (the differences symmetric about 0) with the probability that a subset of
{1, ..., n} has that sum, over 2^n subsets (:func:`signed_rank_distribution`). The
Hodges-Lehmann estimate is the median of the n (n + 1) / 2 Walsh averages (d_i + d_j) / 2,
i <= j; the interval is [W_(k), W_(M + 1 - k)] of the sorted Walsh averages W (M of them),
k the largest rank with 2 P(T+ <= k - 1) <= 1 - confidence (Hollander and Wolfe's exact
interval): it covers the true shift with probability 1 - 2 P(T+ <= k - 1) (``coverage``).
With n <= 5 no k reaches 95 %: the interval is then the full range of the Walsh averages,
covering 1 - 2^(1 - n) (0.9375 for 5 pairs), which ``coverage`` says.

The two-sided exact p-value can be no smaller than 2 P(T+ = 0) = 2^(1 - n) (``min_p``):
with 5 seeds, 0.0625, whatever the data.
"""

from __future__ import annotations

import numpy as np
from scipy import stats as scipy_stats

__all__ = [
    "paired_test",
    "signed_rank_distribution",
    "hodges_lehmann",
    "shift_interval",
    "min_p_value",
]


def signed_rank_distribution(n: int) -> np.ndarray:
    """P(T+ = t) for t = 0 .. n (n + 1) / 2 under the null hypothesis, n pairs (no ties)."""
    counts = np.zeros(n * (n + 1) // 2 + 1)
    counts[0] = 1.0
    for rank in range(1, n + 1):  # subsets of {1..rank}: without rank, or with it
        counts[rank:] = counts[rank:] + counts[:-rank].copy()
    return counts / 2.0**n


def min_p_value(n: int) -> float | None:
    """The smallest two-sided exact p-value of n non-zero paired differences: 2^(1 - n)."""
    return min(1.0, 2.0 ** (1 - n)) if n else None


def _walsh(d: np.ndarray) -> np.ndarray:
    i, j = np.triu_indices(len(d))
    return np.sort(0.5 * (d[i] + d[j]))


def hodges_lehmann(differences) -> float | None:
    """The median of the Walsh averages of the paired ``differences`` (None if none)."""
    d = np.asarray(differences, dtype=np.float64)
    return float(np.median(_walsh(d))) if len(d) else None


def shift_interval(differences, confidence: float = 0.95) -> dict:
    """{"low", "high", "coverage"}: the exact distribution-free interval of the shift (the
    differences' centre of symmetry) at ``confidence`` or, where the pairs are too few for
    it, the widest one there is (the Walsh averages' range) with its own coverage."""
    d = np.asarray(differences, dtype=np.float64)
    n = len(d)
    if n == 0:
        return {"low": None, "high": None, "coverage": None}
    cdf = np.cumsum(signed_rank_distribution(n))  # P(T+ <= t)
    alpha = 1.0 - confidence
    k = int(np.searchsorted(2.0 * cdf, alpha, side="right"))  # 2 P(T+ <= k - 1) <= alpha
    k = max(k, 1)
    walsh = _walsh(d)
    return {
        "low": float(walsh[k - 1]),
        "high": float(walsh[len(walsh) - k]),
        "coverage": float(1.0 - 2.0 * cdf[k - 1]),
    }


def paired_test(a, b) -> dict:
    """Two-sided Wilcoxon signed-rank test of paired samples ``a`` and ``b`` (None where a
    value is missing; those pairs are left out) with the effect: ``median_difference`` and
    ``hodges_lehmann`` (a minus b), its interval (``ci95``: low, high, coverage), and
    ``min_p``, the smallest p the pairs allow. p_value None with no non-zero difference."""
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    diff = np.array([x - y for x, y in pairs], dtype=np.float64)
    nonzero = int(np.count_nonzero(diff))
    out = {
        "p_value": None,
        "median_difference": None,
        "hodges_lehmann": hodges_lehmann(diff),
        "ci95": shift_interval(diff),
        "min_p": min_p_value(nonzero),
        "pairs": len(pairs),
    }
    if len(pairs):
        out["median_difference"] = float(np.median(diff))
    if nonzero:
        out["p_value"] = float(scipy_stats.wilcoxon(diff).pvalue)
    return out
