"""Interrupts: the Ctrl-C or SIGTERM behind an exception, wherever it surfaced."""

from __future__ import annotations

__all__ = ["interruption"]


def interruption(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM (a ``KeyboardInterrupt``) behind ``exc``, following its causes
    and contexts, or None: a signal handler's exception raised while a numba dispatcher was
    returning reaches Python as a SystemError caused by it, and Ray may raise its own error
    after a signal stopped its core."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None
