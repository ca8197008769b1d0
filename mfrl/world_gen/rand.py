"""Seeded randomness that gives the same numbers on every Python version.

Only ``random.Random(seed).random()`` is guaranteed to repeat across Python releases (``randint``,
``choice`` and ``shuffle`` have changed before), so every draw here is built on it: a scene
generated with one seed is the same file on any machine.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from typing import TypeVar

__all__ = ["Rand"]

T = TypeVar("T")


class Rand:
    """Integer draws, choices and shuffles from ``random.Random(seed).random()`` alone."""

    def __init__(self, seed: int):
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        self._random = random.Random(seed).random

    def random(self) -> float:
        """A float in [0, 1)."""
        return self._random()

    def randint(self, a: int, b: int) -> int:
        """An integer in ``[a, b]`` (both ends included)."""
        if b < a:
            raise ValueError(f"empty range [{a}, {b}]")
        return a + min(int(self._random() * (b - a + 1)), b - a)

    def choice(self, items: Sequence[T]) -> T:
        return items[self.randint(0, len(items) - 1)]

    def shuffle(self, items: list[T]) -> None:
        """Shuffle ``items`` in place (Fisher-Yates)."""
        for i in range(len(items) - 1, 0, -1):
            j = self.randint(0, i)
            items[i], items[j] = items[j], items[i]
