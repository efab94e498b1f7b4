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

    @property
    def by_angle(self) -> dict:
        """{parameter: {angle: value}} of the parameters fitted by slip angle (``name@angle``
        in ``values``); empty for a fit without them."""
        out = {}
        for f, v in self.values.items():
            if "@" in f:
                out.setdefault(_parameter(f), {})[f.partition("@")[2]] = v
        return out

    def as_dict(self) -> dict:
        fields = {f: getattr(self.soil, f) for f in PARAM_FIELDS}
        out = {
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
        by_angle = self.by_angle
        if by_angle:
            out["by_angle"] = by_angle
        return out


def _parameter(name: str) -> str:
    """The soil parameter of a fitted coordinate: ``n1`` of ``n1@30`` (``by_angle``)."""
    return name.partition("@")[0]


def _encode(soil: Soil, free):
    return np.array(
        [
            math.log(getattr(soil, _parameter(f)))
            if _parameter(f) in LOG_PARAMETERS
            else float(getattr(soil, _parameter(f)) or 0.0)
            for f in free
        ]
    )


def _decode(x, free, start: Soil) -> Soil:
    changes = {f: (math.exp(v) if f in LOG_PARAMETERS else float(v)) for f, v in zip(free, x)}
    return start.replace(**changes)


def _soils(x, names, start: Soil, groups) -> list:
    """One soil per row group, [(rows, soil)], from the fitted coordinates ``x``: the shared
    parameters (plain names) and each group's own (``name@label``, ``groups`` as
    [(label, rows)]; one group without a label when nothing is fitted by angle)."""
    shared = [(n, v) for n, v in zip(names, x) if "@" not in n]
    out = []
    for label, rows in groups:
        own = [(_parameter(n), v) for n, v in zip(names, x) if label and n.endswith("@" + label)]
        pairs = shared + own
        out.append((rows, _decode([v for _, v in pairs], [n for n, _ in pairs], start)))
    return out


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
    free = [_parameter(f) for f in free]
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
        log = _parameter(f) in LOG_PARAMETERS
        value = math.exp(v) if log else float(v)
        values[f] = value
        std[f] = value * s if log else float(s)  # d exp(v) = exp(v) dv
    return values, std


def _by_groups(soils, trials, compute) -> dict | np.ndarray:
    """``compute(soil, rows)`` of every group's soil on its rows, put back in the rows'
    order (a dict of arrays, or an array); one group of every row is a single call."""
    if len(soils) == 1:
        return compute(soils[0][1], trials)
    parts = [(rows, compute(soil, trials.subset(rows))) for rows, soil in soils]
    if isinstance(parts[0][1], dict):
        out = {q: np.full(len(trials), np.nan) for q in parts[0][1]}
        for rows, part in parts:
            for q, v in part.items():
                out[q][rows] = v
        return out
    out = np.full(len(trials), np.nan)
    for rows, part in parts:
        out[rows] = part
    return out


def _residuals(trials, wheel, start, free, box, weighted, groups):
    """V1's weighted residuals as a function of the fitted coordinates z in [0, 1]: each
    measurement's over its repeatability, then each row's load residual (the log of the load
    carried at its measured sinkage over the load, over LOAD_SCALE; rows sunk deeper than
    the model's range have none). ``groups``: see :func:`_soils`."""
    (lo, span), (measured, scale, use) = box, weighted
    keys = list(sw.QUANTITIES)
    load = trials.normal_load_N
    sunk = trials.measured["sinkage_mm"] * 1e-3
    carries = np.isfinite(sunk) & (sunk <= tm.MAX_SINKAGE_RATIO * wheel.radius)

    def residuals(z):
        soils = _soils(lo + z * span, free, start, groups)
        # a row whose load the model cannot carry below the search depth is scored at that
        # depth (a continuous stand-in), so that the fit can move out of it
        p = _by_groups(
            soils,
            trials,
            lambda soil, rows: sw.predict(
                soil, wheel, rows, clip=True, max_sinkage_ratio=tm.MAX_SINKAGE_RATIO
            ),
        )
        pred = np.concatenate([p[q] for q in keys])
        carried = _by_groups(
            soils, trials, lambda soil, rows: sw.normal_load_at_sinkage(soil, wheel, rows)
        )[carries]
        ratio = np.maximum(carried, 1e-3 * load[carries]) / load[carries]
        return np.concatenate([((pred - measured) / scale)[use], np.log(ratio) / LOAD_SCALE])

    return residuals


def _angle_groups(trials, free, by_angle):
    """(coordinate names, row groups) of a fit whose ``by_angle`` parameters take a value of
    their own at each slip angle of ``trials`` (``name@angle``, the angle in degrees as
    printed by ``%g``); ValueError naming a parameter that is not free."""
    by_angle = tuple(dict.fromkeys(by_angle))
    outside = [f for f in by_angle if f not in free]
    if outside:
        raise ValueError(f"by_angle {outside} must be free parameters; free: {', '.join(free)}")
    if not by_angle:
        return tuple(free), [("", np.ones(len(trials), dtype=bool))]
    angles = np.unique(trials.slip_angle_deg)
    labels = [f"{a:g}" for a in angles]
    names = tuple(f for f in free if f not in by_angle) + tuple(
        f"{f}@{label}" for f in by_angle for label in labels
    )
    return names, [(label, trials.slip_angle_deg == a) for label, a in zip(labels, angles)]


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
    by_angle=(),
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
    ``by_angle``: free parameters that take a value of their own at each slip angle of the
    trials (the others shared; a diagnostic of which term the angle asks to change, as the
    calibration set's authors re-tuned theirs per angle): the result's ``free``, ``values``
    and ``std`` name them ``name@angle``, ``by_angle`` maps each to its values by angle, and
    ``soil`` holds the first angle's.
    """
    if int(generations) != generations or generations < 0:
        raise ValueError(f"generations must be an integer >= 0, got {generations!r}")
    free = tuple(free)
    start = _start(start, free)
    free, groups = _angle_groups(trials, free, by_angle)
    keys = list(sw.QUANTITIES)
    weighted = _weighted_measurements(trials, keys, free)
    lo, hi = _search_box(free)
    span = hi - lo
    # the fit runs in z = (x - lo)/span, every parameter on [0, 1]
    z0 = np.clip((_encode(start, free) - lo) / span, 0.0, 1.0)
    residuals = _residuals(trials, wheel, start, free, (lo, span), weighted, groups)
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
    soils = _soils(x_fit, free, dataclasses.replace(start, name=name), groups)
    soil = soils[0][1]
    values, std = _values_and_std(fit, free, x_fit, span)
    p = _by_groups(soils, trials, lambda s, rows: sw.predict(s, wheel, rows))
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
