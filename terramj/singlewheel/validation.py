"""``terramj validate``: predict every row of a single-wheel CSV with a fixed soil; never fits.

Writes ``validation.json`` (rows in input order, each with its predicted and measured
longitudinal force, lateral force and sinkage, ``null`` where the model has no equilibrium
or the CSV has no value, and the model's vertical force at the measured sinkage
(``normal_load_at_measured_sinkage_N``: what its pressure law carries there); a summary of
mean absolute errors, forces over the row's load and sinkage over the wheel radius, and the
medians of the load carried at the measured sinkage over the load, by slip angle and over
all rows), one figure per quantity (measured points and model lines against slip, a colour
per slip angle) and one of every quantity at every slip angle
(``validation_by_slip_angle.png``: the repeats' mean and spread, every trial, the model).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from terramj.physics import terramechanics as tm
from terramj.physics.soil import Soil
from terramj.singlewheel import trials as sw
from terramj.util.outdir import write_atomic

__all__ = ["validate", "summary", "write_validation", "LABELS", "figure_cells", "FIGURE_HEAD"]

LABELS = {
    "longitudinal_force_N": ("longitudinal force", "N"),
    "lateral_force_N": ("lateral force", "N"),
    "sinkage_mm": ("sinkage", "mm"),
}
#: Keys of the summary's error figures (normalized as the goals state them).
ERROR_KEYS = {
    "longitudinal_force_N": "longitudinal_mae_over_load",
    "lateral_force_N": "lateral_mae_over_load",
    "sinkage_mm": "sinkage_mae_over_radius",
}


def _float_or_none(v):
    return None if not np.isfinite(v) else float(v)


def summary(predicted: dict, trials: sw.Trials, wheel: tm.Wheel, carried=None) -> dict:
    """Mean absolute errors by slip angle ("all" for every row); NaN rows are counted apart.
    With ``carried`` (the model's vertical force at each row's measured sinkage, N), each
    block also has the median of carried / load (``load_carried_at_measured_sinkage``) and
    of |carried / load - 1| (``load_carried_error_median``)."""
    err = sw.errors(predicted, trials, wheel)
    missing = np.isnan(predicted["sinkage_mm"])
    ratio = None if carried is None else np.asarray(carried) / trials.normal_load_N

    def block(mask):
        out = {"rows": int(mask.sum()), "rows_without_equilibrium": int((mask & missing).sum())}
        for q, key in ERROR_KEYS.items():
            e = err[q][mask]
            out[key] = _float_or_none(np.nanmean(e)) if np.isfinite(e).any() else None
        if ratio is not None:
            r = ratio[mask]
            there = np.isfinite(r).any()
            out["load_carried_at_measured_sinkage"] = (
                _float_or_none(np.nanmedian(r)) if there else None
            )
            # the goal's figure: the median of |carried / load - 1|
            out["load_carried_error_median"] = (
                _float_or_none(np.nanmedian(np.abs(r - 1.0))) if there else None
            )
        return out

    by_angle = {}
    for angle in sorted(set(trials.slip_angle_deg.tolist())):
        by_angle[f"{angle:g}"] = block(trials.slip_angle_deg == angle)
    return {
        "all": block(np.ones(len(trials), bool)),
        "driving": block(trials.slip >= 0),
        "by_slip_angle_deg": by_angle,
    }


def validate(trials: sw.Trials, soil: Soil, wheel: tm.Wheel) -> dict:
    """The validation.json document for ``trials`` predicted with ``soil`` on ``wheel``."""
    predicted = sw.predict(soil, wheel, trials)
    carried = sw.normal_load_at_sinkage(soil, wheel, trials)  # at the measured sinkage
    rows = []
    for i in range(len(trials)):
        rows.append(
            {
                "slip_angle_deg": float(trials.slip_angle_deg[i]),
                "slip": float(trials.slip[i]),
                "normal_load_N": float(trials.normal_load_N[i]),
                "predicted": {
                    **{q: _float_or_none(predicted[q][i]) for q in sw.QUANTITIES},
                    "normal_load_at_measured_sinkage_N": _float_or_none(carried[i]),
                },
                "measured": {q: _float_or_none(trials.measured[q][i]) for q in sw.QUANTITIES},
            }
        )
    return {
        "soil": soil.name or "custom",
        "model": soil.model,
        "wheel": {"radius_m": wheel.radius, "width_m": wheel.width},
        "rows": rows,
        "summary": summary(predicted, trials, wheel, carried),
    }


def model_lines(soil: Soil, wheel: tm.Wheel, trials: sw.Trials, points: int = 40) -> dict:
    """Model curves against slip for each slip angle of ``trials`` (its mean carriage speed
    and load): angle -> (slip grid, {quantity: values})."""
    lines = {}
    slips = np.linspace(-1.0, 0.9, points)
    for angle in sorted(set(trials.slip_angle_deg.tolist())):
        m = trials.slip_angle_deg == angle
        V = float(np.mean(trials.carriage_speed_mm_s[m]))
        rim = np.where(slips < 0, V * (1 + slips), V / (1 - slips))  # the source's slip
        grid = sw.Trials(
            np.full(points, angle),
            np.full(points, V),
            rim,
            slips,
            np.full(points, float(np.mean(trials.normal_load_N[m]))),
            {q: np.full(points, np.nan) for q in sw.QUANTITIES},
            np.zeros(points, dtype=np.int64),
        )
        lines[angle] = (slips, sw.predict(soil, wheel, grid))
    return lines


def write_validation(
    out: Path, document: dict, soil: Soil, wheel: tm.Wheel, trials: sw.Trials
) -> list:
    """Write validation.json and the three figures into ``out``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    written = []
    lines = model_lines(soil, wheel, trials)
    colours = plt.get_cmap("viridis")
    angles = sorted(lines)
    for q, (label, unit) in LABELS.items():
        fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
        for k, angle in enumerate(angles):
            colour = colours(k / max(len(angles) - 1, 1))
            m = trials.slip_angle_deg == angle
            ax.plot(trials.slip[m], trials.measured[q][m], "o", ms=4, color=colour, alpha=0.8)
            slips, pred = lines[angle]
            ax.plot(slips, pred[q], "-", color=colour, label=f"{angle:g} deg")
        ax.set_xlabel("slip (along the travel)")
        ax.set_ylabel(f"{label} ({unit})")
        ax.set_title(f"{label}: measured (points), {document['soil']} (lines)")
        ax.grid(alpha=0.3)
        ax.legend(title="slip angle", fontsize=8)
        fig.tight_layout()
        path = out / f"validation_{q.rsplit('_', 1)[0]}.png"
        write_atomic(path, lambda p: fig.savefig(p, format="png"))
        plt.close(fig)
        written.append(path)
    path = out / "validation_by_slip_angle.png"
    write_atomic(path, lambda p: _by_slip_angle(p, document, trials, lines))
    written.append(path)
    path = out / "validation.json"
    write_atomic(path, lambda p: p.write_text(json.dumps(document, indent=1, allow_nan=False)))
    written.append(path)
    return written


