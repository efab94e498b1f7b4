"""Single-wheel soil-bin trials: read them, predict them with the wheel model, score the fit.

A trial (one CSV row of ``terramj/data/single_wheel/``) drives a wheel of known radius and
width through the soil at a carriage speed V along the travel direction, with the wheel
yawed by the slip angle beta from it and spun at a rim speed R omega; the rig sets the
normal load W and the wheel sinks freely. In the wheel frame (docs/model.md V2):

    V_x = V cos(beta),  V_y = V sin(beta),  R omega = rim speed,

which is what the compiled kernel (``terramechanics._contact``) takes, so every row,
90 degrees and a locked wheel included, maps onto the model without a slip definition of
our own. The predicted sinkage is the one at which the model carries the measured load
(``fz == W``); the predicted forces are fx (along the wheel's heading) and fy (along its
axle) at that sinkage.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numba
import numpy as np

from terramj.physics import stresses
from terramj.physics import terramechanics as tm
from terramj.physics.soil import Soil

__all__ = [
    "Trials",
    "load_trials",
    "predict",
    "normal_load_at_sinkage",
    "errors",
    "DATA_DIR",
    "CALIBRATION_CSV",
    "QUANTITIES",
    "RIG_WHEEL",
]

DATA_DIR = Path(__file__).resolve().parents[1] / "data" / "single_wheel"
CALIBRATION_CSV = DATA_DIR / "calibration.csv"
#: The calibration rig's smooth wheel: radius 0.058 m, width 0.05 m.
RIG_WHEEL = tm.Wheel(radius=0.058, width=0.05)
#: The predicted / measured quantities, with the CSV column of each.
QUANTITIES = {
    "longitudinal_force_N": "longitudinal_force_N",
    "lateral_force_N": "lateral_force_N",
    "sinkage_mm": "sinkage_mm",
}
REQUIRED_COLUMNS = (
    "slip_angle_deg",
    "carriage_speed_mm_s",
    "rim_speed_mm_s",
    "slip",
    "normal_load_N",
)


@dataclasses.dataclass(frozen=True)
class Trials:
    """Columns of a trial CSV as float arrays (NaN where a measured column is absent)."""

    slip_angle_deg: np.ndarray
    carriage_speed_mm_s: np.ndarray
    rim_speed_mm_s: np.ndarray
    slip: np.ndarray
    normal_load_N: np.ndarray
    measured: dict  # QUANTITIES key -> array (NaN where absent)
    group: np.ndarray  # index of the (slip angle, slip set point) condition

    def __len__(self) -> int:
        return self.slip.shape[0]

    def subset(self, mask) -> Trials:
        mask = np.asarray(mask)
        return Trials(
            self.slip_angle_deg[mask],
            self.carriage_speed_mm_s[mask],
            self.rim_speed_mm_s[mask],
            self.slip[mask],
            self.normal_load_N[mask],
            {k: v[mask] for k, v in self.measured.items()},
            self.group[mask],
        )


def load_trials(path=CALIBRATION_CSV) -> Trials:
    """Read a CSV in the calibration set's columns; ``ValueError`` names the file and a
    missing column, or the row and column of an empty or non-numeric cell (the measured
    forces and sinkage included: a trial is all its measurements)."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ValueError(f"cannot read data file {str(path)!r}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(
            f"data file {str(path)!r} is not a CSV text file ({type(exc).__name__}: {exc})"
        ) from None
    if not rows:
        raise ValueError(f"data file {str(path)!r} has no rows")
    missing = [c for c in (*REQUIRED_COLUMNS, *QUANTITIES.values()) if c not in rows[0]]
    if missing:
        raise ValueError(f"data file {str(path)!r} lacks the columns {', '.join(missing)}")

    def column(name, required):
        out = np.full(len(rows), np.nan)
        for i, row in enumerate(rows):
            text = (row.get(name) or "").strip()
            if not text:
                if required:
                    raise ValueError(f"{path.name} row {i + 2}: column {name} is empty")
                continue
            try:
                out[i] = float(text)
            except ValueError:
                raise ValueError(
                    f"{path.name} row {i + 2}: column {name} is not a number: {text!r}"
                ) from None
            if required and not math.isfinite(out[i]):
                raise ValueError(f"{path.name} row {i + 2}: column {name} must be finite")
        return out

    cols = {c: column(c, True) for c in REQUIRED_COLUMNS}
    if np.any(cols["normal_load_N"] <= 0):
        raise ValueError(f"{path.name}: normal_load_N must be > 0 in every row")
    if np.any(cols["carriage_speed_mm_s"] < 0) or np.any(cols["rim_speed_mm_s"] < 0):
        raise ValueError(f"{path.name}: carriage_speed_mm_s and rim_speed_mm_s must be >= 0")
    if np.any((cols["carriage_speed_mm_s"] == 0) & (cols["rim_speed_mm_s"] == 0)):
        raise ValueError(f"{path.name}: a row with neither carriage nor rim speed has no slip")
    if np.any(np.abs(cols["slip_angle_deg"]) > 90):
        raise ValueError(f"{path.name}: slip_angle_deg must be in [-90, 90]")
    measured = {q: column(col, True) for q, col in QUANTITIES.items()}  # every cell measured
    keys = [(a, round(s, 1)) for a, s in zip(cols["slip_angle_deg"], cols["slip"])]
    index = {k: i for i, k in enumerate(dict.fromkeys(keys))}
    group = np.array([index[k] for k in keys], dtype=np.int64)
    return Trials(measured=measured, group=group, **cols)


