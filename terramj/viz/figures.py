"""The reference's figures (Fig. 4-13) and the wheel histories, as PNG files (matplotlib).

Fig. 4 goal-distance cost field, 5 obstacle risk field, 6 combined cost contours, 7 planned
path over the risk field, 8 X and Y of the best path's end over the planner's iterations,
9 followed vs planned path, 10 yaw rate and tracking error, 11 n estimate, 12 c estimate,
13 disturbance force and its estimate with the +-10 % band; plus per-wheel slip and sinkage.
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from terramj.planning.cost import PlanningProblem  # noqa: E402
from terramj.util.outdir import write_atomic  # noqa: E402

FIGURES = (
    "fig04_goal_cost",
    "fig05_risk_field",
    "fig06_combined_cost",
    "fig07_planned_path",
    "fig08_convergence",
    "fig09_followed_path",
    "fig10_yaw_and_error",
    "fig11_n_estimate",
    "fig12_c_estimate",
    "fig13_disturbance",
    "wheels_slip_sinkage",
)
_WHEELS = ("rear left", "rear right", "front left", "front right")


def _fields(world, grid=160, traversability=None):
    """Fig. 4-6 from the planner's own cost (``PlanningProblem`` with its default kappa and
    weights, and the run's terrain raster, P6): J1's and J2's integrands over the field, and
    w1 J1 + w2 J2 each normalized."""
    problem = PlanningProblem(
        world.start,
        world.goal,
        tuple(world.obstacles) + tuple(world.entrapments),
        world.bounds,
        terrain=traversability,
    )
    x = np.linspace(0, world.bounds[0], grid)
    y = np.linspace(0, world.bounds[1], grid)
    X, Y = np.meshgrid(x, y)
    pts = np.stack([X, Y], axis=-1)
    j1 = problem.goal_cost(pts)
    risk = problem.risk(pts, t=0.0)
    combined = problem.w1 * j1 / j1.max() + problem.w2 * risk / max(risk.max(), 1e-12)
    return X, Y, j1, risk, combined


def _draw_world(ax, world, t=0.0):
    pos, _ = world.obstacle_states(t)
    for i, o in enumerate(world.obstacles):
        ax.add_patch(
            plt.Circle(
                pos[i], o.radius, color="tab:red" if not o.is_static else "saddlebrown", alpha=0.8
            )
        )
    for e in world.entrapments:
        ax.add_patch(plt.Circle(e.center, e.radius, color="lightsteelblue", alpha=0.8))
    ax.plot(*world.start, "go", ms=8, label="start")
    ax.plot(*world.goal, "r*", ms=12, label="goal")
    ax.set_xlim(0, world.bounds[0])
    ax.set_ylim(0, world.bounds[1])
    ax.set_aspect("equal")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")


def save_figures(result, out_dir) -> list[pathlib.Path]:
    """Write every figure of ``result`` (an ExperimentResult) to ``out_dir``; their paths."""
    out = pathlib.Path(out_dir)
    world, log, plan = result.world, result.log, result.initial_plan
    X, Y, j1, risk, combined = _fields(world, traversability=result.traversability)
    t = log["t"]
    paths = []

    def save(fig, name):
        path = out / f"{name}.png"
        try:  # written aside, then moved into place
            write_atomic(path, lambda p: fig.savefig(p, dpi=90, bbox_inches="tight", format="png"))
        finally:
            plt.close(fig)
        paths.append(path)

    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contourf(X, Y, j1, 30, cmap="viridis")
    fig.colorbar(cs, label="|X - X_g|^2 (m^2)")
    ax.set_title("Fig. 4: goal-distance cost field (J1 integrand)")
    _draw_world(ax, world)
    save(fig, FIGURES[0])

    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contourf(X, Y, risk, 30, cmap="magma")
    fig.colorbar(cs, label="sum exp(-kappa d^2)")
    ax.set_title("Fig. 5: obstacle risk field at t = 0 (J2 integrand)")
    ax.set_aspect("equal")
    save(fig, FIGURES[1])

    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contour(X, Y, combined, 25, cmap="coolwarm")
    ax.clabel(cs, inline=True, fontsize=6)
    ax.set_title("Fig. 6: combined cost contours (w1 J1 + w2 J2, normalized)")
    _draw_world(ax, world)
    save(fig, FIGURES[2])

    fig, ax = plt.subplots(figsize=(6, 5))
    ax.contourf(X, Y, risk, 30, cmap="magma", alpha=0.8)
    _draw_world(ax, world)
    ax.plot(plan.waypoints[:, 0], plan.waypoints[:, 1], "c-o", lw=2, ms=4, label="CAPSO path")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(f"Fig. 7: planned path ({plan.length:.1f} m) over the risk field")
    save(fig, FIGURES[3])

    fig, axes = plt.subplots(3, 1, figsize=(6, 6), sharex=True)
    it = np.arange(1, len(plan.history) + 1)
    axes[0].plot(it, plan.history[:, 0])
    axes[0].set_ylabel("best cost")
    axes[1].plot(it, plan.history[:, 1])
    axes[1].axhline(world.goal[0], color="k", ls="--", lw=0.8)
    axes[1].set_ylabel("end X (m)")
    axes[2].plot(it, plan.history[:, 2])
    axes[2].axhline(world.goal[1], color="k", ls="--", lw=0.8)
    axes[2].set_ylabel("end Y (m)")
    axes[2].set_xlabel("CAPSO iteration")
    axes[0].set_title("Fig. 8: convergence of the best path's end")
    save(fig, FIGURES[4])

    fig, ax = plt.subplots(figsize=(6, 5))
    _draw_world(ax, world, t=float(t[-1]))
    for k, ref in enumerate(result.references):
        ax.plot(
            ref.waypoints[:, 0],
            ref.waypoints[:, 1],
            "b--",
            lw=1,
            label="planned / re-planned" if k == 0 else None,
        )
    ax.plot(
        log["tracking_point"][:, 0],
        log["tracking_point"][:, 1],
        "k-",
        lw=1.5,
        label="followed (tracking point)",
    )
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title("Fig. 9: followed vs planned path")
    save(fig, FIGURES[5])

    err = log["tracking_point"] - log["reference"]
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    axes[0].plot(t, log["yaw_rate"], label="r")
    axes[0].plot(t, log["desired"][:, 1], "--", label="r desired")
    axes[0].set_ylabel("yaw rate (rad/s)")
    axes[0].legend(fontsize=7)
    axes[1].plot(t, err[:, 0], label="X error")
    axes[1].plot(t, err[:, 1], label="Y error")
    axes[1].set_ylabel("tracking error (m)")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(fontsize=7)
    axes[0].set_title(f"Fig. 10: yaw rate and tracking error ({result.config.controller})")
    save(fig, FIGURES[6])

    soil_true = result.metrics["estimates"]
    for name, key, label in ((FIGURES[7], "n_hat", "n"), (FIGURES[8], "c_hat", "c (Pa)")):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, log[key], label="estimate")
        truth = soil_true["n" if key == "n_hat" else "c"]["true"]
        ax.axhline(truth, color="k", ls="--", label="true")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
        ax.set_title(f"Fig. {11 if key == 'n_hat' else 12}: online estimate of {label.split()[0]}")
        save(fig, name)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    band = 0.1 * result.disturbance.amplitude
    ax.fill_between(
        t, log["force_true"] - band, log["force_true"] + band, color="0.85", label="+-10 % band"
    )
    ax.plot(t, log["force_true"], "k-", label="applied")
    ax.plot(t, log["force_hat"], "r-", lw=1, label="estimate")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("lateral force (N)")
    ax.legend(fontsize=7)
    ax.set_title("Fig. 13: external disturbance and its estimate")
    save(fig, FIGURES[9])

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for k in range(4):
        axes[0].plot(t, log["slip"][:, k], lw=1, label=_WHEELS[k])
        axes[1].plot(t, 1e3 * log["sinkage"][:, k], lw=1, label=_WHEELS[k])
    axes[0].set_ylabel("slip")
    axes[1].set_ylabel("sinkage (mm)")
    axes[1].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title("Per-wheel slip and sinkage")
    save(fig, FIGURES[10])
    return paths