def _repeats(trials: sw.Trials, mask, q):
    """(slip, mean, std) of each condition's repeats among ``mask`` (std 0 for one)."""
    out = []
    for g in sorted(set(trials.group[mask].tolist())):
        m = mask & (trials.group == g)
        v = trials.measured[q][m]
        v = v[np.isfinite(v)]
        if v.size:
            spread = float(np.std(v, ddof=1)) if v.size > 1 else 0.0
            out.append((float(np.mean(trials.slip[m])), float(np.mean(v)), spread))
    return np.array(out).reshape(-1, 3)


def _by_slip_angle(path, document, trials: sw.Trials, lines) -> None:
    """Quantities (rows) x slip angles (columns): the repeats' mean and standard deviation
    of each condition (error bars), every trial (small points), the model (line)."""
    import matplotlib.pyplot as plt

    angles = sorted(lines)
    fig, axes = plt.subplots(
        len(LABELS), len(angles), figsize=(3.0 * len(angles), 7.5), dpi=110, squeeze=False
    )
    for col, angle in enumerate(angles):
        m = trials.slip_angle_deg == angle
        slips, pred = lines[angle]
        for row, (q, (label, unit)) in enumerate(LABELS.items()):
            ax = axes[row, col]
            ax.plot(trials.slip[m], trials.measured[q][m], ".", ms=3, color="0.6")
            rep = _repeats(trials, m, q)
            ax.errorbar(
                rep[:, 0],
                rep[:, 1],
                yerr=rep[:, 2],
                fmt="o",
                ms=4,
                capsize=2,
                color="tab:blue",
                label="measured (repeats)",
            )
            ax.plot(slips, pred[q], "-", color="tab:red", label=document["soil"])
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"slip angle {angle:g} deg", fontsize=9)
            if col == 0:
                ax.set_ylabel(f"{label} ({unit})", fontsize=8)
            if row == len(LABELS) - 1:
                ax.set_xlabel("slip (along the travel)", fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)


#: The heads of the error figures' columns in the text tables.
FIGURE_HEAD = " ".join(f"{h:>8}" for h in ("|dFx|/W", "|dFy|/W", "|dz|/R", "Fz(z)/W", "|Fz/W-1|"))


def figure_cells(values) -> str:
    """Error figures as the text tables print them: 8 wide, 3 decimals, "-" for none."""
    return " ".join(
        f"{v:8.3f}" if v is not None and math.isfinite(v) else f"{'-':>8}" for v in values
    )


def format_summary(summary_doc: dict) -> str:
    """The summary as a text table (the README shows it)."""
    head = f"{'slip angle':<12} {'rows':>5} {'no eq.':>6} {FIGURE_HEAD}"
    lines = [head, "-" * len(head)]

    def row(name, b):
        vals = [b[k] for k in ERROR_KEYS.values()]
        vals += [b.get("load_carried_at_measured_sinkage"), b.get("load_carried_error_median")]
        text = figure_cells(vals)
        lines.append(f"{name:<12} {b['rows']:>5} {b['rows_without_equilibrium']:>6} {text}")

    for angle, b in summary_doc["by_slip_angle_deg"].items():
        row(f"{angle} deg", b)
    row("driving", summary_doc["driving"])
    row("all", summary_doc["all"])
    return "\n".join(lines)
