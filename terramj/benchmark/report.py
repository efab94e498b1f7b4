"""The comparison's report: ``comparison.md`` (a table per condition, its controllers
ranked), a box plot of the contour rms per controller (``box_CONDITION.png``) and one
figure of controllers x conditions (``overview.png``), written with ``comparison.json``."""

from __future__ import annotations

import json
import pathlib
import textwrap

import numpy as np

from terramj.benchmark.compare import BASELINE, REFERENCE_TABLE3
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


def _failures(entry) -> str:
    counts = entry.get("failures", {})
    text = ", ".join(f"{cause} {k}" for cause, k in counts.items() if k)
    return text or "-"


def _effect(test) -> str:
    """The Hodges-Lehmann shift [interval] of the contour rms in mm, bold where the interval
    excludes zero."""
    if not test or test.get("hodges_lehmann") is None:
        return "-"
    ci = test["ci95"]
    mm = [1e3 * v for v in (test["hodges_lehmann"], ci["low"], ci["high"])]
    text = "{:+.2f} [{:+.2f}, {:+.2f}]".format(*mm)
    return f"**{text}**" if ci["low"] > 0 or ci["high"] < 0 else text


def _p(test) -> str:
    if not test or test["p_value"] is None:
        return "-"
    return f"{test['p_value']:.3g} (>= {test['min_p']:.3g})"


def markdown(comparison) -> str:
    lines, coverages, tested = [], set(), False
    seeds = comparison["seeds"]
    for c, block in comparison["conditions"].items():
        table, tests = block["controllers"], block["tests"]
        ranked = block["ranking"]  # best first, each with its median contour rms
        lines.append(f"### {c}: {block['description']}")
        lines.append("")
        reference = c == "reference"
        head = "| rank | controller | at goal, no collision | failures | contour rms median (m) |"
        head += "".join(f" {h} |" for _, h, _ in _COLUMNS)
        if tests:
            head += f" contour rms vs {BASELINE}: shift (mm) [95 % interval] |"
            head += " p (smallest possible) |"
        if reference:
            head += " reference rms X / Y (m) | reference time (s) |"
        lines.append(head)
        lines.append("|" + "---|" * (head.count("|") - 1))
        for rank, place in enumerate(ranked, 1):
            name, median = place["controller"], place["contour_rms_median_m"]
            s = table[name]
            row = f"| {rank} | {name} | {s['collision_free']} of {s['runs']} | {_failures(s)} |"
            row += " - |" if median is None else f" {median:.3f} |"
            row += "".join(f" {_fmt(s[key], spec)} |" for key, _, spec in _COLUMNS)
            if tests:
                test = tests.get(name, {}).get("contour_rms_m")
                row += f" {_effect(test)} | {_p(test)} |" if test else " (baseline) | - |"
                if test and test["ci95"]["coverage"] is not None:
                    coverages.add((test["pairs"], test["ci95"]["coverage"]))
                tested = True
            if reference:
                rx, ry, rt = REFERENCE_TABLE3.get(name, (None, None, None))
                row += f" {rx} / {ry} | {rt} |" if rx is not None else " - | - |"
            lines.append(row)
        lines.append("")
    note = (
        f"Seeds {', '.join(map(str, seeds))}; the same scenario, soil, disturbance and seeds "
        "for every controller in a condition. Rank: most arrivals at the goal without a "
        "collision, then the lowest median contour rms. Other columns: mean ± standard "
        "deviation over the values there are (a run that did not arrive has no time to goal)."
    )
    if tested:
        note += (
            f" Shift: the Hodges-Lehmann estimate of {BASELINE} minus the row's controller "
            "over the paired seeds (negative: lower contour rms for "
            f"{BASELINE}), in bold where its exact distribution-free interval excludes zero; "
            "p: the paired two-sided Wilcoxon signed-rank test, with the smallest p its "
            "number of pairs allows."
        )
        low = sorted((n, cov) for n, cov in coverages if cov < 0.95)
        if low:
            said = ", ".join(f"{n} pairs {cov:.2%}" for n, cov in low)
            note += (
                " Too few pairs for a 95 % interval: the interval is the full range of the "
                f"Walsh averages, covering {said}."
            )
    lines.append(note)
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
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.boxplot([d if d else [np.nan] for d in data], tick_labels=names)
    ax.tick_params(axis="x", labelrotation=30)
    for label in ax.get_xticklabels():
        label.set_horizontalalignment("right")
    ax.set_ylabel("contour rms (m)")
    ax.set_title(
        condition + "\n" + textwrap.shorten(block["description"], 90, placeholder="..."),
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _overview(path, comparison):
    """Controllers x conditions: each cell's colour its median contour rms (log scale), its
    text the arrivals (at the goal, no collision, of the runs) and that median."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    conditions = list(comparison["conditions"])
    names = list(comparison["controllers"])
    median = np.full((len(names), len(conditions)), np.nan)
    text = [["" for _ in conditions] for _ in names]
    for j, c in enumerate(conditions):
        for row in comparison["conditions"][c]["ranking"]:
            i = names.index(row["controller"])
            m = row["contour_rms_median_m"]
            median[i, j] = np.nan if m is None else m
            text[i][j] = f"{row['arrivals']}/{row['runs']}" + ("" if m is None else f"\n{m:.3f}")
    there = median[np.isfinite(median) & (median > 0)]
    norm = LogNorm(there.min(), there.max()) if there.size and there.min() < there.max() else None
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    fig, ax = plt.subplots(figsize=(1.3 * len(conditions) + 2.5, 0.55 * len(names) + 2.0))
    image = ax.imshow(np.ma.masked_invalid(median), cmap=cmap, norm=norm, aspect="auto")
    for i in range(len(names)):
        for j in range(len(conditions)):
            value = median[i, j]
            dark = norm is not None and np.isfinite(value) and norm(value) < 0.5
            ax.text(
                j,
                i,
                text[i][j],
                ha="center",
                va="center",
                fontsize=7,
                color="white" if dark else "black",
            )
    ax.set_xticks(range(len(conditions)), conditions, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    fig.colorbar(image, ax=ax, label="median contour rms (m)")
    ax.set_title(
        "arrivals (at the goal, no collision) / runs and median contour rms (m)", fontsize=9
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_comparison(out_dir, comparison):
    out = pathlib.Path(out_dir)
    json_text = json.dumps(comparison, indent=2, allow_nan=False)
    md_text = markdown(comparison) + "\n"
    for c, block in comparison["conditions"].items():
        write_atomic(out / f"box_{c}.png", lambda p, c=c, b=block: _box_plot(p, c, b))
    write_atomic(out / "overview.png", lambda p: _overview(p, comparison))
    write_atomic(out / "comparison.md", lambda p: p.write_text(md_text))
    write_atomic(out / "comparison.json", lambda p: p.write_text(json_text))
