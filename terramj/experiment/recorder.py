"""The closed loop's log."""

from __future__ import annotations

import numpy as np

__all__ = ["Recorder"]


class Recorder:
    """The closed loop's log: one :meth:`record` per control step, named values; the same
    names at every step (a missing or new name is an error, not a ragged log)."""

    def __init__(self):
        self._columns: dict[str, list] = {}

    def record(self, **values) -> None:
        if self._columns and values.keys() != self._columns.keys():
            raise ValueError(f"the log's names changed: {sorted(set(values) ^ set(self._columns))}")
        for name, value in values.items():
            self._columns.setdefault(name, []).append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        """Each name's values stacked over the steps."""
        return {name: np.asarray(column) for name, column in self._columns.items()}
