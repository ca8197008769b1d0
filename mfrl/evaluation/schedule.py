"""When a learning-curve point is measured: a count of top-rung samples at which to evaluate.

``every K`` (``eval.curve = "every"``): at K, 2K, 3K, ... top-rung samples. ``protocol``: at 0
(before learning, and again when the learner first enters the top rung, so the curve starts with
what the lower rungs alone taught), at every count up to ``dense``, then ``per_decade`` points per
factor of ten, log-spaced and rounded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Schedule:
    """A learning-curve schedule: ``kind`` is ``"every"`` or ``"protocol"``."""

    kind: str
    every: int = 0
    dense: int = 50
    per_decade: int = 10

    def first(self) -> int:
        """The first count measured."""
        return 0 if self.kind == "protocol" else self.every

    def next_after(self, n: int) -> int:
        """The smallest scheduled count above ``n``."""
        if self.kind != "protocol":
            return (n // self.every + 1) * self.every
        if n < self.dense:
            return n + 1
        k = math.floor(self.per_decade * math.log10(max(n, 1) / self.dense))
        while True:
            x = round(self.dense * 10 ** (k / self.per_decade))
            if x > n:
                return x
            k += 1

    def points(self, limit: int) -> list[int]:
        """Every scheduled count up to ``limit`` (inclusive)."""
        out, n = [], self.first()
        while n <= limit:
            out.append(n)
            n = self.next_after(n)
        return out
