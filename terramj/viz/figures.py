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


def _goal_cost(result, fields):
    X, Y, j1, _, _ = fields
    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contourf(X, Y, j1, 30, cmap="viridis")
    fig.colorbar(cs, label="|X - X_g|^2 (m^2)")
    ax.set_title("Fig. 4: goal-distance cost field (J1 integrand)")
    _draw_world(ax, result.world)
    return fig


def _risk_field(result, fields):
    X, Y, _, risk, _ = fields
    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contourf(X, Y, risk, 30, cmap="magma")
    fig.colorbar(cs, label="sum exp(-kappa d^2)")
    ax.set_title("Fig. 5: obstacle risk field at t = 0 (J2 integrand)")
    ax.set_aspect("equal")
    return fig


def _combined_cost(result, fields):
    X, Y, _, _, combined = fields
    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contour(X, Y, combined, 25, cmap="coolwarm")
    ax.clabel(cs, inline=True, fontsize=6)
    ax.set_title("Fig. 6: combined cost contours (w1 J1 + w2 J2, normalized)")
    _draw_world(ax, result.world)
    return fig


def _planned_path(result, fields):
    X, Y, _, risk, _ = fields
    plan = result.initial_plan
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.contourf(X, Y, risk, 30, cmap="magma", alpha=0.8)
    _draw_world(ax, result.world)
    ax.plot(plan.waypoints[:, 0], plan.waypoints[:, 1], "c-o", lw=2, ms=4, label="CAPSO path")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title(f"Fig. 7: planned path ({plan.length:.1f} m) over the risk field")
    return fig


def _convergence(result, fields):
    plan, goal = result.initial_plan, result.world.goal
    fig, axes = plt.subplots(3, 1, figsize=(6, 6), sharex=True)
    it = np.arange(1, len(plan.history) + 1)
    axes[0].plot(it, plan.history[:, 0])
    axes[0].set_ylabel("best cost")
    axes[1].plot(it, plan.history[:, 1])
    axes[1].axhline(goal[0], color="k", ls="--", lw=0.8)
    axes[1].set_ylabel("end X (m)")
    axes[2].plot(it, plan.history[:, 2])
    axes[2].axhline(goal[1], color="k", ls="--", lw=0.8)
    axes[2].set_ylabel("end Y (m)")
    axes[2].set_xlabel("CAPSO iteration")
    axes[0].set_title("Fig. 8: convergence of the best path's end")
    return fig


def _followed_path(result, fields):
    log = result.log
    fig, ax = plt.subplots(figsize=(6, 5))
    _draw_world(ax, result.world, t=float(log["t"][-1]))
    for k, ref in enumerate(result.references):
        label = "planned / re-planned" if k == 0 else None
        ax.plot(ref.waypoints[:, 0], ref.waypoints[:, 1], "b--", lw=1, label=label)
    point = log["tracking_point"]
    ax.plot(point[:, 0], point[:, 1], "k-", lw=1.5, label="followed (tracking point)")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title("Fig. 9: followed vs planned path")
    return fig


def _yaw_and_error(result, fields):
    log, t = result.log, result.log["t"]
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
    return fig


def _estimate(key, label, number):
    """The figure of the online estimate of ``key`` ("n" or "c") against the truth."""

    def draw(result, fields):
        t = result.log["t"]
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, result.log[f"{key}_hat"], label="estimate")
        ax.axhline(result.metrics["estimates"][key]["true"], color="k", ls="--", label="true")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
        ax.set_title(f"Fig. {number}: online estimate of {key}")
        return fig

    return draw


def _disturbance(result, fields):
    log, t = result.log, result.log["t"]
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
    return fig


def _slip_and_sinkage(result, fields):
    log, t = result.log, result.log["t"]
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for k in range(4):
        axes[0].plot(t, log["slip"][:, k], lw=1, label=_WHEELS[k])
        axes[1].plot(t, 1e3 * log["sinkage"][:, k], lw=1, label=_WHEELS[k])
    axes[0].set_ylabel("slip")
    axes[1].set_ylabel("sinkage (mm)")
    axes[1].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title("Per-wheel slip and sinkage")
    return fig


#: What draws each figure of ``FIGURES``, in its order.
_DRAWERS = (
    _goal_cost,
    _risk_field,
    _combined_cost,
    _planned_path,
    _convergence,
    _followed_path,
    _yaw_and_error,
    _estimate("n", "n", 11),
    _estimate("c", "c (Pa)", 12),
    _disturbance,
    _slip_and_sinkage,
)


def save_figures(result, out_dir) -> list[pathlib.Path]:
    """Write every figure of ``result`` (an ExperimentResult) to ``out_dir``; their paths.
    Each is written aside and moved into place when complete."""
    out = pathlib.Path(out_dir)
    fields = _fields(result.world, traversability=result.traversability)
    paths = []
    for name, draw in zip(FIGURES, _DRAWERS, strict=True):
        fig = draw(result, fields)
        path = out / f"{name}.png"
        try:
            write_atomic(path, lambda p: fig.savefig(p, dpi=90, bbox_inches="tight", format="png"))
        finally:
            plt.close(fig)
        paths.append(path)
    return paths
