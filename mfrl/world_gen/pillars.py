"""Pillar forests: upright cylinders of several sizes, some of them in hedgerows.

A few hedgerows (lines of touching thin pillars) go down first, then single pillars over one cell
(radius 0.25 to 0.45 m) and thick ones over a 2 x 2 block (0.75 to 0.95 m, centred on the block's
corner) until about a fifth to a quarter of the cells are covered. A pillar that would cut any
free cell off from the start is left out, so the forest has no closed pockets; a hedgerow gets a
gap there. Start in the south-west corner, goal north-east.
"""

from __future__ import annotations

from mfrl.world_gen.layout import Cell, Layout, Pillar
from mfrl.world_gen.rand import Rand

__all__ = ["build"]


def build(width: int, height: int, rng: Rand) -> Layout:
    layout = Layout(width, height, (0, 0), (width - 1, height - 1))
    blocked = layout.blocked()
    keep_free = {layout.start, layout.goal}

    def place(cells: tuple[Cell, ...], radius_cm: int) -> bool:
        if any(not layout.inside(c) or c in keep_free or blocked[layout.index(c)] for c in cells):
            return False
        trial = blocked.copy()
        for c in cells:
            trial[layout.index(c)] = True
        if not layout.connected(trial):
            return False
        blocked[:] = trial
        layout.pillars.append(Pillar(cells, radius_cm))
        return True

    for _ in range(rng.randint(1, 2 + (max(width, height) > 21))):
        east = rng.random() < 0.5
        span = width if east else height
        n = rng.randint(span // 4, span // 2)
        x, y = rng.randint(0, width - 1), rng.randint(0, height - 1)
        for k in range(n):
            place(((x + k, y) if east else (x, y + k),), 45)
    target = rng.randint(20, 26) * width * height // 100
    for _ in range(8 * target):
        if blocked.count(True) >= target:
            break
        x, y = rng.randint(0, width - 1), rng.randint(0, height - 1)
        if rng.random() < 0.25:
            place(((x, y), (x + 1, y), (x, y + 1), (x + 1, y + 1)), 5 * rng.randint(15, 19))
        else:
            place(((x, y),), 5 * rng.randint(5, 9))
    return layout
