"""``terramj compare`` (the controller benchmark) and ``terramj tune`` (equal-effort tuning),
both on the benchmark's executor."""

from __future__ import annotations

import json
import pathlib

from terramj.cli import args as types
from terramj.cli.outcomes import (
    DONE,
    REFUSED,
    in_folder,
    interrupted_status,
    interruption,
    output_file,
    say,
)
from terramj.cli.progress import Progress

__all__ = ["add_parsers"]


def add_parsers(sub) -> None:
    from terramj.benchmark.conditions import CONDITIONS, GROUPS, resolve
    from terramj.control import CONTROLLERS
    from terramj.world.obstacles import LAYOUTS

    cmp_ = sub.add_parser(
        "compare",
        help="every controller on the same scenario and seeds; "
        "writes comparison.json and comparison.md",
    )
    cmp_.add_argument("--out", required=True, type=types.folder, help="output folder")
    cmp_.add_argument(
        "--force", action="store_true", help="replace the results of an earlier comparison in --out"
    )
    cmp_.add_argument(
        "--conditions",
        type=types.names(None, "condition", resolve),
        default=tuple(CONDITIONS),
        help="comma-separated conditions (default all): " + ", ".join([*CONDITIONS, *GROUPS]),
    )
    cmp_.add_argument(
        "--controllers",
        type=types.names(list(CONTROLLERS), "controller"),
        default=tuple(CONTROLLERS),
        help="comma-separated controllers (default all): " + ", ".join(CONTROLLERS),
    )
    cmp_.add_argument(
        "--seeds",
        type=types.seed_list,
        default=tuple(range(10)),
        help='seeds, e.g. "0-9" (the default) or "0,3,5"',
    )
    types.backend_options(cmp_)
    cmp_.add_argument("--layout", type=types.choice(list(LAYOUTS), "layout"), default="reference")
    cmp_.add_argument(
        "--gains",
        type=types.choice(["tuned", "default"], "gains"),
        default="tuned",
        help="tuned (each controller's shipped terramj tune result; the default) or default "
        "(the constructors' gains)",
    )
    cmp_.add_argument(
        "--resume",
        action="store_true",
        help="finish an interrupted comparison in --out: run only the runs its runs.jsonl lacks",
    )
    cmp_.set_defaults(func=_cmd_compare)
    _tune_parser(sub)


def _tune_parser(sub) -> None:
    from terramj.benchmark.tuning import SPACES, TRAINING_DURATION, TRAINING_SEEDS

    tun = sub.add_parser(
        "tune",
        help="tune a controller's gains on the training seeds (differential evolution, a "
        "fixed budget of objective evaluations); writes the gains as JSON",
    )
    tun.add_argument(
        "controller",
        type=types.choice(list(SPACES), "controller"),
        help="one of " + ", ".join(SPACES),
    )
    tun.add_argument(
        "--budget",
        type=types.budget,
        default=96,
        help="objective evaluations (a multiple of 8, >= 16; default 96)",
    )
    tun.add_argument(
        "--seeds",
        type=types.seed_list,
        default=TRAINING_SEEDS,
        help="training seeds of the nominal condition (default 100-119, the shipped "
        "tunings'; compare evaluates 0-9)",
    )
    tun.add_argument(
        "--also",
        type=_condition_seeds,
        action="append",
        default=[],
        metavar="CONDITION=SEEDS",
        help="further training runs: a condition and its seeds, e.g. fast=100-103 "
        "(repeatable; the objective is the mean over every training run)",
    )
    tun.add_argument(
        "--duration",
        type=types.positive_float,
        default=TRAINING_DURATION,
        help=f"simulated seconds of each training run (default {TRAINING_DURATION:g})",
    )
    tun.add_argument("--out", required=True, help="JSON file to write")
    tun.add_argument("--force", action="store_true", help="replace --out if it exists")
    tun.add_argument(
        "--resume",
        action="store_true",
        help="finish an interrupted tuning: run only the training runs its --out's "
        ".runs.jsonl lacks",
    )
    tun.add_argument(
        "--extend",
        metavar="FILE",
        help="a finished tuning of this controller on the same training set with a smaller "
        "budget: its evaluations are this one's first (replayed from its history), only the "
        "rest are run",
    )
    types.backend_options(tun, "the training runs")
    tun.set_defaults(func=_cmd_tune)


def _extension(args):
    """The earlier tuning --extend names, checked against this one (dict), or a message."""
    from terramj.benchmark.tuning import replayed_objectives

    try:
        previous = json.loads(pathlib.Path(args.extend).read_text())
        replayed_objectives(
            previous,
            args.controller,
            args.budget,
            tuple(args.seeds),
            tuple(args.also),
            args.duration,
        )
    except (OSError, ValueError, AttributeError, TypeError) as exc:
        return f"--extend {args.extend}: {exc}"
    return previous


def _condition_seeds(text: str):
    """argparse type of --also: CONDITION=SEEDS (a condition of ``terramj compare``)."""
    import argparse

    from terramj.benchmark.conditions import CONDITIONS

    condition, sep, seeds = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected CONDITION=SEEDS, got {text!r}")
    return types.choice(list(CONDITIONS), "condition")(condition), types.seed_list(seeds)


