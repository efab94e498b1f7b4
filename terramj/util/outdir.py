"""Output folders of the commands: claimed by one job at a time, written atomically.

``claim(folder, outputs, force)`` makes the folder, takes its lock file (``.terramj.lock``,
holding the owner's pid: a lock whose process is gone is stale and taken over, so a crashed
run never leaves a folder stuck), and refuses a folder that already holds results of an
earlier job unless ``force`` (which then removes them first, so that nothing old is left
beside the new results). ``atomic_path(path)`` gives the temporary name a file is written
under before ``os.replace`` moves it into place.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import os
import pathlib

__all__ = ["FolderError", "claim", "atomic_path", "write_atomic", "write_error_reason", "LOCK_NAME"]

LOCK_NAME = ".terramj.lock"


class FolderError(Exception):
    """The folder cannot be used (message says why and what to do); exit status 2."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _take_lock(lock: pathlib.Path) -> None:
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                owner = int(lock.read_text().strip() or "0")
            except (OSError, ValueError):
                owner = 0
            if owner and owner != os.getpid() and _alive(owner):
                raise FolderError(
                    f"{lock.parent} is in use by another terramj job (pid "
                    f"{owner}); wait for it or choose another --out"
                ) from None
            lock.unlink(missing_ok=True)  # stale: its process is gone
            continue
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return
    raise FolderError(f"cannot take the lock {lock}")


@contextlib.contextmanager
def claim(folder, outputs, force: bool = False, keep=(), hint: str = ""):
    """Context manager: the claimed folder (a Path) for the duration of a job.

    ``outputs``: glob patterns of the files the job writes (e.g. ``metrics.json``, ``*.png``);
    ``keep``: those of them an earlier, interrupted job left for this one to resume (neither
    refused nor removed); ``hint``: what else the refusal can suggest (e.g. "--resume").
    """
    out = pathlib.Path(folder)
    if out.exists() and not out.is_dir():
        raise FolderError(f"{out} is a file, not a folder; choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FolderError(f"cannot create {out}: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK):
        raise FolderError(f"cannot write to {out}")
    lock = out / LOCK_NAME
    _take_lock(lock)
    try:
        old = sorted(
            p
            for p in out.iterdir()
            if p.is_file()
            and any(fnmatch.fnmatch(p.name, g) for g in outputs)
            and not any(fnmatch.fnmatch(p.name, g) for g in keep)
        )
        if old and not force:
            names = ", ".join(p.name for p in old[:4]) + (" ..." if len(old) > 4 else "")
            raise FolderError(
                f"{out} holds results of an earlier run ({names}); {hint}pass --force "
                "to replace them, or choose another --out"
            )
        for p in old:
            p.unlink()
        for p in out.glob(".*.part*"):  # leftovers of an interrupted write
            p.unlink()
        yield out
    finally:
        lock.unlink(missing_ok=True)


def atomic_path(path) -> pathlib.Path:
    """The temporary name ``path`` is written under (same folder, hidden, per process)."""
    path = pathlib.Path(path)
    return path.with_name(f".{path.stem}.part{os.getpid()}{path.suffix}")


def write_atomic(path, write) -> None:
    """``write(tmp)`` to the temporary name of ``path``, then move it into place. If ``write``
    fails, the temporary file is removed and ``path`` keeps what it held before."""
    path = pathlib.Path(path)
    tmp = atomic_path(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_error_reason(exc: OSError) -> str:
    """What a failed write's OSError means, in words: "the disk is full" for a full disk or
    quota, else the system's reason."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return "the disk is full"
    return exc.strerror or str(exc) or type(exc).__name__