@numba.njit(cache=True, nogil=True)
def _load_balance(loads, u, vx, vy, p, R, b, x, w, h_max, clip, out):
    """Per trial: sinkage where fz == load (first crossing below h_max), fx and fy there.

    Scans fz(h) on a grid (fz may stop growing once the wheel is buried past its axle), then
    bisects the first bracket. Rows with no equilibrium below h_max get NaN, or with
    ``clip`` the forces at h_max (a continuous stand-in that lets a fit move out of it).
    """
    grid = 64
    for i in range(loads.shape[0]):
        W = loads[i]
        lo = 0.0
        hi = -1.0
        for g in range(1, grid + 1):
            h = h_max * g / grid
            fz = stresses._contact(h, u[i], vx[i], vy[i], p, R, b, x, w)[2]
            if fz >= W:
                hi = h
                break
            lo = h
        if hi < 0.0 and not clip:
            out[i, 0] = np.nan
            out[i, 1] = np.nan
            out[i, 2] = np.nan
            continue
        if hi < 0.0:
            h = h_max
        else:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if stresses._contact(mid, u[i], vx[i], vy[i], p, R, b, x, w)[2] >= W:
                    hi = mid
                else:
                    lo = mid
            h = 0.5 * (lo + hi)
        r = stresses._contact(h, u[i], vx[i], vy[i], p, R, b, x, w)
        out[i, 0] = r[0]
        out[i, 1] = r[1]
        out[i, 2] = h


def wheel_velocities(trials: Trials):
    """(u, vx, vy) of every trial in m/s: rim speed and the wheel-frame axle velocity (V2)."""
    beta = np.radians(trials.slip_angle_deg)
    V = trials.carriage_speed_mm_s * 1e-3
    vy = V * np.sin(beta)
    # the mirrored problem: forces are odd in V_y, the kernel takes V_y of either sign
    return trials.rim_speed_mm_s * 1e-3, np.abs(V * np.cos(beta)), vy


def predict(
    soil: Soil,
    wheel: tm.Wheel,
    trials: Trials,
    *,
    points: int = tm.DEFAULT_POINTS,
    max_sinkage_ratio: float = tm.MAX_SINKAGE_RATIO,
    clip: bool = False,
) -> dict:
    """Model predictions of every trial: QUANTITIES key -> array (NaN: no equilibrium).

    Uses only the trial's kinematics and load, never its measured outputs.
    """
    u, vx, vy = wheel_velocities(trials)
    out = np.empty((len(trials), 3))
    x, w = tm.gauss_legendre(points)
    _load_balance(
        np.ascontiguousarray(trials.normal_load_N),
        u,
        vx,
        vy,
        soil.params()[0],
        wheel.radius,
        wheel.width,
        x,
        w,
        max_sinkage_ratio * wheel.radius,
        clip,
        out,
    )
    return {
        "longitudinal_force_N": out[:, 0],
        "lateral_force_N": out[:, 1],
        "sinkage_mm": out[:, 2] * 1e3,
    }


@numba.njit(cache=True, nogil=True)
def _loads_at(h, u, vx, vy, p, R, b, x, w, out):
    for i in range(h.shape[0]):
        out[i] = stresses._contact(h[i], u[i], vx[i], vy[i], p, R, b, x, w)[2]


def normal_load_at_sinkage(
    soil: Soil, wheel: tm.Wheel, trials: Trials, sinkage_mm=None, *, points: int = tm.DEFAULT_POINTS
) -> np.ndarray:
    """The model's vertical force (N) on every trial's wheel sunk by ``sinkage_mm`` (default:
    the measured sinkage; NaN where there is none, or deeper than the model's
    ``MAX_SINKAGE_RATIO`` x R): the load its pressure law carries at that depth (docs/model.md
    V3), the same kernel and kinematics as :func:`predict`."""
    h = np.asarray(trials.measured["sinkage_mm"] if sinkage_mm is None else sinkage_mm, float)
    h = h * 1e-3
    u, vx, vy = wheel_velocities(trials)
    x, w = tm.gauss_legendre(points)
    out = np.full(len(trials), np.nan)
    inside = np.isfinite(h) & (h <= tm.MAX_SINKAGE_RATIO * wheel.radius)
    part = np.empty(int(inside.sum()))
    _loads_at(
        np.ascontiguousarray(h[inside]),
        np.ascontiguousarray(u[inside]),
        np.ascontiguousarray(vx[inside]),
        np.ascontiguousarray(vy[inside]),
        soil.params()[0],
        wheel.radius,
        wheel.width,
        x,
        w,
        part,
    )
    out[inside] = part
    return out


def errors(predicted: dict, trials: Trials, wheel: tm.Wheel) -> dict:
    """Absolute errors normalized as the goals state them: forces by the row's load, sinkage
    by the wheel radius. QUANTITIES key -> array (NaN where either side is missing)."""
    load = trials.normal_load_N
    return {
        "longitudinal_force_N": np.abs(
            predicted["longitudinal_force_N"] - trials.measured["longitudinal_force_N"]
        )
        / load,
        "lateral_force_N": np.abs(predicted["lateral_force_N"] - trials.measured["lateral_force_N"])
        / load,
        "sinkage_mm": np.abs(predicted["sinkage_mm"] - trials.measured["sinkage_mm"])
        / (wheel.radius * 1e3),
    }
