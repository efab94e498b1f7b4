"""Fit a soil's free parameters to single-wheel trials (``terramj calibrate``).

The fit is a weighted nonlinear least-squares problem (``scipy.optimize.least_squares``,
trust-region reflective, within physical bounds) over every row and all three measured
quantities: longitudinal force, lateral force and sinkage. Each residual is the model minus
the measurement over the row's *repeatability*: the standard deviation, for that quantity,
of the repeated trials of the same condition (slip angle, slip set point), floored at the
median of those standard deviations so that a condition whose two or three repeats happen
to agree does not dominate (docs/model.md V1). The model predicts each row from its
kinematics and measured load only (:func:`terramj.singlewheel.trials.predict`). A fourth
residual per row fits the pressure law to the sinkage directly: the log of the vertical
force the model carries at the row's measured sinkage over its load, over
:data:`LOAD_SCALE` (V3 as a residual: a fit that reaches the right sinkage with a pressure law
that does not carry the load there pays for it).

Parameter uncertainty is the usual linearized estimate: the covariance
s^2 (J^T J)^-1 at the optimum, with s^2 the residual variance per degree of freedom.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import optimize

from terramj.physics import terramechanics as tm
from terramj.physics.soil import PARAM_FIELDS, Soil
from terramj.singlewheel import trials as sw

__all__ = ["FREE_PARAMETERS", "BOUNDS", "START", "repeatability", "calibrate", "Calibration"]

#: The parameters ``calibrate`` fits by default; the others stay at the start soil's values
#: (for the calibration set: phi from the soil's measured angle of repose, the unit weight
#: from its bulk density, kc = 0 as in the source's p = k z^n).
FREE_PARAMETERS = (
    "kphi",
    "n",
    "n1",
    "n2",
    "c",
    "K",
    "a0",
    "a1",
    "a1_brake",
    "rebound",
    "rft_scale",
    "inclination",
)
#: Physical bounds of every fittable parameter (SI units, docs/model.md W1-W16).
BOUNDS = {
    "kc": (0.0, 1e7),
    "kphi": (1e4, 1e10),
    "n": (0.3, 3.0),
    "n1": (0.0, 2.0),
    "n2": (0.0, 2.0),
    "c": (0.0, 2e4),
    "phi": (math.radians(10), math.radians(50)),
    "K": (1e-3, 0.2),
    "K_lat": (1e-3, 0.2),
    "a0": (0.0, 0.95),
    "a1": (0.0, 1.0),
    "a1_brake": (0.0, 1.0),
    "rebound": (0.0, 1.0),
    "unit_weight": (0.0, 3e4),
    "phi_rim": (math.radians(3), math.radians(45)),
    "rft_scale": (0.0, 200.0),
    "inclination": (0.0, 4.0),
}
#: Relative finite-difference step of the Jacobian. The residuals are piecewise smooth only
#: (a locked wheel's shear changes sign inside the contact, between quadrature points; near
#: the deepest sinkage the load balance can lose its root), so the step is wide enough to
#: see the trend rather than the steps.
DIFF_STEP = 0.02
#: The scale of the load residual (V1): ln(F_z(z_measured) / W) / LOAD_SCALE, the pressure
#: law's log error in carrying the row's load at its measured sinkage. 0.1 is the sinkage's
#: repeatability (0.012 R, 0.7 mm) carried through the pressure law at a typical depth
#: (F_z grows about as z^(n + 1/2): 2.4 x 0.7 mm / 20 mm = 0.08).
LOAD_SCALE = 0.1
#: Parameters fitted on a log scale (they span decades).
LOG_PARAMETERS = ("kc", "kphi")
#: The first start of the fit: the calibration set's source's own hand-tuned values for its
#: smooth wheel (k = 8000 kN/m^(n+2) with no kc term, n0 = 1.46, n1 = 0.01, n2 = 0.55,
#: c = 1 kPa, K = 0.021 m), the soil's measured friction angle (29 deg) and unit weight
#: (1330 kg/m^3 x g), and for our other terms a0 = 0.4, a1 = a1_brake = 0.3, no rebound,
#: isotropic shear (W10: the fit with W11's separate lateral modulus was no better, see the
#: README), the side face of W15 at zeta = 40 (the generic coefficients' scale over a
#: granular medium's unit weight is of that order in Li et al.'s tests) and W16's
#: inclination exponent at Meyerhof's q = 2. phi, the unit
#: weight, kc = 0 and the rim's friction angle are not fitted: the rim's is 2/3 of phi, the
#: interface angle of a smooth surface on sand (fitted, it was not identified by these
#: trials and went to its bound, docs/validation.md).
START = Soil(
    kc=0.0,
    kphi=8.0e6,
    n=1.46,
    c=1000.0,
    phi=math.radians(29.0),
    K=0.021,
    n1=0.01,
    n2=0.55,
    a1_brake=0.3,
    unit_weight=1330.0 * 9.80665,
    phi_rim=2.0 / 3.0 * math.radians(29.0),
    rft_scale=40.0,
    inclination=2.0,
    name="cmu_sand_start",
)


def repeatability(trials: sw.Trials) -> dict:
    """Per-row standard deviation of each quantity over the repeats of its condition.

    QUANTITIES key -> array; a condition's spread is floored at the median spread of all
    conditions (with one repeat only, the median is used).
    """
    out = {}
    for q, values in trials.measured.items():
        spread = np.full(trials.group.max() + 1, np.nan)
        for g in range(spread.size):
            v = values[(trials.group == g) & np.isfinite(values)]
            if v.size >= 2:
                spread[g] = np.std(v, ddof=1)
        floor = np.nanmedian(spread) if np.isfinite(spread).any() else 1.0
        spread = np.where(np.isfinite(spread), np.maximum(spread, floor), floor)
        out[q] = spread[trials.group]
    return out


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate`."""

    soil: Soil
    free: tuple
    values: dict  # fitted value of each free parameter
    std: dict  # its linearized standard deviation (NaN if not identifiable)
    mean_abs_error: dict  # QUANTITIES key -> mean |error| (forces / load, sinkage / R)
    residuals: dict  # QUANTITIES key -> per-row model minus measurement (N, mm)
    rows_without_equilibrium: int
    cost: float
    evaluations: int
    message: str
    unidentified: tuple = ()  # parameters the fit's Jacobian cannot tell apart (identify=False)

    def as_dict(self) -> dict:
        fields = {f: getattr(self.soil, f) for f in PARAM_FIELDS}
        return {
            "soil": fields,
            "free": list(self.free),
            "values": self.values,
            "std": self.std,
            "mean_abs_error": self.mean_abs_error,
            "residuals": {
                q: [None if not math.isfinite(v) else float(v) for v in r]
                for q, r in self.residuals.items()
            },
            "rows_without_equilibrium": self.rows_without_equilibrium,
            "cost": self.cost,
            "evaluations": self.evaluations,
            "message": self.message,
            "unidentified": list(self.unidentified),
        }


