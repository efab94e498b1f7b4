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
from terramj.cli.outcomes import FAILED, on_sigterm, say
from terramj.util.outdir import write_error_reason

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
    if sys.stdout is None:  # started with its standard output closed
        return say(args.command, "standard output is closed; nothing could be printed", FAILED)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, on_sigterm)
    stdout = sys.stdout = _Watched(sys.stdout)
    try:
        status = args.func(args)
        sys.stdout.flush()  # a full output fails here, not at the exit
        return status
    except BrokenPipeError:  # e.g. piped into `head`
        _drop_stdout()
        return 0
    except OSError as exc:  # standard output on a full disk (or /dev/full)
        if not stdout.failed:
            raise
        _drop_stdout()
        reason = write_error_reason(exc)
        return say(args.command, f"writing to standard output failed: {reason}", FAILED)
    finally:
        sys.stdout = stdout._stream
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _Watched:
    """Standard output that notes when writing to it fails (a full disk, /dev/full)."""

    def __init__(self, stream):
        self._stream, self.failed = stream, False

    def write(self, text):
        try:
            return self._stream.write(text)
        except OSError:
            self.failed = True
            raise

    def flush(self):
        try:
            self._stream.flush()
        except OSError:
            self.failed = True
            raise

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _drop_stdout() -> None:
    """Point standard output at /dev/null: the interpreter's last flush at exit then has
    nothing to fail on (no "Exception ignored" on the terminal)."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
