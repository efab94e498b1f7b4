"""``terramj calibrate`` (fit a soil to single-wheel trials) and ``terramj validate``
(predict them with a fixed soil; never fits)."""

from __future__ import annotations

import json
import pathlib

from terramj.cli import args as types
from terramj.cli.outcomes import DONE, REFUSED, in_folder, output_file, say

__all__ = ["add_parsers"]


def add_parsers(sub) -> None:
    from terramj.physics.soil import PRESETS
    from terramj.singlewheel.calibration import FREE_PARAMETERS

    cal = sub.add_parser(
        "calibrate",
        help="fit the soil's free parameters to single-wheel "
        "trials; writes the fit, residuals, uncertainty",
    )
    types.data_options(cal)
    cal.add_argument("--out", required=True, help="JSON file to write")
    cal.add_argument(
        "--generations",
        type=types.nonnegative_int,
        default=100,
        help="generations of the global stage (differential evolution; "
        "0: least squares from the start soil only; default 100)",
    )
    cal.add_argument(
        "--max-evaluations",
        type=types.positive_int,
        default=500,
        help="evaluations of the least-squares refinement (default 500)",
    )
    cal.add_argument(
        "--seed", type=types.seed, default=0, help="seed of the global stage (default 0)"
    )
    cal.add_argument(
        "--cv",
        action="store_true",
        help="leave-one-slip-angle-out cross-validation: fit without each angle, predict it; "
        "writes and prints each left-out angle's errors, their mean, the worst and the "
        "interior angles' mean",
    )
    cal.add_argument(
        "--workers",
        type=types.positive_int,
        default=None,
        help="processes for the --cv folds (default: the machine's cores)",
    )
    cal.add_argument(
        "--start",
        type=types.choice(list(PRESETS), "soil"),
        default=None,
        help="a preset to start from, its parameters outside the fit kept (default: the "
        "calibration set's documented start)",
    )
    cal.add_argument(
        "--by-angle",
        type=types.choice(FREE_PARAMETERS, "free parameter"),
        action="append",
        default=[],
        metavar="PARAMETER",
        help="a free parameter that takes a value of its own at each slip angle, the others "
        "shared (repeatable; a diagnostic: which term the angle asks to change)",
    )
    cal.set_defaults(func=_cmd_calibrate)
    val = sub.add_parser(
        "validate",
        help="predict every row of a single-wheel CSV with a "
        "fixed soil (never fits); validation.json, figures",
    )
    types.data_options(val)
    val.add_argument("--soil", type=types.choice(list(PRESETS), "soil"), default="cmu_sand")
    val.add_argument(
        "--out", required=True, type=types.folder, help="output folder (created if missing)"
    )
    val.add_argument(
        "--force", action="store_true", help="replace the results of an earlier validation in --out"
    )
    val.set_defaults(func=_cmd_validate)


def _data_and_wheel(args, command):
    """(trials, wheel) from --data, --wheel-radius, --wheel-width; None after a message."""
    from terramj.physics.terramechanics import Wheel
    from terramj.singlewheel import trials as sw

    try:
        trials = sw.load_trials(args.data)
        wheel = Wheel(args.wheel_radius, args.wheel_width)
    except ValueError as exc:
        say(command, str(exc), REFUSED)
        return None
    return trials, wheel


def _cmd_calibrate(args) -> int:
    out = output_file(args.out, "calibrate")
    if out is None:
        return REFUSED
    loaded = _data_and_wheel(args, "calibrate")
    if loaded is None:
        return REFUSED
    from terramj.physics.soil import PRESETS
    from terramj.singlewheel.calibration import FREE_PARAMETERS, START, calibrate
    from terramj.util.outdir import write_atomic

    trials, wheel = loaded
    start = START if args.start is None else PRESETS[args.start]
    if args.cv:
        if args.by_angle:
            return say("calibrate", "--by-angle fits every angle: it has no --cv", REFUSED)
        return _cross_validate(args, out, trials, wheel, start)
    try:
        result = calibrate(
            trials,
            wheel,
            start,
            FREE_PARAMETERS,
            generations=args.generations,
            max_evaluations=args.max_evaluations,
            seed=args.seed,
            by_angle=args.by_angle,
        )
    except ValueError as exc:  # a set that cannot identify the free parameters
        return say("calibrate", f"{args.data}: {exc}", REFUSED)
    document = result.as_dict()
    document["start"] = start.name
    document["data"] = _data_name(args)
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
    return DONE


def _data_name(args) -> str:
    from terramj.singlewheel.trials import CALIBRATION_CSV

    shipped = pathlib.Path(args.data).resolve() == CALIBRATION_CSV
    return "terramj/data/single_wheel/calibration.csv" if shipped else str(args.data)


def _cross_validate(args, out, trials, wheel, start) -> int:
    from terramj.singlewheel.cross_validation import cross_validate, format_folds
    from terramj.util.outdir import write_atomic

    try:
        document = cross_validate(
            trials,
            wheel,
            start,
            generations=args.generations,
            max_evaluations=args.max_evaluations,
            seed=args.seed,
            workers=args.workers,
        )
    except ValueError as exc:  # too few slip angles, or a fold that cannot identify them
        return say("calibrate", f"{args.data}: {exc}", REFUSED)
    document["start"] = start.name
    document["data"] = _data_name(args)
    document["wheel"] = {"radius_m": wheel.radius, "width_m": wheel.width}
    document["generations"], document["max_evaluations"] = args.generations, args.max_evaluations
    document["seed"] = args.seed
    write_atomic(out, lambda p: p.write_text(json.dumps(document, indent=1, allow_nan=False)))
    print(format_folds(document))
    print(f"wrote {out}")
    return DONE


def _cmd_validate(args) -> int:
    loaded = _data_and_wheel(args, "validate")
    if loaded is None:
        return REFUSED
    from terramj.physics.soil import PRESETS
    from terramj.singlewheel.validation import format_summary, validate, write_validation

    trials, wheel = loaded
    soil = PRESETS[args.soil]

    def job(out):
        document = validate(trials, soil, wheel)
        written = write_validation(out, document, soil, wheel, trials)
        print(format_summary(document["summary"]))
        print("wrote " + ", ".join(str(p) for p in written))
        return DONE

    return in_folder(args, "validate", ("validation.json", "validation_*.png"), job)
