"""argparse types and the option groups several commands share. A bad value is refused by
argparse with ``argument --X: ...`` and exit status 2, before any work."""

from __future__ import annotations

import argparse
import math

from terramj.util.names import unknown_name
from terramj.util.seeds import SEED_LIMIT

__all__ = [
    "choice",
    "name_option",
    "names",
    "positive_int",
    "positive_float",
    "nonnegative_int",
    "seed",
    "seed_list",
    "duration",
    "speed",
    "budget",
    "folder",
    "backend_options",
    "data_options",
]


def choice(valid, what):
    """argparse type: one of ``valid``."""

    def parse(text):
        if text not in valid:
            raise argparse.ArgumentTypeError(unknown_name(what, text, valid))
        return text

    return parse


def name_option(parser, flag: str, valid, default: str) -> None:
    """``flag`` NAME: one of ``valid`` (the flag's name is what it is: --soil, a soil)."""
    what = flag.lstrip("-")
    parser.add_argument(
        flag,
        type=choice(list(valid), what),
        default=default,
        metavar="NAME",
        help=f"one of {', '.join(valid)} (default {default})",
    )


def names(valid, what, resolve=None):
    """argparse type: a comma-separated list of names from ``valid`` (``resolve`` expands
    and checks them instead, raising ValueError)."""

    def parse(text):
        given = [n.strip() for n in text.split(",") if n.strip()]
        if not given:
            raise argparse.ArgumentTypeError(f"no {what} given")
        if resolve is not None:
            try:
                return resolve(given)
            except ValueError as exc:
                raise argparse.ArgumentTypeError(str(exc)) from None
        return tuple(dict.fromkeys(choice(valid, what)(n) for n in given))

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


positive_int, positive_float = _positive(int), _positive(float)
nonnegative_int = _int_in(0)
#: argparse type: a seed (the range of ``terramj.util.seeds.check_seed``).
seed = _int_in(0, SEED_LIMIT, "2**32")


def seed_list(text: str) -> tuple[int, ...]:
    """argparse type: seeds as "0-9", "0,3,5" or a mix ("0-4,7")."""
    seeds = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        first = seed(lo)
        last = seed(hi) if sep else first
        if last < first:
            raise argparse.ArgumentTypeError(f"empty seed range: {part!r}")
        seeds.extend(range(first, last + 1))
    if not seeds:
        raise argparse.ArgumentTypeError(f"no seeds in {text!r}")
    return tuple(dict.fromkeys(seeds))


def duration(text: str) -> float:
    """argparse type: simulated seconds, finite and at least one control step."""
    from terramj.vehicle.rover import CONTROL_PERIOD

    value = positive_float(text)
    if value < CONTROL_PERIOD:
        raise argparse.ArgumentTypeError(
            f"must be >= {CONTROL_PERIOD} s (one control step): {text!r}"
        )
    return value


def speed(text: str) -> float:
    """argparse type: a travel speed (m/s) > 0 and below the rover's top speed."""
    from terramj.vehicle.rover import ROVER

    try:
        return ROVER.check_speed(positive_float(text))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def budget(text: str) -> int:
    """argparse type: a tuning budget (``tuning.check_budget``'s one rule)."""
    from terramj.benchmark.tuning import check_budget

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    try:
        check_budget(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return value


def folder(text: str) -> str:
    """argparse type: a non-empty path."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    return text


def backend_options(parser, what: str = "the runs") -> None:
    """--workers, --backend and --address of the benchmark's executor."""
    from terramj.benchmark.executor import BACKENDS

    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes (default: the machine's cores)",
    )
    parser.add_argument(
        "--backend",
        type=choice(BACKENDS, "backend"),
        default=None,
        help=f"where {what} go: ray (a local instance, or --address) or processes (a local "
        "pool); default ray where it is installed",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="a Ray cluster's address (ray backend), e.g. ray://host:10001",
    )


def data_options(parser) -> None:
    """--data, --wheel-radius and --wheel-width of the single-wheel commands."""
    from terramj.singlewheel.trials import CALIBRATION_CSV, RIG_WHEEL

    parser.add_argument(
        "--data",
        default=str(CALIBRATION_CSV),
        help="single-wheel trials CSV in the calibration set's columns "
        "(default: the shipped calibration set)",
    )
    parser.add_argument(
        "--wheel-radius",
        type=positive_float,
        default=RIG_WHEEL.radius,
        help=f"m (default {RIG_WHEEL.radius}, the calibration rig's wheel)",
    )
    parser.add_argument(
        "--wheel-width",
        type=positive_float,
        default=RIG_WHEEL.width,
        help=f"m (default {RIG_WHEEL.width})",
    )
