"""terramj command line: ``terramj COMMAND`` (also ``python -m terramj``).

One module per command family, its parser beside its handler: :mod:`.run` (run),
:mod:`.benchmark` (compare, tune), :mod:`.singlewheel` (calibrate, validate), :mod:`.info`
(soils, bench, plan-bench); the argument types in :mod:`.args`, the exit statuses and
messages in :mod:`.outcomes`, the progress bar in :mod:`.progress`.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from terramj.cli import benchmark, info, run, singlewheel
from terramj.cli.outcomes import on_sigterm

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    from terramj import __version__

    parser = argparse.ArgumentParser(prog="terramj", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=f"terramj {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    info.add_parsers(sub)
    run.add_parser(sub)
    benchmark.add_parsers(sub)
    singlewheel.add_parsers(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        return args.func(args)
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stderr.close()
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
