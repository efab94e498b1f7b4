"""What a long sweep has finished, kept as it finishes: one JSON line per task (its
arguments and its result), appended and flushed to disk the moment the task is done. An
interrupted ``compare`` or ``tune`` leaves its journal; ``--resume`` reads it back and runs
only what is missing, so the resumed result equals an uninterrupted one (the runs are
seeded and deterministic; their timings aside)."""

from __future__ import annotations

import json
import os
import pathlib

__all__ = ["Journal"]


class Journal:
    """The finished tasks of a sweep in ``path`` (JSON lines): ``done`` maps each task's
    :meth:`key` to its result. ``resume`` reads what the file holds (a last line cut short
    by the interruption is ignored); otherwise the file starts empty."""

    def __init__(self, path, resume: bool = False):
        self.path = pathlib.Path(path)
        if resume and self.path.exists():
            text = self.path.read_text()
            if not text.endswith("\n"):  # a last line cut short: the next one starts afresh
                self.path.write_text(text[: text.rfind("\n") + 1])
            self.done = self._entries(text)
        else:
            self.done = {}
            self.path.write_text("")
        self.resumed = len(self.done)

    @staticmethod
    def _entries(text: str) -> dict[str, object]:
        """The complete entries of a journal's text, by key."""
        done = {}
        for line in text.splitlines():
            try:
                entry = json.loads(line)
                done[entry["key"]] = entry["result"]
            except (ValueError, KeyError, TypeError):
                continue  # a line the interruption cut short
        return done

    def kept(self) -> int:
        """How many finished tasks the file holds: what ``--resume`` will find. After an
        interruption this is the count to report, not ``len(done)``: the signal may land
        between a line's write and its entry in ``done``."""
        return len(self._entries(self.path.read_text())) if self.path.exists() else 0

    @staticmethod
    def key(task) -> str:
        """A task's identity: its arguments as canonical JSON."""
        return json.dumps(task, sort_keys=True, separators=(",", ":"), allow_nan=False)

    def add(self, task, result) -> None:
        """Record ``result`` of ``task`` on disk now."""
        key = self.key(task)
        line = json.dumps({"key": key, "result": result}, allow_nan=False)
        with open(self.path, "a") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.done[key] = result

    def remove(self) -> None:
        """The sweep is complete: its result holds everything the journal did."""
        self.path.unlink(missing_ok=True)
