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

__all__ = ["TOP", "Cell", "Layout", "Pillar", "add_shortcuts", "add_walls", "split_bands"]

Cell = tuple[int, int]
_FAR = 1 << 30
#: The top level of a misleading layout: gates exist from it up, ghosts only below it.
TOP = 1


@dataclass
class Pillar:
    """An upright cylinder over one cell or a 2 x 2 block of cells (centred on their corner)."""

    cells: tuple[Cell, ...]
    radius_cm: int
    level: int = 0
    below: int | None = None  # exists only at levels < below (None: from ``level`` up)

    def exists_at(self, level: int) -> bool:
        return self.level <= level and (self.below is None or level < self.below)

    @property
    def centre(self) -> tuple[float, float]:
        """The centre in cell units (cell ``(ix, iy)``'s centre is ``(ix, iy)``)."""
        n = len(self.cells)
        return sum(c[0] for c in self.cells) / n, sum(c[1] for c in self.cells) / n


@dataclass
class Layout:
    """A ``width x height`` world: start and goal cells, wall cells and pillars with levels.

    A wall cell exists from the level ``walls`` gives, and only below the level ``below`` gives
    if it has one (a ghost: the lower levels see it, the top level does not).
    """

    width: int
    height: int
    start: Cell
    goal: Cell
    walls: dict[Cell, int] = field(default_factory=dict)  # wall cell -> level it exists from
    pillars: list[Pillar] = field(default_factory=list)
    below: dict[Cell, int] = field(default_factory=dict)  # wall cell -> level it vanishes at

    @property
    def max_level(self) -> int:
        levels = [*self.walls.values(), *(p.level for p in self.pillars), *self.below.values()]
        levels += [p.below for p in self.pillars if p.below is not None]
        return max(levels, default=0)

    def wall_exists(self, cell: Cell, level: int) -> bool:
        """Whether wall cell ``cell`` exists at ``level``."""
        return self.walls[cell] <= level and (cell not in self.below or level < self.below[cell])

    def index(self, cell: Cell) -> int:
        return cell[0] * self.height + cell[1]

    def inside(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def blocked(self, level: int | None = None) -> list[bool]:
        """Blocked flags by flat index ``ix * height + iy`` at ``level`` (None: at any level)."""
        out = [False] * (self.width * self.height)
        for cell in self.walls:
            if level is None or self.wall_exists(cell, level):
                out[self.index(cell)] = True
        for p in self.pillars:
            if level is None or p.exists_at(level):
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
    return _mislead(layout, rng, count, lower_shorter=True)


def add_walls(
    layout: Layout, rng: Rand, count: int, *, shut: bool = True, gate_clearance: int = 0
) -> int:
    """The mirror of :func:`add_shortcuts`: up to ``count`` times, make the level-0 path longer
    than the top level's as much as one change can, so the lower level has a wall the top level
    does not. A change either keeps a level-0 obstacle below level 1 only, a ghost (a wall cell
    with free cells on two opposite sides, or a pillar: the doorway is open at the top), or
    puts a new ghost in a gap that every level-0 shortest path passes (``shut``: a door that
    only the lower level sees shut). No ghost is made within ``gate_clearance`` cells (in x and
    in y) of a gate, so a door the lower level misses is not merely the gate moved aside.
    Returns how many changes were made (0: none helps)."""
    return _mislead(
        layout, rng, count, lower_shorter=False, shut=shut, gate_clearance=gate_clearance
    )


def _mislead(
    layout: Layout,
    rng: Rand,
    count: int,
    *,
    lower_shorter: bool,
    shut: bool = True,
    gate_clearance: int = 0,
) -> int:
    """Changes that widen the gap between the level that is to be shorter (level 0 for
    shortcuts, the top for walls) and the one that is to be longer; see the callers."""
    pillar_world = bool(layout.pillars) and not layout.walls
    goal = layout.index(layout.goal)
    made = 0
    for _ in range(count):
        low, top = layout.blocked(0), layout.blocked(TOP)
        short, long = (low, top) if lower_shorter else (top, low)
        ds, dg = layout.distances(short, layout.start), layout.distances(short, layout.goal)
        ls, lg = layout.distances(long, layout.start), layout.distances(long, layout.goal)
        d_short, d_long = ds[goal], ls[goal]
        both = [c for c in sorted(layout.walls) if layout.walls[c] == 0 and c not in layout.below]
        options: list[tuple[str, Cell | Pillar]] = [
            ("open", c) for c in both if _doorway(layout, long, c, free=True)
        ]
        options += [("open", p) for p in layout.pillars if p.level == 0 and p.below is None]
        if gate_clearance:
            gates = [divmod(i, layout.height) for i in range(len(top)) if top[i] and not low[i]]
            options = [o for o in options if _clear_of(o[1], gates, gate_clearance)]
        if shut:
            options += [
                ("shut", divmod(i, layout.height))
                for i in _on_every_path(layout, ls, lg)
                if _doorway(layout, long, divmod(i, layout.height), free=False)
            ]
        rng.shuffle(options)
        best, best_gap = None, d_long - d_short
        for how, what in options:
            if how == "open":
                cells = what.cells if isinstance(what, Pillar) else (what,)
                through = _through(layout, [layout.index(c) for c in cells], ds, dg)
                gap = d_long - min(d_short, through)
            else:
                trial = long.copy()
                trial[layout.index(what)] = True
                d = layout.distances(trial, layout.start)[goal]
                if d < 0:
                    continue
                gap = d - d_short
            if gap > best_gap:
                best, best_gap = (how, what), gap
        if best is None:
            break
        _apply(layout, *best, lower_shorter, pillar_world)
        made += 1
    return made


def _clear_of(what: Cell | Pillar, cells: list[Cell], distance: int) -> bool:
    """Whether every cell of ``what`` lies more than ``distance`` cells (in x or y) from
    each of ``cells``."""
    own = what.cells if isinstance(what, Pillar) else (what,)
    return all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) > distance for a in own for b in cells)


def _apply(
    layout: Layout, how: str, what: Cell | Pillar, lower_shorter: bool, pillar_world: bool
) -> None:
    """Open an obstacle in the shorter level, or shut a gap in the longer one: from the top
    level up (shortcuts) or below it only (walls)."""
    if isinstance(what, Pillar):
        if lower_shorter:
            what.level = TOP
        else:
            what.below = TOP
    elif how == "open":
        if lower_shorter:
            layout.walls[what] = TOP
        else:
            layout.below[what] = TOP
    elif pillar_world:
        pillar = Pillar((what,), 45, level=TOP) if lower_shorter else Pillar((what,), 45, below=TOP)
        layout.pillars.append(pillar)
    elif lower_shorter:
        layout.walls[what] = TOP
    else:
        layout.walls[what] = 0
        layout.below[what] = TOP
