"""``terramj compare``: every controller on the same scenario, soil, disturbance and seeds.

Writes ``comparison.json`` ({"controllers": {name: {metric: {"mean", "std", "values"}}}}) and
``comparison.md``: our Table 3 next to the reference's printed numbers, with the maximum
error, time to goal, control effort and wall time.
"""

from __future__ import annotations

import json
import pathlib
import statistics

from terramj.control import CONTROLLERS
from terramj.experiment import ExperimentConfig, run_experiment
from terramj.outdir import write_atomic

#: The reference's Table 3 as printed (docs/model.md): rms X (m), rms Y (m), time (s).
REFERENCE_TABLE3 = {
    "eismc_rbf": (0.07, 0.09, 5.42),
    "type2_fuzzy": (0.13, 0.11, 5.16),
    "gwnn": (0.21, 0.18, 6.03),
    "kanayama": (None, None, None),
}
METRICS = (
    "rms_x_m",
    "rms_y_m",
    "contour_rms_m",
    "contour_max_m",
    "along_track_rms_m",
    "cross_track_rms_m",
    "max_error_m",
    "time_to_goal_s",
    "governor_delay_s",
    "control_effort",
    "min_clearance_m",
    "collisions",
    "retimes",
    "wall_time_s",
)


def _stats(values):
    values = [v for v in values if v is not None]
    if not values:
        return {"mean": None, "std": None, "values": []}
    return {
        "mean": statistics.fmean(values),
        "std": statistics.stdev(values) if len(values) > 1 else 0.0,
        "values": values,
    }


def run_comparison(seeds=(0, 1, 2, 3, 4), controllers=tuple(CONTROLLERS), progress=print, **config):
    runs = {}
    for name in controllers:
        runs[name] = []
        for seed in seeds:
            result = run_experiment(ExperimentConfig(controller=name, seed=seed, **config))
            runs[name].append(result.metrics)
            if progress:
                m = result.metrics
                progress(
                    f"{name:<12} seed {seed}: rms x {m['rms_x_m']:.3f} m, rms y "
                    f"{m['rms_y_m']:.3f} m, goal {m['reached_goal']}, "
                    f"collisions {m['collisions']}"
                )
    summary = {
        name: {key: _stats([r[key] for r in rs]) for key in METRICS} for name, rs in runs.items()
    }
    for name, rs in runs.items():
        summary[name]["goal_rate"] = sum(r["reached_goal"] for r in rs) / len(rs)
        summary[name]["n_final"] = _stats([r["estimates"]["n"]["final"] for r in rs])
    return {"seeds": list(seeds), "config": config, "controllers": summary, "runs": runs}


def _fmt(stat, spec=".3f"):
    if stat["mean"] is None:
        return "-"
    return f"{stat['mean']:{spec}} ± {stat['std']:{spec}}"


def markdown(comparison) -> str:
    lines = [
        "| controller | rms X (m) | rms Y (m) | reference rms X / Y (m) | max error (m) | "
        "time to goal (s) | reference time (s) | goal rate | collisions | control effort "
        "(N^2 m^2) | wall time (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in comparison["controllers"].items():
        rx, ry, rt = REFERENCE_TABLE3.get(name, (None, None, None))
        ref = f"{rx} / {ry}" if rx is not None else "-"
        lines.append(
            f"| {name} | {_fmt(s['rms_x_m'])} | {_fmt(s['rms_y_m'])} | {ref} | "
            f"{_fmt(s['max_error_m'], '.2f')} | {_fmt(s['time_to_goal_s'], '.1f')} | "
            f"{rt if rt is not None else '-'} | {s['goal_rate']:.0%} | "
            f"{_fmt(s['collisions'], '.1f')} | {_fmt(s['control_effort'], '.4f')} | "
            f"{_fmt(s['wall_time_s'], '.1f')} |"
        )
    seeds = ", ".join(str(s) for s in comparison["seeds"])
    lines.append("")
    lines.append(
        f"Means ± standard deviations over seeds {seeds}; same scenario, soil, "
        "disturbance and seeds for every controller."
    )
    return "\n".join(lines)


def write_comparison(out_dir, comparison):
    out = pathlib.Path(out_dir)
    json_text = json.dumps(comparison, indent=2, allow_nan=False)
    md_text = markdown(comparison) + "\n"
    write_atomic(out / "comparison.json", lambda p: p.write_text(json_text))
    write_atomic(out / "comparison.md", lambda p: p.write_text(md_text))
