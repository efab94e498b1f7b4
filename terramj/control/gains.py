"""A controller's tunable gain and its range (docs/model.md T2): each controller class lists
its documented gains in ``GAINS``, and ``terramj tune`` searches their unit cube."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Gain"]


@dataclasses.dataclass(frozen=True)
class Gain:
    """A tuned gain: the constructor keyword, its bounds, log-scaled or not, and whether the
    keyword takes one value per channel (v_x, r): then both get the tuned value."""

    name: str
    low: float
    high: float
    log: bool = False
    pair: bool = False

    def value(self, u: float):
        """The gain at u in [0, 1]."""
        if self.log:
            x = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            x = self.low + u * (self.high - self.low)
        return (x, x) if self.pair else x

    def unit(self, x) -> float:
        """u in [0, 1] of the gain x (a pair: its first channel)."""
        x = float(x[0] if isinstance(x, (tuple, list, np.ndarray)) else x)
        if self.log:
            u = (math.log(x) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        else:
            u = (x - self.low) / (self.high - self.low)
        return min(max(u, 0.0), 1.0)
