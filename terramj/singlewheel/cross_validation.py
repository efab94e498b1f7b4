"""Leave-one-slip-angle-out cross-validation of the calibration (``terramj calibrate --cv``,
docs/model.md V4).

For each slip angle of the trials, the soil is calibrated (:func:`calibration.calibrate`,
the same free parameters, start, stages and seed) on the trials of every other angle and
then predicts the left-out angle's trials from their kinematics and loads alone; the
fold's errors are those of ``validate`` on them: mean |error| of the longitudinal and
lateral forces over the load and of the sinkage over the wheel radius, and the median
load the pressure law carries at the measured sinkage. A fold whose fit cannot tell some
parameters apart (a rank-deficient Jacobian, which ``calibrate`` refuses) is kept and names
them (``unidentified``). The folds are independent and run on the benchmark's executor (a
local process pool).
"""

from __future__ import annotations

import numpy as np

from terramj.physics import terramechanics as tm
from terramj.physics.soil import Soil
from terramj.singlewheel import trials as sw
from terramj.singlewheel.calibration import FREE_PARAMETERS, START, calibrate
from terramj.singlewheel.validation import ERROR_KEYS, FIGURE_HEAD, figure_cells, summary

__all__ = ["cross_validate", "held_out_errors", "FOLD_KEYS", "format_folds"]

#: The figures of each fold, as ``validate``'s summary names them.
FOLD_KEYS = (*ERROR_KEYS.values(), "load_carried_at_measured_sinkage", "load_carried_error_median")


def held_out_errors(soil: Soil, wheel: tm.Wheel, trials: sw.Trials) -> dict:
    """``validate``'s summary figures (:data:`FOLD_KEYS`) of ``soil`` on every row of
    ``trials``, and the rows without an equilibrium."""
    predicted = sw.predict(soil, wheel, trials)
    carried = sw.normal_load_at_sinkage(soil, wheel, trials)
    block = summary(predicted, trials, wheel, carried)["all"]
    return {k: block[k] for k in (*FOLD_KEYS, "rows", "rows_without_equilibrium")}


def _fold(trials, wheel, start, free, angle, fit) -> dict:
    held = trials.slip_angle_deg == angle
    result = calibrate(
        trials.subset(~held),
        wheel,
        start,
        free,
        name=f"without_{angle:g}_deg",
        identify=False,
        **fit,
    )
    return {
        "slip_angle_deg": float(angle),
        "values": result.values,
        "std": result.std,
        "unidentified": list(result.unidentified),
        "fit_mean_abs_error": result.mean_abs_error,
        "held_out": held_out_errors(result.soil, wheel, trials.subset(held)),
    }


def cross_validate(
    trials: sw.Trials,
    wheel: tm.Wheel,
    start: Soil = START,
    free=FREE_PARAMETERS,
    *,
    workers: int | None = None,
    progress=None,
    **fit,
) -> dict:
    """{"folds": [per left-out angle: its fitted values, their std, the fit's in-sample
    errors and the held-out errors], "mean": the folds' mean of each figure, "worst": the
    worst fold's (largest error, the carried-load median farthest from 1), "interior": the
    mean of the folds that leave out an angle between the data's smallest and largest, each
    an interpolation (None with fewer than three angles)}. ``fit``:
    :func:`calibration.calibrate`'s stage options (generations, max_evaluations, seed), the
    same for every fold. ValueError where the trials hold fewer than two slip angles."""
    from terramj.benchmark.executor import run_tasks

    angles = sorted(set(trials.slip_angle_deg.tolist()))
    if len(angles) < 2:
        raise ValueError("cross-validation leaves one slip angle out: the data need two or more")
    free = tuple(free)
    tasks = [(trials, wheel, start, free, a, fit) for a in angles]
    folds = run_tasks(_fold, tasks, workers, "processes", progress=progress)
    inner = [f for f in folds if angles[0] < f["slip_angle_deg"] < angles[-1]]
    mean, worst = {}, {}
    for key in FOLD_KEYS:
        values = _figures(folds, key)
        mean[key] = _mean(folds, key)
        if key == "load_carried_at_measured_sinkage":
            worst[key] = max(values, key=lambda v: abs(v - 1.0)) if values else None
        else:
            worst[key] = float(max(values)) if values else None
    interior = {key: _mean(inner, key) for key in FOLD_KEYS} if inner else None
    return {"free": list(free), "folds": folds, "mean": mean, "worst": worst, "interior": interior}


def _figures(folds, key) -> list:
    """The folds' held-out figure ``key``, where they have one."""
    return [f["held_out"][key] for f in folds if f["held_out"][key] is not None]


def _mean(folds, key):
    """The folds' mean of their held-out figure ``key`` (None where none has one)."""
    values = _figures(folds, key)
    return float(np.mean(values)) if values else None


def format_folds(document: dict) -> str:
    """The folds' held-out figures as a text table (what ``terramj calibrate --cv`` prints)."""
    head = f"{'left out':<10} {FIGURE_HEAD}"
    lines = [head, "-" * len(head)]

    def row(name, figures):
        lines.append(f"{name:<10} " + figure_cells(figures[k] for k in FOLD_KEYS))

    for fold in document["folds"]:
        row(f"{fold['slip_angle_deg']:g} deg", fold["held_out"])
    row("mean", document["mean"])
    row("worst", document["worst"])
    if document.get("interior"):
        row("interior", document["interior"])
    for fold in document["folds"]:
        if fold.get("unidentified"):
            lines.append(
                f"without {fold['slip_angle_deg']:g} deg the fit cannot tell apart: "
                + ", ".join(fold["unidentified"])
            )
    return "\n".join(lines)
