"""A generated world on whole cells: wall cells and pillars, each with the level it exists from.

Cells are ``(ix, iy)``, ``ix`` east and ``iy`` north, as in :mod:`mfrl.world.grid`; the scene writer
places cell ``(ix, iy)`` of a ``width x height`` layout at the centre of the same cell of the
scene's 1 m grid. Paths here are the grid's: four-connected moves between free cells.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field

from mfrl.world_gen.rand import Rand

__all__ = ["Cell", "Layout", "Pillar", "add_shortcuts", "split_bands"]

Cell = tuple[int, int]
_FAR = 1 << 30


@dataclass
class Pillar:
    """An upright cylinder over one cell or a 2 x 2 block of cells (centred on their corner)."""

    cells: tuple[Cell, ...]
    radius_cm: int
    level: int = 0

    @property
    def centre(self) -> tuple[float, float]:
        """The centre in cell units (cell ``(ix, iy)``'s centre is ``(ix, iy)``)."""
        n = len(self.cells)
        return sum(c[0] for c in self.cells) / n, sum(c[1] for c in self.cells) / n


@dataclass
class Layout:
    """A ``width x height`` world: start and goal cells, wall cells and pillars with levels."""

    width: int
    height: int
    start: Cell
    goal: Cell
    walls: dict[Cell, int] = field(default_factory=dict)  # wall cell -> level it exists from
    pillars: list[Pillar] = field(default_factory=list)

    @property
    def max_level(self) -> int:
        levels = [*self.walls.values(), *(p.level for p in self.pillars)]
        return max(levels, default=0)

    def index(self, cell: Cell) -> int:
        return cell[0] * self.height + cell[1]

    def inside(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def blocked(self, level: int | None = None) -> list[bool]:
        """Blocked flags by flat index ``ix * height + iy`` at ``level`` (None: every level)."""
        out = [False] * (self.width * self.height)
        for cell, lvl in self.walls.items():
            if level is None or lvl <= level:
                out[self.index(cell)] = True
        for p in self.pillars:
            if level is None or p.level <= level:
                for cell in p.cells:
                    out[self.index(cell)] = True
        return out

    def neighbours(self, i: int) -> Iterator[int]:
        """Flat indices of the four neighbours of flat index ``i`` that lie inside."""
        h = self.height
        x, y = divmod(i, h)
        if y + 1 < h:
            yield i + 1
        if y > 0:
            yield i - 1
        if x + 1 < self.width:
            yield i + h
        if x > 0:
            yield i - h

    def distances(self, blocked: list[bool], source: Cell) -> list[int]:
        """Fewest moves from ``source`` to every cell over free cells (-1: unreachable)."""
        dist = [-1] * len(blocked)
        s = self.index(source)
        if blocked[s]:
            return dist
        dist[s] = 0
        queue = deque([s])
        while queue:
            i = queue.popleft()
            for j in self.neighbours(i):
                if dist[j] < 0 and not blocked[j]:
                    dist[j] = dist[i] + 1
                    queue.append(j)
        return dist

    def path_length(self, level: int) -> int | None:
        """Fewest moves from start to goal at ``level``, or None if the goal is cut off."""
        d = self.distances(self.blocked(level), self.start)[self.index(self.goal)]
        return None if d < 0 else d

    def connected(self, blocked: list[bool]) -> bool:
        """Whether every free cell can be reached from the start."""
        reached = sum(d >= 0 for d in self.distances(blocked, self.start))
        return reached == blocked.count(False)


def split_bands(
    n: int, rng: Rand, max_width: int, count: tuple[int, int] | None = None
) -> list[tuple[int, int]]:
    """``(first cell, width)`` of bands across ``n`` cells, one cell apart, widths 1..max_width.

    The number of bands is drawn from ``count`` (clipped to what fits; default: the most that fit
    and the two below); the first band starts at cell 0 and the last ends at cell ``n - 1``.
    """
    most = (n + 1) // 2
    fewest = -(-(n + 1) // (max_width + 1))
    lo, hi = count or (most - 2, most)
    k = rng.randint(max(fewest, min(lo, most)), max(fewest, min(hi, most)))
    widths = [1] * k
    extra = n - (k - 1) - k
    order = list(range(k))
    rng.shuffle(order)
    while extra:
        for b in order:
            if extra and widths[b] < max_width:
                widths[b] += 1
                extra -= 1
    bands, first = [], 0
    for w in widths:
        bands.append((first, w))
        first += w + 1
    return bands


def _through(layout: Layout, cells: list[int], ds: list[int], dg: list[int]) -> int:
    """Fewest start-goal moves through the obstacle cells ``cells`` if they were free (a convex
    block: a path never leaves it and comes back), given distances ``ds``/``dg`` without them."""
    inset = set(cells)

    def entry(dist: list[int]) -> dict[int, int]:
        near = {
            c: min(
                (dist[n] + 1 for n in layout.neighbours(c) if n not in inset and dist[n] >= 0),
                default=_FAR,
            )
            for c in cells
        }
        for _ in range(len(cells) - 1):
            for c in cells:
                for n in layout.neighbours(c):
                    if n in inset:
                        near[c] = min(near[c], near[n] + 1)
        return near

    a, b = entry(ds), entry(dg)
    return min(a[c] + b[c] for c in cells)


def _doorway(layout: Layout, blocked: list[bool], c: Cell, free: bool) -> bool:
    """Whether the two cells on opposite sides of ``c`` (east-west or north-south) are both free
    (``free=True``: ``c`` is a wall a doorway could pass) or both blocked or outside (``c`` is a
    gap a gate could close)."""
    x, y = c
    for pair in (((x - 1, y), (x + 1, y)), ((x, y - 1), (x, y + 1))):
        if free and all(layout.inside(n) and not blocked[layout.index(n)] for n in pair):
            return True
        if not free and all(not layout.inside(n) or blocked[layout.index(n)] for n in pair):
            return True
    return False


def _on_every_path(layout: Layout, ds: list[int], dg: list[int]) -> list[int]:
    """Flat indices of the cells (start and goal excepted) that every shortest path passes."""
    total = ds[layout.index(layout.goal)]
    layers: dict[int, list[int]] = {}
    for i, (a, b) in enumerate(zip(ds, dg, strict=True)):
        if a >= 0 and b >= 0 and a + b == total:
            layers.setdefault(a, []).append(i)
    return [cells[0] for d, cells in sorted(layers.items()) if len(cells) == 1 and 0 < d < total]


def add_shortcuts(layout: Layout, rng: Rand, count: int) -> int:
    """Up to ``count`` times, make the level-0 path shorter than the top level's as much as one
    change can, so the lower level has an opening the top level does not. A change either moves
    a level-0 obstacle to level 1 (a wall cell with free cells on two opposite sides, or a
    pillar: the doorway is open below) or puts a new level-1 obstacle, a gate, in a gap between
    obstacles that every top-level shortest path passes (a door that is shut from level 1 up).
    Ties go to a seeded order. Returns how many changes were made (0: none helps)."""
    pillar_world = bool(layout.pillars) and not layout.walls
    goal = layout.index(layout.goal)
    made = 0
    for _ in range(count):
        low, top = layout.blocked(0), layout.blocked()
        ds, dg = layout.distances(low, layout.start), layout.distances(low, layout.goal)
        ts, tg = layout.distances(top, layout.start), layout.distances(top, layout.goal)
        d_low, d_top = ds[goal], ts[goal]
        options: list[tuple[str, Cell | Pillar]] = [
            ("open", c)
            for c in sorted(layout.walls)
            if layout.walls[c] == 0 and _doorway(layout, top, c, free=True)
        ]
        options += [("open", p) for p in layout.pillars if p.level == 0]
        options += [
            ("shut", divmod(i, layout.height))
            for i in _on_every_path(layout, ts, tg)
            if _doorway(layout, top, divmod(i, layout.height), free=False)
        ]
        rng.shuffle(options)
        best, best_gap = None, d_top - d_low
        for how, what in options:
            if how == "open":
                cells = what.cells if isinstance(what, Pillar) else (what,)
                gap = d_top - min(d_low, _through(layout, [layout.index(c) for c in cells], ds, dg))
            else:
                trial = top.copy()
                trial[layout.index(what)] = True
                d = layout.distances(trial, layout.start)[goal]
                gap = d - d_low if d >= 0 else -1
            if gap > best_gap:
                best, best_gap = (how, what), gap
        if best is None:
            break
        how, what = best
        if isinstance(what, Pillar):
            what.level = 1
        elif how == "open":
            layout.walls[what] = 1
        elif pillar_world:
            layout.pillars.append(Pillar((what,), 45, level=1))
        else:
            layout.walls[what] = 1
        made += 1
    return made
