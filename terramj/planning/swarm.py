"""One particle-swarm engine with several update rules (docs/model.md P4; E27-E31).

Rules (``rule``):
  * ``"pso"``: E27-E28, v <- v + alpha chi1 (p_i - x) + beta chi2 (g - x), x <- x + v, with
    alpha = beta = 2 and the usual velocity clamp (|v| <= v_max = 0.2 of the search range per
    dimension): the printed E27 has no inertia and diverges without it.
  * ``"pso_inertia"``: E29, the same with a random inertia Omega ~ U(0, 1) multiplying v.
  * ``"apso"``: E30-E31, accelerated PSO (Yang): x <- (1 - beta) x + beta g + alpha eps,
    eps ~ N(0, 1), beta = 0.5, alpha = alpha0 * gamma^t * L (L: search range per dimension).
  * ``"capso"``: APSO with beta_t from a chaotic map (Gandomi et al. 2013: the attraction
    parameter follows a chaotic sequence), alpha = alpha0 * gamma^t * L.

Positions are clipped to the bounds (the field). The cost function takes the whole swarm,
(P, D) -> (P,), in one vectorized call. ``history`` records, per iteration, the best cost
and the best position.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from terramj.planning.chaos import ChaoticSequence
from terramj.util.names import unknown_name

__all__ = ["RULES", "SwarmResult", "minimize"]

RULES = ("pso", "pso_inertia", "apso", "capso")


@dataclasses.dataclass
class SwarmResult:
    x: np.ndarray  # best position (D,)
    cost: float  # its cost
    iterations: int  # iterations run
    evaluations: int  # cost evaluations (particles x (iterations + 1))
    history_cost: np.ndarray  # (iterations,) best cost after each iteration
    history_x: np.ndarray  # (iterations, D) best position after each iteration


def minimize(
    cost,
    lo,
    hi,
    rule="capso",
    n_particles=40,
    iterations=300,
    seed=0,
    init=None,
    alpha0=0.2,
    gamma=0.985,
    beta=0.5,
    chaos="sinusoidal",
    tol=None,
    patience=60,
) -> SwarmResult:
    """Minimize ``cost`` over the box [lo, hi] with the swarm rule ``rule``.

    init: optional (P, D) initial positions (else uniform in the box). Stops early when the
    best cost has improved by less than ``tol`` (relative) over ``patience`` iterations.
    """
    if rule not in RULES:
        raise ValueError(unknown_name("swarm rule", rule, RULES, "rules"))
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if lo.shape != hi.shape or np.any(hi <= lo):
        raise ValueError("bounds must satisfy lo < hi in every dimension")
    if int(n_particles) < 2 or int(iterations) < 1:
        raise ValueError("n_particles must be >= 2 and iterations >= 1")
    rng = np.random.default_rng(seed)
    span = hi - lo
    dim = lo.size
    x = (
        rng.uniform(lo, hi, (n_particles, dim))
        if init is None
        else np.clip(np.array(init, dtype=np.float64), lo, hi)
    )
    if x.shape != (n_particles, dim):
        raise ValueError(f"init must have shape ({n_particles}, {dim})")
    f = np.asarray(cost(x), dtype=np.float64)
    evaluations = n_particles
    p_best, p_cost = x.copy(), f.copy()
    k = int(np.argmin(f))
    g, g_cost = x[k].copy(), float(f[k])
    v = np.zeros_like(x)
    v_max = 0.2 * span
    sequence = ChaoticSequence(chaos, x0=rng.uniform(0.05, 0.95)) if rule == "capso" else None
    hist_cost, hist_x = [], []
    t = 0
    for t in range(1, iterations + 1):
        if rule in ("pso", "pso_inertia"):
            chi1 = rng.uniform(size=x.shape)
            chi2 = rng.uniform(size=x.shape)
            inertia = rng.uniform(size=(n_particles, 1)) if rule == "pso_inertia" else 1.0
            v = inertia * v + 2.0 * chi1 * (p_best - x) + 2.0 * chi2 * (g - x)
            v = np.clip(v, -v_max, v_max)
            x = x + v
        else:
            b = sequence.next() if rule == "capso" else beta
            alpha = alpha0 * gamma**t * span
            x = (1.0 - b) * x + b * g + alpha * rng.standard_normal(x.shape)
        x = np.clip(x, lo, hi)
        f = np.asarray(cost(x), dtype=np.float64)
        evaluations += n_particles
        better = f < p_cost
        p_best[better], p_cost[better] = x[better], f[better]
        k = int(np.argmin(f))
        if f[k] < g_cost:
            g, g_cost = x[k].copy(), float(f[k])
        hist_cost.append(g_cost)
        hist_x.append(g.copy())
        if tol is not None and t > patience:
            old = hist_cost[-patience - 1]
            if old - g_cost <= tol * abs(old):
                break
    return SwarmResult(g, g_cost, t, evaluations, np.array(hist_cost), np.array(hist_x))
