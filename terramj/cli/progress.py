"""The one progress bar of every long command (``run``, ``compare``, ``tune``)."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """A progress bar on stderr that never goes backward: ``bar(done, total)``.

    On a terminal it redraws one line; elsewhere (a log file, CI) it writes a line at each
    tenth, so that logs are not flooded with carriage returns. With a ``unit`` ("runs") it
    counts them (``3/12 runs``), with the time left, and off a terminal writes a line for
    every one that finishes.
    """

    def __init__(self, label: str, stream=None, width: int = 30, unit: str | None = None):
        self.label, self.stream, self.width, self.unit = label, stream or sys.stderr, width, unit
        self.start = time.perf_counter()
        self.fraction = 0.0
        self._shown = None
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done: float, total: float) -> None:
        fraction = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        if fraction < self.fraction:
            return
        self.fraction = fraction
        if self.unit is not None:
            step = (int(done), int(100 * fraction) if self._tty else None)
        else:
            step = int(100 * fraction) if self._tty else 10 * int(10 * fraction)
        if step == self._shown:
            return
        self._shown = step
        filled = int(self.width * fraction)
        elapsed = time.perf_counter() - self.start
        line = f"{self.label:<10} [{'#' * filled}{'.' * (self.width - filled)}] "
        if self.unit is not None:
            left = elapsed / done * (total - done) if done else float("nan")
            line += f"{int(done)}/{int(total)} {self.unit}, {elapsed:.0f} s, {left:.0f} s left"
        else:
            line += f"{int(100 * fraction):3d}% {elapsed:5.1f} s"
        self.stream.write(f"\r{line}" if self._tty else f"{line}\n")
        self.stream.flush()

    def close(self) -> None:
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()