def _encode(soil: Soil, free):
    return np.array(
        [
            math.log(getattr(soil, f)) if f in LOG_PARAMETERS else float(getattr(soil, f) or 0.0)
            for f in free
        ]
    )


def _decode(x, free, start: Soil) -> Soil:
    changes = {f: (math.exp(v) if f in LOG_PARAMETERS else float(v)) for f, v in zip(free, x)}
    return start.replace(**changes)


def _start(start: Soil, free) -> Soil:
    """The start soil with a value for every free parameter (checked by name)."""
    unknown = [f for f in free if f not in BOUNDS]
    if unknown:
        raise ValueError(f"cannot fit {unknown}; fittable parameters: {', '.join(BOUNDS)}")
    if start.a1_brake is None and "a1_brake" in free:
        start = start.replace(a1_brake=start.a1)
    if start.phi_rim is None and "phi_rim" in free:
        start = start.replace(phi_rim=start.phi)
    return start


def _weighted_measurements(trials, keys, free):
    """(measured, scale, use): every measurement of ``keys`` in one vector, each residual's
    scale (its condition's repeatability) and the finite ones; ValueError where they are
    not more than the free parameters."""
    sigma = repeatability(trials)
    measured = np.concatenate([trials.measured[q] for q in keys])
    scale = np.concatenate([sigma[q] for q in keys])
    use = np.isfinite(measured)
    if int(use.sum()) <= len(free):
        raise ValueError(
            f"{int(use.sum())} measurements cannot identify {len(free)} free parameters "
            f"({', '.join(free)}): the data set is too small"
        )
    return measured, scale, use


