"""Long corridors: one corridor that winds back and forth across the arena.

Walls one cell thick run almost the whole length of the arena, each with a gap one or two cells
wide at alternate ends, so the corridors between them (one to three cells wide) join into a
single switchback. Wide corridors get baffles: stubs from one side that leave one cell to pass.
The corridors run east-west or north-south (seeded); the start is at the dead end of the first
corridor, the goal at the far end of the last.
"""

from __future__ import annotations

from collections.abc import Callable

from mfrl.world_gen.layout import Cell, Layout, split_bands
from mfrl.world_gen.rand import Rand

__all__ = ["build"]


def build(width: int, height: int, rng: Rand) -> Layout:
    along_x = rng.random() < 0.5
    length, across = (width, height) if along_x else (height, width)
    fewest = -(-(across + 1) // 4)
    bands = split_bands(across, rng, 3, (fewest, fewest + 2))

    def cell(t: int, a: int) -> Cell:
        return (t, a) if along_x else (a, t)

    walls: dict[Cell, int] = {}
    first_side = rng.randint(0, 1)
    sides = [(first_side + i) % 2 for i in range(len(bands) - 1)]
    for (a0, aw), side in zip(bands, sides, strict=False):
        gap_w, offset = rng.randint(1, 2), rng.randint(0, 1)
        gap = (
            range(offset, offset + gap_w)
            if side == 0
            else range(length - offset - gap_w, length - offset)
        )
        for t in range(length):
            if t not in gap:
                walls[cell(t, a0 + aw)] = 0
    for a0, aw in bands:
        if aw >= 2:
            _baffles(walls, cell, length, a0, aw, rng)
    start_t = length - 1 if sides[0] == 0 else 0
    goal_t = length - 1 if sides[-1] == 0 else 0
    a_last = bands[-1][0] + bands[-1][1] - 1
    return Layout(width, height, cell(start_t, 0), cell(goal_t, a_last), walls)


def _baffles(
    walls: dict[Cell, int],
    cell: Callable[[int, int], Cell],
    length: int,
    a0: int,
    aw: int,
    rng: Rand,
) -> None:
    """Stubs across a corridor ``aw`` cells wide from cell ``a0``, each from one side and
    leaving one cell to pass, never beside another stub or near the corridor's ends."""
    used: set[int] = set()
    for _ in range(rng.randint(0, length // 7)):
        t = rng.randint(4, length - 5)
        if used & {t - 1, t, t + 1}:
            continue
        used.add(t)
        stub = range(a0, a0 + aw - 1) if rng.random() < 0.5 else range(a0 + 1, a0 + aw)
        for a in stub:
            walls[cell(t, a)] = 0