def _ray_available(args, command) -> bool:
    """False (after a message) where --backend ray or --address asks for a Ray that is not
    installed, or --address comes with --backend processes."""
    if args.address and args.backend == "processes":
        say(command, "--address (a Ray cluster) needs --backend ray", REFUSED)
        return False
    if args.backend == "ray" or args.address:
        try:
            import ray  # noqa: F401
        except ImportError:
            say(command, "the ray backend needs Ray: pip install 'terramj[ray]'", REFUSED)
            return False
    return True


#: The journal of a comparison in its folder: each run as it finished.
RUNS = "runs.jsonl"


def _cmd_compare(args) -> int:
    from terramj.benchmark.compare import run_comparison
    from terramj.benchmark.journal import Journal
    from terramj.benchmark.report import markdown, write_comparison

    if not _ray_available(args, "compare"):
        return REFUSED
    journal = None

    def job(out):
        nonlocal journal
        journal = Journal(out / RUNS, resume=args.resume)
        comparison = run_comparison(
            conditions=args.conditions,
            controllers=args.controllers,
            seeds=args.seeds,
            workers=args.workers,
            extra={"layout": args.layout},
            backend=args.backend,
            address=args.address,
            gains=args.gains,
            progress=Progress("compare", unit="runs"),
            journal=journal,
        )
        write_comparison(out, comparison)
        journal.remove()
        print(markdown(comparison))
        print(f"wrote {out / 'comparison.json'}, {out / 'comparison.md'} and the box plots")
        return DONE

    def left():
        kept = 0 if journal is None else journal.kept()
        if not kept:
            return "no run had finished"
        return f"{kept} finished runs kept in {journal.path}; --resume runs only the rest"

    return in_folder(
        args,
        "compare",
        ("comparison.json", "comparison.md", "box_*.png", RUNS),
        job,
        interrupted=left,
        keep=(RUNS,) if args.resume else (),
        hint="" if args.resume else "pass --resume to finish an interrupted comparison, ",
    )


def _tune_command(args) -> str:
    """The command line that reproduces the tuning (recorded in its file)."""
    from terramj.benchmark.tuning import TRAINING_DURATION, TRAINING_SEEDS

    command = f"terramj tune {args.controller} --budget {args.budget} --out {args.out}"
    if tuple(args.seeds) != TRAINING_SEEDS:
        command += " --seeds " + ",".join(map(str, args.seeds))
    for condition, seeds in args.also:
        command += f" --also {condition}=" + ",".join(map(str, seeds))
    if args.duration != TRAINING_DURATION:
        command += f" --duration {args.duration:g}"
    if args.extend:
        command += f" --extend {args.extend}"
    return command


def _cmd_tune(args) -> int:
    out = output_file(args.out, "tune")
    if out is None:
        return REFUSED
    if out.exists() and not args.force:
        return say(
            "tune", f"{out} exists; pass --force to replace it, or choose another --out", REFUSED
        )
    runs = out.with_suffix(".runs.jsonl")
    if runs.exists() and not (args.resume or args.force):
        return say(
            "tune",
            f"{runs} holds the runs of an interrupted tuning; pass --resume to finish it, or "
            "--force to start over",
            REFUSED,
        )
    previous = None if args.extend is None else _extension(args)
    if isinstance(previous, str):
        return say("tune", previous, REFUSED)
    if not _ray_available(args, "tune"):
        return REFUSED
    from terramj.benchmark.journal import Journal
    from terramj.benchmark.tuning import tune
    from terramj.util.outdir import write_atomic

    journal = Journal(runs, resume=args.resume)
    progress = Progress("tune", unit="runs")
    try:
        result = tune(
            args.controller,
            args.budget,
            seeds=args.seeds,
            duration=args.duration,
            workers=args.workers,
            backend=args.backend,
            address=args.address,
            progress=progress,
            command=_tune_command(args),
            journal=journal,
            extra=args.also,
            extend=previous,
        )
    except ValueError as exc:  # --extend's tuning does not reproduce on this loop
        journal.remove()
        return say("tune", f"{exc}; {out} not written", REFUSED)
    except (KeyboardInterrupt, SystemError) as exc:
        signal = interruption(exc)
        if signal is None:
            raise
        kept = f"{journal.kept()} finished training runs kept in {runs}; --resume runs the rest"
        return say("tune", f"interrupted; {out} not written; {kept}", interrupted_status(signal))
    finally:
        progress.close()
    write_atomic(out, lambda p: p.write_text(json.dumps(result, indent=1, allow_nan=False)))
    journal.remove()
    print(
        f"{args.controller}: training objective {result['default_objective']:.4f} (default "
        f"gains) -> {result['objective']:.4f} (tuned) in {result['evaluations']} evaluations"
    )
    if result["replayed"]:
        print(f"  {result['replayed']} evaluations replayed from {args.extend}")
    for name, value in result["gains"].items():
        print(f"  {name} = {value}")
    c = result["convergence"]
    print(
        f"converged: {'yes' if c['converged'] else 'no'} (the last third of the evaluations "
        f"improved the best by {100 * c['improvement_in_last_third']:.1f} %)"
    )
    if result["at_bounds"]:
        print(
            "at the bound of its range (widen it and tune again): " + ", ".join(result["at_bounds"])
        )
    print(f"wrote {out}")
    return DONE