def _search_box(free) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of the fitted coordinates: each parameter's BOUNDS, log-scaled for those of
    LOG_PARAMETERS (a lower bound of 0 as log = -50)."""
    lo = np.array(
        [
            math.log(BOUNDS[f][0])
            if f in LOG_PARAMETERS and BOUNDS[f][0] > 0
            else (-50.0 if f in LOG_PARAMETERS else BOUNDS[f][0])
            for f in free
        ]
    )
    hi = np.array([math.log(BOUNDS[f][1]) if f in LOG_PARAMETERS else BOUNDS[f][1] for f in free])
    return lo, hi


def _global_stage(residuals, z0, generations: int, seed: int) -> tuple[np.ndarray, int]:
    """Differential evolution on the weighted sum of squares in the unit cube, the start in
    its first population (seeded): the basin's point and the evaluations it took."""
    popsize, n = 10, len(z0)
    rng = np.random.default_rng(seed)
    init = rng.uniform(0.0, 1.0, (popsize * n, n))
    init[0] = z0
    best = optimize.differential_evolution(
        lambda z: 0.5 * float(np.sum(residuals(z) ** 2)),
        [(0.0, 1.0)] * n,
        seed=seed,
        init=init,
        maxiter=generations,
        tol=1e-10,
        polish=False,
    )
    return best.x, int(best.nfev)


def _unidentified(jac, free, rtol: float = 1e-8) -> list[str]:
    """The parameters the data cannot identify: the largest components of the Jacobian's
    null space (its right singular vectors whose singular value is below ``rtol`` x the
    largest), in the order of ``free``."""
    _, sv, vt = np.linalg.svd(np.asarray(jac, dtype=np.float64), full_matrices=True)
    sv = np.concatenate([sv, np.zeros(vt.shape[0] - sv.size)])
    null = vt[sv <= rtol * max(float(sv.max()), 1e-300)]
    if not len(null):
        return []
    weight = np.sqrt(np.sum(null**2, axis=0))  # how much of each parameter lies in it
    return [f for f, w in zip(free, weight) if w > 0.3]


def _values_and_std(fit, free, x_fit, span) -> tuple[dict, dict]:
    """The fitted parameters and their linearized standard deviations (the covariance in
    the fitted coordinates, s^2 (J^T J)^+, mapped to the parameters)."""
    dof = max(fit.fun.size - len(free), 1)
    s2 = float(fit.fun @ fit.fun) / dof
    try:
        cov = s2 * np.linalg.pinv(fit.jac.T @ fit.jac)
        std_x = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * span
    except np.linalg.LinAlgError:
        std_x = np.full(len(free), np.nan)
    values, std = {}, {}
    for f, v, s in zip(free, x_fit, std_x):
        value = math.exp(v) if f in LOG_PARAMETERS else float(v)
        values[f] = value
        std[f] = value * s if f in LOG_PARAMETERS else float(s)  # d exp(v) = exp(v) dv
    return values, std


