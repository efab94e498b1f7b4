"""terramj command line: ``terramj SUBCOMMAND`` (also ``python -m terramj``)."""

from __future__ import annotations

import argparse
import json
import math
import sys


def _cmd_soils(args) -> int:
    from terramj.physics.soil import PRESETS
    from terramj.physics.terramechanics import Wheel
    from terramj.vehicle.mobility import (
        MAX_SIDESLIP_DEG,
        envelope,
        format_table,
        mobility_table,
        rover_net_pull,
    )
    from terramj.vehicle.rover import GRAVITY, NOMINAL_SPEED, ROVER

    load = args.load or ROVER.mass * GRAVITY / 4
    for width in args.width or [ROVER.wheel_width]:
        wheel = Wheel(ROVER.wheel_radius, width)
        print(format_table(mobility_table(wheel, load), wheel))
        print()
    front, rear = ROVER.static_wheel_load
    print(
        f"rover as built (b = {ROVER.wheel_width} m): 2 driven rear wheels at {rear:.1f} N, "
        f"2 towed front wheels at {front:.1f} N"
    )
    print(
        f"traction envelope at {NOMINAL_SPEED} m/s (terramj.mobility.envelope): lateral push "
        f"at the chassis centre of mass, heading held within {MAX_SIDESLIP_DEG:.0f} deg"
    )
    print(
        f"{'soil':<14} {'best net pull N':>15} {'accel m/s2':>10} {'brake m/s2':>10} "
        f"{'max push N':>10} {'lat acc m/s2':>12} {'max slope deg':>13} {'peak slip':>9}"
    )
    for name, soil in PRESETS.items():
        try:
            e = envelope(soil, speed=NOMINAL_SPEED)
            print(
                f"{name:<14} {rover_net_pull(soil):15.1f} {e.accel_mps2:10.2f} "
                f"{e.brake_mps2:10.2f} {e.max_push_N:10.0f} {e.lateral_accel_mps2:12.2f} "
                f"{e.max_slope_deg:13.1f} {e.peak_slip:9.2f}"
            )
        except ValueError:
            print(f"{name:<14} {'sinks':>15}")
    return 0


def _cmd_bench(args) -> int:
    from terramj.benchmark.performance import run_bench

    print(json.dumps(run_bench(), indent=2))
    return 0


def _output_file(path, command):
    """``path`` as a Path if a file can be written there, else None after a message."""
    import pathlib

    out = pathlib.Path(path)
    if not out.parent.exists() or out.is_dir():
        print(
            f"terramj {command}: cannot write {out} (no such folder, or it is a folder)",
            file=sys.stderr,
        )
        return None
    return out


def _cmd_plan_bench(args) -> int:
    out = _output_file(args.out, "plan-bench")
    if out is None:
        return 2
    from terramj.planning.bench import main as plan_bench_main

    plan_bench_main(
        str(out), n_fields=args.fields, ompl_seconds=args.ompl_seconds, n_static=args.obstacles
    )
    print(f"wrote {out}")
    return 0


