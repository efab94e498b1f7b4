"""The comparison's report: ``comparison.md`` (a table per condition) and a box plot of the
contour rms per controller (``box_CONDITION.png``), written with ``comparison.json``."""

from __future__ import annotations

import json
import pathlib
import textwrap

import numpy as np

from terramj.benchmark.compare import REFERENCE_TABLE3
from terramj.util.outdir import write_atomic

__all__ = ["markdown", "write_comparison"]


def _fmt(stat, spec=".3f"):
    if stat["mean"] is None:
        return "-"
    return f"{stat['mean']:{spec}} ± {stat['std']:{spec}}"


_COLUMNS = (  # (metric, header, format)
    ("rms_x_m", "rms X (m)", ".3f"),
    ("rms_y_m", "rms Y (m)", ".3f"),
    ("contour_rms_m", "contour rms (m)", ".3f"),
    ("contour_max_m", "contour max (m)", ".2f"),
    ("time_to_goal_s", "time to goal (s)", ".1f"),
    ("control_effort", "effort (N^2 m^2)", ".4f"),
)


def markdown(comparison) -> str:
    lines = []
    seeds = comparison["seeds"]
    for c, block in comparison["conditions"].items():
        table = block["controllers"]
        lines.append(f"### {c}: {block['description']}")
        lines.append("")
        reference = c == "reference"
        head = "| controller | at goal, no collision |"
        head += "".join(f" {h} |" for _, h, _ in _COLUMNS)
        head += " p contour vs eismc_rbf |"
        if reference:
            head += " reference rms X / Y (m) | reference time (s) |"
        lines.append(head)
        lines.append("|" + "---|" * (head.count("|") - 1))
        best = {}
        for key, _, _ in _COLUMNS:
            means = [s[key]["mean"] for s in table.values() if s[key]["mean"] is not None]
            best[key] = min(means) if means else None
        for name, s in table.items():
            cells = []
            for key, _, spec in _COLUMNS:
                text = _fmt(s[key], spec)
                if s[key]["mean"] is not None and s[key]["mean"] == best[key]:
                    text = f"**{text}**"
                cells.append(text)
            test = block["tests"].get(name, {}).get("contour_rms_m")
            p = "-" if not test or test["p_value"] is None else f"{test['p_value']:.3g}"
            row = f"| {name} | {s['collision_free']} of {s['runs']} |" + "".join(
                f" {x} |" for x in cells
            )
            row += f" {p} |"
            if reference:
                rx, ry, rt = REFERENCE_TABLE3.get(name, (None, None, None))
                row += f" {rx} / {ry} | {rt} |" if rx is not None else " - | - |"
            lines.append(row)
        lines.append("")
    lines.append(
        f"Means ± standard deviations over seeds {', '.join(map(str, seeds))} (the values "
        "there are); best mean in bold; p: paired two-sided Wilcoxon signed-rank test of "
        "eismc_rbf against the row's controller. Same scenario, soil, disturbance and seeds "
        "for every controller in a condition."
    )
    return "\n".join(lines)


def _box_plot(path, condition, block):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(block["controllers"])
    data = [
        [v for v in block["controllers"][n]["contour_rms_m"]["values"] if v is not None]
        for n in names
    ]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.boxplot([d if d else [np.nan] for d in data], tick_labels=names)
    ax.set_ylabel("contour rms (m)")
    ax.set_title(
        condition + "\n" + textwrap.shorten(block["description"], 90, placeholder="..."),
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_comparison(out_dir, comparison):
    out = pathlib.Path(out_dir)
    json_text = json.dumps(comparison, indent=2, allow_nan=False)
    md_text = markdown(comparison) + "\n"
    for c, block in comparison["conditions"].items():
        write_atomic(out / f"box_{c}.png", lambda p, c=c, b=block: _box_plot(p, c, b))
    write_atomic(out / "comparison.md", lambda p: p.write_text(md_text))
    write_atomic(out / "comparison.json", lambda p: p.write_text(json_text))