def _residuals(trials, wheel, start, free, box, weighted):
    """V1's weighted residuals as a function of the fitted coordinates z in [0, 1]: each
    measurement's over its repeatability, then each row's load residual (the log of the load
    carried at its measured sinkage over the load, over LOAD_SCALE; rows sunk deeper than
    the model's range have none)."""
    (lo, span), (measured, scale, use) = box, weighted
    keys = list(sw.QUANTITIES)
    load = trials.normal_load_N
    sunk = trials.measured["sinkage_mm"] * 1e-3
    carries = np.isfinite(sunk) & (sunk <= tm.MAX_SINKAGE_RATIO * wheel.radius)

    def residuals(z):
        soil = _decode(lo + z * span, free, start)
        # a row whose load the model cannot carry below the search depth is scored at that
        # depth (a continuous stand-in), so that the fit can move out of it
        p = sw.predict(soil, wheel, trials, clip=True, max_sinkage_ratio=tm.MAX_SINKAGE_RATIO)
        pred = np.concatenate([p[q] for q in keys])
        carried = sw.normal_load_at_sinkage(soil, wheel, trials)[carries]
        ratio = np.maximum(carried, 1e-3 * load[carries]) / load[carries]
        return np.concatenate([((pred - measured) / scale)[use], np.log(ratio) / LOAD_SCALE])

    return residuals


def calibrate(
    trials: sw.Trials,
    wheel: tm.Wheel,
    start: Soil = START,
    free=FREE_PARAMETERS,
    *,
    generations: int = 100,
    max_evaluations: int = 500,
    seed: int = 0,
    name: str = "calibrated",
    identify: bool = True,
) -> Calibration:
    """Fit ``free`` parameters of ``start`` to ``trials`` (weighted least squares, V1).

    The residuals are only piecewise smooth (a locked wheel's shear changes sign between
    quadrature points; near its deepest sinkage the load balance can lose its root), and the
    fit has several minima: a global stage (scipy's differential evolution on the same
    weighted sum of squares, seeded, ``generations`` generations, the start soil in its first
    population; 0 skips it) finds the basin, and ``least_squares`` (trust-region reflective,
    at most ``max_evaluations`` evaluations) refines it and gives the Jacobian for the
    uncertainty. ``identify``: refuse (ValueError) a fit whose Jacobian is rank-deficient;
    False returns it with those parameters in ``unidentified`` (their std meaningless).
    """
    if int(generations) != generations or generations < 0:
        raise ValueError(f"generations must be an integer >= 0, got {generations!r}")
    free = tuple(free)
    start = _start(start, free)
    keys = list(sw.QUANTITIES)
    measured, scale, use = _weighted_measurements(trials, keys, free)
    lo, hi = _search_box(free)
    span = hi - lo
    # the fit runs in z = (x - lo)/span, every parameter on [0, 1]
    z0 = np.clip((_encode(start, free) - lo) / span, 0.0, 1.0)
    residuals = _residuals(trials, wheel, start, free, (lo, span), (measured, scale, use))
    evaluations = 0
    if generations > 0:
        z0, evaluations = _global_stage(residuals, z0, int(generations), seed)
    fit = optimize.least_squares(
        residuals,
        z0,
        bounds=(0.0, 1.0),
        method="trf",
        x_scale=1.0,
        diff_step=DIFF_STEP,
        max_nfev=max_evaluations,
    )
    evaluations += int(fit.nfev)
    blind = _unidentified(fit.jac, free)
    if blind and identify:
        raise ValueError(
            f"the data cannot identify {', '.join(blind)}: the fit's Jacobian is rank-deficient "
            "in them (a set too narrow in slip, slip angle or load); fix them or add trials"
        )
    x_fit = lo + fit.x * span
    soil = dataclasses.replace(_decode(x_fit, free, start), name=name)
    values, std = _values_and_std(fit, free, x_fit, span)
    p = sw.predict(soil, wheel, trials)
    err = sw.errors(p, trials, wheel)
    return Calibration(
        soil=soil,
        free=free,
        values=values,
        std=std,
        mean_abs_error={q: float(np.nanmean(e)) for q, e in err.items()},
        residuals={q: p[q] - trials.measured[q] for q in keys},
        rows_without_equilibrium=int(np.isnan(p["sinkage_mm"]).sum()),
        cost=float(fit.cost),
        evaluations=int(evaluations),
        message=str(fit.message),
        unidentified=tuple(blind),
    )