def _in_folder(args, command, outputs, job, interrupted="its results were not written") -> int:
    """Run ``job(folder)`` in the claimed --out folder; the exit status of every outcome:
    2 for a folder it may not use, 1 for a failure (RuntimeError, a failed write), 130 / 143
    for an interruption."""
    from terramj.util.outdir import FolderError, claim, write_error_reason

    try:
        with claim(args.out, outputs, force=getattr(args, "force", False)) as out:
            return job(out)
    except FolderError as exc:
        print(f"terramj {command}: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"terramj {command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        print(f"\nterramj {command}: interrupted; {interrupted}", file=sys.stderr)
        return _interrupted_status(exc)
    except SystemError as exc:  # the interruption, raised while a compiled kernel ran
        signal = _interruption(exc)
        if signal is None:
            raise
        print(f"\nterramj {command}: interrupted; {interrupted}", file=sys.stderr)
        return _interrupted_status(signal)
    except OSError as exc:
        print(
            f"terramj {command}: writing into {args.out} failed: {write_error_reason(exc)}",
            file=sys.stderr,
        )
        return 1


def _cmd_run(args) -> int:
    from terramj.experiment.job import OUTPUTS, run_job

    def job(out):
        run_job(
            out,
            controller=args.controller,
            soil=args.soil,
            seed=args.seed,
            layout=args.layout,
            video=not args.no_video,
            duration=args.duration,
            video_speed=args.video_speed,
            disturbance=args.disturbance,
            speed=args.speed,
            governor=not args.no_governor,
            terrain=None if args.terrain == "flat" else args.terrain,
        )
        return 0

    return _in_folder(
        args,
        "run",
        OUTPUTS,
        job,
        interrupted="no metrics.json written (what was recorded is in run.interrupted.mp4)",
    )


def _cmd_compare(args) -> int:
    from terramj.benchmark.compare import markdown, run_comparison, write_comparison

    if not _ray_available(args, "compare"):
        return 2

    def job(out):
        comparison = run_comparison(
            conditions=args.conditions,
            controllers=args.controllers,
            seeds=args.seeds,
            workers=args.workers,
            extra={"layout": args.layout},
            backend=args.backend,
            address=args.address,
            gains=args.gains,
        )
        write_comparison(out, comparison)
        print(markdown(comparison))
        print(f"wrote {out / 'comparison.json'}, {out / 'comparison.md'} and the box plots")
        return 0

    return _in_folder(args, "compare", ("comparison.json", "comparison.md", "box_*.png"), job)


def _ray_available(args, command) -> bool:
    """False (after a message) where --backend ray or --address asks for a Ray that is not
    installed, or --address comes with --backend processes."""
    if args.address and args.backend == "processes":
        print(f"terramj {command}: --address (a Ray cluster) needs --backend ray", file=sys.stderr)
        return False
    if args.backend == "ray" or args.address:
        try:
            import ray  # noqa: F401
        except ImportError:
            print(
                f"terramj {command}: the ray backend needs Ray: pip install 'terramj[ray]'",
                file=sys.stderr,
            )
            return False
    return True


def _cmd_tune(args) -> int:
    out = _output_file(args.out, "tune")
    if out is None:
        return 2
    if out.exists() and not args.force:
        print(
            f"terramj tune: {out} exists; pass --force to replace it, or choose another --out",
            file=sys.stderr,
        )
        return 2
    if not _ray_available(args, "tune"):
        return 2
    from terramj.benchmark.compare import _progress_bar
    from terramj.benchmark.tuning import check_budget, tune
    from terramj.util.outdir import write_atomic

    try:
        check_budget(args.budget)
    except ValueError as exc:
        print(f"terramj tune: argument --budget: {exc}", file=sys.stderr)
        return 2

    from terramj.benchmark.tuning import TRAINING_DURATION, TRAINING_SEEDS

    command = f"terramj tune {args.controller} --budget {args.budget} --out {args.out}"
    if tuple(args.seeds) != TRAINING_SEEDS:
        command += " --seeds " + ",".join(map(str, args.seeds))
    if args.duration != TRAINING_DURATION:
        command += f" --duration {args.duration:g}"
    try:
        result = tune(
            args.controller,
            args.budget,
            seeds=args.seeds,
            duration=args.duration,
            workers=args.workers,
            backend=args.backend,
            address=args.address,
            progress=_progress_bar,
            command=command,
        )
    except (KeyboardInterrupt, SystemError) as exc:
        signal = _interruption(exc)
        if signal is None:
            raise
        print(f"terramj tune: interrupted; {out} not written", file=sys.stderr)
        return _interrupted_status(signal)
    write_atomic(out, lambda p: p.write_text(json.dumps(result, indent=1, allow_nan=False)))
    print(
        f"{args.controller}: training objective {result['default_objective']:.4f} (default "
        f"gains) -> {result['objective']:.4f} (tuned) in {result['evaluations']} evaluations"
    )
    for name, value in result["gains"].items():
        print(f"  {name} = {value}")
    print(f"wrote {out}")
    return 0


def _names(valid, what, resolve=None):
    """argparse type: a comma-separated list of names from ``valid`` (``resolve`` expands
    and checks them instead, raising ValueError)."""

    def parse(text):
        names = [n.strip() for n in text.split(",") if n.strip()]
        if not names:
            raise argparse.ArgumentTypeError(f"no {what} given")
        if resolve is not None:
            try:
                return resolve(names)
            except ValueError as exc:
                raise argparse.ArgumentTypeError(str(exc)) from None
        return tuple(dict.fromkeys(_choice(valid, what)(n) for n in names))

    return parse


def _seed_list(text: str) -> tuple[int, ...]:
    """argparse type: seeds as "0-9", "0,3,5" or a mix ("0-4,7")."""
    seeds = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        first = _seed(lo)
        last = _seed(hi) if sep else first
        if last < first:
            raise argparse.ArgumentTypeError(f"empty seed range: {part!r}")
        seeds.extend(range(first, last + 1))
    if not seeds:
        raise argparse.ArgumentTypeError(f"no seeds in {text!r}")
    return tuple(dict.fromkeys(seeds))


def _data_and_wheel(args, command):
    """(trials, wheel) from --data, --wheel-radius, --wheel-width; None after a message."""
    from terramj.physics.terramechanics import Wheel
    from terramj.singlewheel import trials as sw

    try:
        trials = sw.load_trials(args.data)
        wheel = Wheel(args.wheel_radius, args.wheel_width)
    except ValueError as exc:
        print(f"terramj {command}: {exc}", file=sys.stderr)
        return None
    return trials, wheel


def _cmd_calibrate(args) -> int:
    import pathlib

    out = _output_file(args.out, "calibrate")
    if out is None:
        return 2
    loaded = _data_and_wheel(args, "calibrate")
    if loaded is None:
        return 2
    from terramj.singlewheel.calibration import FREE_PARAMETERS, START, calibrate
    from terramj.util.outdir import write_atomic

    trials, wheel = loaded
    result = calibrate(
        trials,
        wheel,
        START,
        FREE_PARAMETERS,
        generations=args.generations,
        max_evaluations=args.max_evaluations,
        seed=args.seed,
    )
    document = result.as_dict()
    from terramj.singlewheel.trials import CALIBRATION_CSV

    shipped = pathlib.Path(args.data).resolve() == CALIBRATION_CSV
    document["data"] = "terramj/data/single_wheel/calibration.csv" if shipped else str(args.data)
    document["wheel"] = {"radius_m": wheel.radius, "width_m": wheel.width}
    write_atomic(out, lambda p: p.write_text(json.dumps(document, indent=1, allow_nan=False)))
    print(f"{'parameter':<12} {'value':>14} {'std':>12}")
    for name in result.free:
        print(f"{name:<12} {result.values[name]:14.6g} {result.std[name]:12.3g}")
    print(
        "mean |error|: longitudinal {longitudinal_force_N:.3f} x load, lateral "
        "{lateral_force_N:.3f} x load, sinkage {sinkage_mm:.3f} x R".format(**result.mean_abs_error)
    )
    print(f"wrote {out}")
    return 0


def _cmd_validate(args) -> int:
    loaded = _data_and_wheel(args, "validate")
    if loaded is None:
        return 2
    from terramj.physics.soil import PRESETS
    from terramj.singlewheel.validation import format_summary, validate, write_validation

    trials, wheel = loaded
    soil = PRESETS[args.soil]

    def job(out):
        document = validate(trials, soil, wheel)
        written = write_validation(out, document, soil, wheel, trials)
        print(format_summary(document["summary"]))
        print("wrote " + ", ".join(str(p) for p in written))
        return 0

    return _in_folder(args, "validate", ("validation.json", "validation_*.png"), job)


def _choice(valid, what):
    def parse(text):
        if text not in valid:
            raise argparse.ArgumentTypeError(
                f"unknown {what} {text!r}; valid {what}s: {', '.join(valid)}"
            )
        return text

    return parse


def _positive(kind):
    """argparse type: a finite number of ``kind`` (int or float) that is > 0."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not {'an integer' if kind is int else 'a number'}: {text!r}"
            ) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0: {text!r}")
        return value

    return parse


def _int_in(low, high=None, high_text=None):
    """argparse type: an integer in [low, high) (no upper bound if high is None)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if high is None and value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}: {text!r}")
        if high is not None and not low <= value < high:
            raise argparse.ArgumentTypeError(f"must be in [{low}, {high_text or high}): {text!r}")
        return value

    return parse


def _seed(text: str) -> int:
    """argparse type: a seed (``terramj.util.seeds.check_seed``)."""
    from terramj.util.seeds import SEED_LIMIT

    return _int_in(0, SEED_LIMIT, "2**32")(text)


_nonnegative_int = _int_in(0)


def _duration(text: str) -> float:
    """argparse type: simulated seconds, finite and at least one control step."""
    from terramj.vehicle.rover import CONTROL_PERIOD

    value = _positive_float(text)
    if value < CONTROL_PERIOD:
        raise argparse.ArgumentTypeError(
            f"must be >= {CONTROL_PERIOD} s (one control step): {text!r}"
        )
    return value


def _folder(text: str) -> str:
    """argparse type: a non-empty path."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return text


_positive_int, _positive_float = _positive(int), _positive(float)


def build_parser() -> argparse.ArgumentParser:
    from terramj import __version__

    parser = argparse.ArgumentParser(prog="terramj", description=__doc__)
    parser.add_argument("--version", action="version", version=f"terramj {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    soils = sub.add_parser(
        "soils", help="mobility table of every soil preset for the rover's wheel"
    )
    soils.add_argument(
        "--width",
        type=_positive_float,
        action="append",
        help="wheel width in m (repeatable; default: the rover's 0.15 m)",
    )
    soils.add_argument(
        "--load", type=_positive_float, help="wheel load in N (default: m g / 4 = 147.2 N)"
    )
    soils.set_defaults(func=_cmd_soils)
    bench = sub.add_parser("bench", help="print a JSON object of measured rates")
    bench.set_defaults(func=_cmd_bench)
    pb = sub.add_parser(
        "plan-bench",
        help="CAPSO vs APSO, PSO, pyswarms and OMPL RRT* on "
        "seeded fields; prints a table, writes JSON",
    )
    pb.add_argument(
        "--fields",
        type=_positive_int,
        default=20,
        help="seeded fields of each kind, static and dynamic (default 20)",
    )
    pb.add_argument(
        "--ompl-seconds",
        type=_positive_float,
        default=1.0,
        help="RRT* planning time per field (default 1 s)",
    )
    pb.add_argument(
        "--obstacles",
        type=_positive_int,
        default=8,
        help="static obstacles per field (default 8; above 8 every field is a random layout)",
    )
    pb.add_argument("--out", default="plan_bench.json", help="JSON file to write")
    pb.set_defaults(func=_cmd_plan_bench)
    from terramj.control import CONTROLLERS
    from terramj.physics.soil import PRESETS
    from terramj.vehicle.rover import NOMINAL_SPEED
    from terramj.world.disturbance import DISTURBANCES
    from terramj.world.obstacles import LAYOUTS

    run = sub.add_parser(
        "run", help="the reference scenario end to end: metrics.json, figures and run.mp4"
    )

    def disturbance_option(p):
        p.add_argument(
            "--disturbance",
            type=_choice(list(DISTURBANCES), "disturbance"),
            default="default",
            help="default: 25 N peak lateral push (under half the envelope's limit "
            "on seed_sand); reference: the reference's 150 N; none",
        )

    run.add_argument(
        "--out", required=True, type=_folder, help="output folder (created if missing)"
    )
    run.add_argument(
        "--force", action="store_true", help="replace the results of an earlier run in --out"
    )
    run.add_argument(
        "--soil",
        type=_choice(list(PRESETS), "soil"),
        default="seed_sand",
        metavar="NAME",
        help=f"one of {', '.join(PRESETS)} (default seed_sand)",
    )
    run.add_argument(
        "--controller",
        type=_choice(list(CONTROLLERS), "controller"),
        default="eismc_rbf",
        metavar="NAME",
        help=f"one of {', '.join(CONTROLLERS)} (default eismc_rbf)",
    )
    run.add_argument("--seed", type=_seed, default=0, help="0 to 2**32 - 1 (default 0)")
    run.add_argument(
        "--layout",
        type=_choice(list(LAYOUTS), "layout"),
        default="reference",
        metavar="NAME",
        help=f"one of {', '.join(LAYOUTS)} (default reference)",
    )
    run.add_argument(
        "--duration",
        type=_duration,
        default=None,
        help="simulated seconds (default: until the goal)",
    )
    run.add_argument("--no-video", action="store_true", help="skip run.mp4")
    disturbance_option(run)
    run.add_argument(
        "--speed",
        type=_positive_float,
        default=NOMINAL_SPEED,
        help=f"nominal speed, m/s (default {NOMINAL_SPEED:g})",
    )
    from terramj.physics.terrain import KINDS

    run.add_argument(
        "--terrain",
        type=_choice(["flat", *KINDS], "terrain"),
        default="flat",
        metavar="NAME",
        help=f"flat (default) or procedural {', '.join(KINDS)} from the seed (1 m relief)",
    )
    run.add_argument(
        "--no-governor",
        action="store_true",
        help="follow the polyline on a fixed schedule, re-timed 3 m behind "
        "(the former reference, for comparison)",
    )
    run.add_argument(
        "--video-speed",
        type=_positive_float,
        default=2.0,
        help="playback speed of run.mp4 (default 2: twice real time)",
    )
    run.set_defaults(func=_cmd_run)
    cmp_ = sub.add_parser(
        "compare",
        help="every controller on the same scenario and seeds; "
        "writes comparison.json and comparison.md",
    )
    cmp_.add_argument("--out", required=True, type=_folder, help="output folder")
    cmp_.add_argument(
        "--force", action="store_true", help="replace the results of an earlier comparison in --out"
    )
    from terramj.benchmark.conditions import CONDITIONS, GROUPS, resolve
    from terramj.control import CONTROLLERS

    cmp_.add_argument(
        "--conditions",
        type=_names(None, "condition", resolve),
        default=tuple(CONDITIONS),
        help="comma-separated conditions (default all): " + ", ".join([*CONDITIONS, *GROUPS]),
    )
    cmp_.add_argument(
        "--controllers",
        type=_names(list(CONTROLLERS), "controller"),
        default=tuple(CONTROLLERS),
        help="comma-separated controllers (default all): " + ", ".join(CONTROLLERS),
    )
    cmp_.add_argument(
        "--seeds",
        type=_seed_list,
        default=tuple(range(10)),
        help='seeds, e.g. "0-9" (the default) or "0,3,5"',
    )
    cmp_.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="worker processes (default: the machine's cores)",
    )
    cmp_.add_argument(
        "--backend",
        type=_choice(["ray", "processes"], "backend"),
        default=None,
        help="where the runs go: ray (a local instance, or --address) or processes (a local "
        "pool); default ray where it is installed",
    )
    cmp_.add_argument(
        "--address",
        default=None,
        help="a Ray cluster's address (ray backend), e.g. ray://host:10001",
    )
    cmp_.add_argument("--layout", type=_choice(list(LAYOUTS), "layout"), default="reference")
    cmp_.add_argument(
        "--gains",
        type=_choice(["tuned", "default"], "gains"),
        default="tuned",
        help="tuned (each controller's shipped terramj tune result; the default) or default "
        "(the constructors' gains)",
    )
    cmp_.set_defaults(func=_cmd_compare)
    from terramj.benchmark.tuning import SPACES

    tun = sub.add_parser(
        "tune",
        help="tune a controller's gains on the training seeds (differential evolution, a "
        "fixed budget of objective evaluations); writes the gains as JSON",
    )
    tun.add_argument(
        "controller",
        type=_choice(list(SPACES), "controller"),
        help="one of " + ", ".join(SPACES),
    )
    tun.add_argument(
        "--budget",
        type=_positive_int,
        default=16,
        help="objective evaluations (a multiple of 8, >= 16; default 16: the shipped tunings)",
    )
    from terramj.benchmark.tuning import TRAINING_DURATION, TRAINING_SEEDS

    tun.add_argument(
        "--seeds",
        type=_seed_list,
        default=TRAINING_SEEDS,
        help="training seeds of the nominal condition (default 100-119, the shipped "
        "tunings'; compare evaluates 0-9)",
    )
    tun.add_argument(
        "--duration",
        type=_positive_float,
        default=TRAINING_DURATION,
        help=f"simulated seconds of each training run (default {TRAINING_DURATION:g})",
    )
    tun.add_argument("--out", required=True, help="JSON file to write")
    tun.add_argument("--force", action="store_true", help="replace --out if it exists")
    tun.add_argument(
        "--workers", type=_positive_int, default=None, help="worker processes (default: cores)"
    )
    tun.add_argument(
        "--backend",
        type=_choice(["ray", "processes"], "backend"),
        default=None,
        help="ray (a local instance, or --address) or processes; default ray where installed",
    )
    tun.add_argument("--address", default=None, help="a Ray cluster's address (ray backend)")
    tun.set_defaults(func=_cmd_tune)
    from terramj.singlewheel.trials import CALIBRATION_CSV, RIG_WHEEL

    def data_options(p):
        p.add_argument(
            "--data",
            default=str(CALIBRATION_CSV),
            help="single-wheel trials CSV in the calibration set's columns "
            "(default: the shipped calibration set)",
        )
        p.add_argument(
            "--wheel-radius",
            type=_positive_float,
            default=RIG_WHEEL.radius,
            help=f"m (default {RIG_WHEEL.radius}, the calibration rig's wheel)",
        )
        p.add_argument(
            "--wheel-width",
            type=_positive_float,
            default=RIG_WHEEL.width,
            help=f"m (default {RIG_WHEEL.width})",
        )

    cal = sub.add_parser(
        "calibrate",
        help="fit the soil's free parameters to single-wheel "
        "trials; writes the fit, residuals, uncertainty",
    )
    data_options(cal)
    cal.add_argument("--out", required=True, help="JSON file to write")
    cal.add_argument(
        "--generations",
        type=_nonnegative_int,
        default=100,
        help="generations of the global stage (differential evolution; "
        "0: least squares from the start soil only; default 100)",
    )
    cal.add_argument(
        "--max-evaluations",
        type=_positive_int,
        default=500,
        help="evaluations of the least-squares refinement (default 500)",
    )
    cal.add_argument("--seed", type=_seed, default=0, help="seed of the global stage (default 0)")
    cal.set_defaults(func=_cmd_calibrate)
    val = sub.add_parser(
        "validate",
        help="predict every row of a single-wheel CSV with a "
        "fixed soil (never fits); validation.json, figures",
    )
    data_options(val)
    val.add_argument("--soil", type=_choice(list(PRESETS), "soil"), default="cmu_sand")
    val.add_argument(
        "--out", required=True, type=_folder, help="output folder (created if missing)"
    )
    val.add_argument(
        "--force", action="store_true", help="replace the results of an earlier validation in --out"
    )
    val.set_defaults(func=_cmd_validate)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as an interruption (exit status 143 instead of 130)."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _interruption(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM behind ``exc``: a signal handler's exception raised while a
    numba dispatcher was returning reaches Python as a SystemError caused by it."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _interrupted_status(exc: KeyboardInterrupt) -> int:
    return 143 if isinstance(exc, Terminated) else 130


def main(argv=None) -> int:
    import signal
    import threading

    args = build_parser().parse_args(argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return args.func(args)
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stderr.close()
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
