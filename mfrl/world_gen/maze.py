"""Mazes: passages one or two cells wide between walls one cell thick, with a few loops.

The passages form a lattice of bands (:func:`split_bands` across x and across y); a seeded
depth-first search carves a perfect maze through the lattice, then a few more walls are knocked
through so that some places have two ways in. Start in the south-west corner, goal north-east.
"""

from __future__ import annotations

from mfrl.world_gen.layout import Cell, Layout, split_bands
from mfrl.world_gen.rand import Rand

__all__ = ["build"]


def build(width: int, height: int, rng: Rand) -> Layout:
    xs, ys = split_bands(width, rng, 2), split_bands(height, rng, 2)
    nx, ny = len(xs), len(ys)
    links = _carve(nx, ny, rng)
    free: set[Cell] = set()
    for i, (x0, wx) in enumerate(xs):
        for j, (y0, wy) in enumerate(ys):
            room = [(x, y) for x in range(x0, x0 + wx) for y in range(y0, y0 + wy)]
            free.update(room)
            if ((i, j), (i + 1, j)) in links:
                free.update((x0 + wx, y) for y in range(y0, y0 + wy))
            if ((i, j), (i, j + 1)) in links:
                free.update((x, y0 + wy) for x in range(x0, x0 + wx))
    cells = ((x, y) for x in range(width) for y in range(height))
    walls = {c: 0 for c in cells if c not in free}
    return Layout(width, height, (0, 0), (width - 1, height - 1), walls)


def _carve(nx: int, ny: int, rng: Rand) -> set[tuple[tuple[int, int], tuple[int, int]]]:
    """Open links ``(a, b)`` (``b`` east or north of ``a``) of a maze on an ``nx x ny`` lattice."""
    links = set()
    seen = {(0, 0)}
    stack = [(0, 0)]
    while stack:
        i, j = stack[-1]
        options = [
            (i + di, j + dj)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < nx and 0 <= j + dj < ny and (i + di, j + dj) not in seen
        ]
        if not options:
            stack.pop()
            continue
        nxt = rng.choice(options)
        links.add((min((i, j), nxt), max((i, j), nxt)))
        seen.add(nxt)
        stack.append(nxt)
    closed = [
        (a, b)
        for a in ((i, j) for i in range(nx) for j in range(ny))
        for b in ((a[0] + 1, a[1]), (a[0], a[1] + 1))
        if b[0] < nx and b[1] < ny and (a, b) not in links
    ]
    rng.shuffle(closed)
    links.update(closed[: rng.randint(1, max(1, len(closed) // 10))])
    return links
