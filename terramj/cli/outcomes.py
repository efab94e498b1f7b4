"""How a command ends: its exit status and its one line on stderr (README, "When something
goes wrong").

  * 0: done, the outputs complete;
  * 1 (``FAILED``): the job ran and failed (a RuntimeError the user can act on, a failed
    write); nothing claims success;
  * 2 (``REFUSED``): refused before any work (bad arguments, an output it may not use);
  * 130 / 143: interrupted by Ctrl-C / SIGTERM (handled as an interruption).
"""

from __future__ import annotations

import pathlib
import sys

from terramj.util.interrupts import interruption

__all__ = [
    "DONE",
    "FAILED",
    "REFUSED",
    "Terminated",
    "on_sigterm",
    "interruption",
    "interrupted_status",
    "say",
    "in_folder",
    "output_file",
]

DONE, FAILED, REFUSED = 0, 1, 2


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as an interruption (exit status 143 instead of 130)."""


def on_sigterm(signum, frame):
    raise Terminated()


def interrupted_status(exc: KeyboardInterrupt) -> int:
    return 143 if isinstance(exc, Terminated) else 130


def say(command: str, message: str, status: int) -> int:
    """``terramj COMMAND: message`` on stderr; returns ``status``."""
    print(f"terramj {command}: {message}", file=sys.stderr)
    return status


def in_folder(
    args, command, outputs, job, interrupted="its results were not written", keep=(), hint=""
) -> int:
    """Run ``job(folder)`` in the claimed --out folder; the exit status of every outcome:
    2 for a folder it may not use, 1 for a failure (RuntimeError, a failed write), 130 / 143
    for an interruption (``interrupted``: what it left, a text or a function giving one).
    ``keep`` and ``hint``: as ``outdir.claim``'s."""
    from terramj.util.outdir import FolderError, claim, write_error_reason

    try:
        force = getattr(args, "force", False)
        with claim(args.out, outputs, force=force, keep=keep, hint=hint) as out:
            return job(out)
    except FolderError as exc:
        return say(command, str(exc), REFUSED)
    except RuntimeError as exc:
        return say(command, str(exc), FAILED)
    except (KeyboardInterrupt, SystemError) as exc:  # SystemError: inside a compiled kernel
        signal = interruption(exc)
        if signal is None:
            raise
        print(file=sys.stderr)
        left = interrupted() if callable(interrupted) else interrupted
        return say(command, f"interrupted; {left}", interrupted_status(signal))
    except OSError as exc:
        return say(command, f"writing into {args.out} failed: {write_error_reason(exc)}", FAILED)


def output_file(path, command):
    """``path`` as a Path if a file can be written there, else None after a message."""
    out = pathlib.Path(path)
    if not out.parent.exists() or out.is_dir():
        say(command, f"cannot write {out} (no such folder, or it is a folder)", REFUSED)
        return None
    return out
