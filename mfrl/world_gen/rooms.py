"""Rooms and doors: the arena divided again and again by walls, each wall with one door.

Recursive division: a region at least ``2 * MIN_ROOM + 1`` cells across (the longer way first)
is split by a wall one cell thick with a door one or two cells wide, never where the wall's end
would stand in an older wall's door; regions stop splitting at random once small. The rooms form
a tree, so a few more doors are cut to give some rooms a second way in. Start in the south-west
corner, goal north-east.
"""

from __future__ import annotations

from mfrl.world_gen.layout import Cell, Layout
from mfrl.world_gen.rand import Rand

__all__ = ["build"]

#: Fewest free cells across a room.
MIN_ROOM = 3
#: A region of at most this many cells stops splitting with probability STOP.
SMALL, STOP = 40, 0.35


def build(width: int, height: int, rng: Rand) -> Layout:
    layout = Layout(width, height, (0, 0), (width - 1, height - 1))
    walls = layout.walls

    def is_door(c: Cell) -> bool:
        return layout.inside(c) and c not in walls

    def divide(x0: int, y0: int, x1: int, y1: int) -> None:
        w, h = x1 - x0 + 1, y1 - y0 + 1
        can_v, can_h = w >= 2 * MIN_ROOM + 1, h >= 2 * MIN_ROOM + 1
        if not (can_v or can_h) or (w * h <= SMALL and rng.random() < STOP):
            return
        vertical = can_v and (not can_h or w > h or (w == h and rng.random() < 0.5))
        if vertical:
            lines = [
                x
                for x in range(x0 + MIN_ROOM, x1 - MIN_ROOM + 1)
                if not is_door((x, y0 - 1)) and not is_door((x, y1 + 1))
            ]
        else:
            lines = [
                y
                for y in range(y0 + MIN_ROOM, y1 - MIN_ROOM + 1)
                if not is_door((x0 - 1, y)) and not is_door((x1 + 1, y))
            ]
        if not lines:
            return
        at = rng.choice(lines)
        lo, hi = (y0, y1) if vertical else (x0, x1)
        door_w = 2 if hi - lo >= 5 and rng.random() < 0.4 else 1
        door = rng.randint(lo, hi - door_w + 1)
        for t in range(lo, hi + 1):
            if not door <= t < door + door_w:
                walls[(at, t) if vertical else (t, at)] = 0
        if vertical:
            divide(x0, y0, at - 1, y1)
            divide(at + 1, y0, x1, y1)
        else:
            divide(x0, y0, x1, at - 1)
            divide(x0, at + 1, x1, y1)

    divide(0, 0, width - 1, height - 1)
    _extra_doors(layout, rng)
    return layout


def _extra_doors(layout: Layout, rng: Rand) -> None:
    """Cut one to three doors through walls between two free cells (never at a wall's end)."""
    walls = layout.walls

    def free(c: Cell) -> bool:
        return layout.inside(c) and c not in walls

    spots = sorted(
        (x, y)
        for x, y in walls
        if (free((x - 1, y)) and free((x + 1, y)) and (x, y - 1) in walls and (x, y + 1) in walls)
        or (free((x, y - 1)) and free((x, y + 1)) and (x - 1, y) in walls and (x + 1, y) in walls)
    )
    rng.shuffle(spots)
    for c in spots[: rng.randint(1, 3)]:
        del walls[c]
