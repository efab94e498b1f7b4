"""``terramj run``: the closed loop end to end into an output folder.

Every option whose ``dest`` is a field of :class:`~terramj.experiment.ExperimentConfig` goes
to that field as it is parsed: adding a run option is one ``add_argument`` here (and the
field). The others (--out, --force, --no-video, --video-speed) are the job's.
"""

from __future__ import annotations

import dataclasses

from terramj.cli import args as types
from terramj.cli.outcomes import DONE, FAILED, REFUSED, in_folder, say

__all__ = ["add_parser", "config_from"]


def _terrain(text: str):
    """argparse type: "flat" (None: the flat field) or a procedural kind."""
    from terramj.physics.terrain import KINDS

    return None if types.choice(["flat", *KINDS], "terrain")(text) == "flat" else text


def add_parser(sub) -> None:
    from terramj.control import CONTROLLERS
    from terramj.physics.soil import PRESETS
    from terramj.physics.terrain import KINDS
    from terramj.vehicle.rover import NOMINAL_SPEED
    from terramj.world.disturbance import DISTURBANCES
    from terramj.world.obstacles import LAYOUTS

    run = sub.add_parser(
        "run", help="the reference scenario end to end: metrics.json, figures and run.mp4"
    )
    run.add_argument(
        "--out", required=True, type=types.folder, help="output folder (created if missing)"
    )
    run.add_argument(
        "--force", action="store_true", help="replace the results of an earlier run in --out"
    )
    types.name_option(run, "--soil", PRESETS, "seed_sand")
    types.name_option(run, "--controller", CONTROLLERS, "eismc_rbf")
    run.add_argument("--seed", type=types.seed, default=0, help="0 to 2**32 - 1 (default 0)")
    types.name_option(run, "--layout", LAYOUTS, "reference")
    run.add_argument(
        "--duration",
        type=types.duration,
        default=None,
        help="simulated seconds (default: until the goal)",
    )
    run.add_argument("--no-video", action="store_true", help="skip run.mp4")
    run.add_argument(
        "--disturbance",
        type=types.choice(list(DISTURBANCES), "disturbance"),
        default="default",
        help="default: 25 N peak lateral push (under half the envelope's limit "
        "on seed_sand); reference: the reference's 150 N; none",
    )
    run.add_argument(
        "--speed",
        type=types.speed,
        default=NOMINAL_SPEED,
        help=f"nominal speed, m/s (default {NOMINAL_SPEED:g})",
    )
    run.add_argument(
        "--terrain",
        type=_terrain,
        default=None,
        metavar="NAME",
        help=f"flat (default) or procedural {', '.join(KINDS)} from the seed (1 m relief)",
    )
    run.add_argument(
        "--no-governor",
        dest="governor",
        action="store_false",
        help="follow the polyline on a fixed schedule, re-timed 3 m behind "
        "(the former reference, for comparison)",
    )
    run.add_argument(
        "--video-speed",
        type=types.positive_float,
        default=2.0,
        help="playback speed of run.mp4 (default 2: twice real time)",
    )
    run.set_defaults(func=_cmd_run)


def config_from(args):
    """The ExperimentConfig of the parsed options (every option named after a field)."""
    from terramj.experiment import ExperimentConfig

    names = {f.name for f in dataclasses.fields(ExperimentConfig)}
    given = {k: v for k, v in vars(args).items() if k in names}
    return ExperimentConfig(**given)


def _cmd_run(args) -> int:
    from terramj.cli.progress import Progress
    from terramj.experiment.job import OUTPUTS, run_job
    from terramj.experiment.loop import traction_envelope

    try:  # refused before any work: a configuration the closed loop cannot run
        config = config_from(args)
        traction_envelope(config)
    except ValueError as exc:
        return say("run", str(exc), REFUSED)
    if not args.no_video:  # a renderer that cannot draw: said before any work
        from terramj.viz.video import rendering_unavailable

        problem = rendering_unavailable()
        if problem:
            return say("run", problem, FAILED)

    def job(out):
        progress = Progress("simulate")
        run_job(out, config, not args.no_video, args.video_speed, progress=progress)
        return DONE

    return in_folder(
        args,
        "run",
        OUTPUTS,
        job,
        interrupted="no metrics.json written (what was recorded is in run.interrupted.mp4)",
    )
