"""Where a flight of the mavlink rung may end, and the shortest ways there.

A flight may end in a cell inside the grid, inside the fence and free on the scene's map; a
repositioning flight also avoids the cells the safety layer found blocked (:class:`Routes`, a
part of :class:`~mfrl.rungs.mavlink.MavlinkRung`). Shortest paths are the occupancy grid's own
(:meth:`~mfrl.world.grid.OccupancyGrid.distances_to`) over the allowed cells.
:func:`check_route` refuses a fence that does not hold a path from the start to the goal.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from mfrl.core import MOVES
from mfrl.errors import ConfigError
from mfrl.mavlink.client import VehicleClient
from mfrl.mavlink.errors import VehicleError
from mfrl.mavlink.safety import Fence
from mfrl.world.grid import OccupancyGrid
from mfrl.world.scene import Scene

__all__ = ["REPLANS", "Routes", "check_route", "shortest_path"]

log = logging.getLogger("mfrl.mavlink")

#: Repositioning flights plan again at most this often around what the rangefinders see.
REPLANS = 5


def shortest_path(
    grid: OccupancyGrid, allowed: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
) -> list[tuple[int, int]] | None:
    """A shortest four-connected path from ``start`` to ``goal`` through the ``allowed`` cells
    (a boolean mask of ``grid``'s shape; ``start`` need not be allowed), or None."""
    if start == goal:
        return [start]
    if not (grid.in_bounds(start) and grid.in_bounds(goal)):
        return None
    blocked = ~np.asarray(allowed, dtype=bool)
    blocked[start] = False
    steps = replace(grid, blocked=blocked).distances_to(goal)
    if steps[start] < 0:
        return None
    path, cell = [start], start
    while cell != goal:
        for dx, dy in MOVES:  # a neighbour one move nearer, in the order of the moves
            nxt = (cell[0] + dx, cell[1] + dy)
            if grid.in_bounds(nxt) and steps[nxt] == steps[cell] - 1:
                cell = nxt
                break
        path.append(cell)
    return path


class Routes:
    """The cells a flight may end in, and repositioning flights between them."""

    def _refuse(self, cell: tuple[int, int]) -> str | None:
        """Why a flight may not end in ``cell`` (None if it may)."""
        if not self.grid.in_bounds(cell) or self._arena[cell]:
            return "arena"
        if self._outside_fence[cell]:
            return "fence"
        if self.grid.blocked[cell]:
            return "map"
        return None

    def _may_end_in(self, cell: tuple[int, int]) -> bool:
        """A cell a repositioning flight may end in: allowed and not seen blocked."""
        return self._refuse(cell) is None and cell not in self._seen_blocked

    def _nearest_allowed(self, xy: np.ndarray) -> tuple[int, int]:
        ok = np.array([self._may_end_in(self.grid.unflat(i)) for i in range(self.grid.n_cells)])
        if not ok.any():
            raise VehicleError(f"no free cell of the grid lies inside the fence {self.fence}")
        d = np.linalg.norm(self.grid.centres() - np.asarray(xy)[:2], axis=1)
        d[~ok] = np.inf
        return self.grid.unflat(int(np.argmin(d)))

    def _reposition(self, client: VehicleClient, goal: tuple[int, int]) -> None:
        """Fly to the centre of ``goal`` along a shortest path of cells a flight may end in,
        planning again around what the safety layer finds on the way."""
        for _ in range(REPLANS):
            cell = self.grid.cell_of(self._settle(client))
            path = self._path(cell, goal)
            if cell == goal or len(path) < 2 or self._fly_path(client, path):
                break
        self._pending = None

    def _fly_path(self, client: VehicleClient, path: list[tuple[int, int]]) -> bool:
        """One straight flight per run of equal moves; False if the safety layer stopped one."""
        i = 0
        while i < len(path) - 1:
            j = i + 1
            d = (path[j][0] - path[i][0], path[j][1] - path[i][1])
            while (
                j + 1 < len(path)
                and (path[j + 1][0] - path[j][0], path[j + 1][1] - path[j][1]) == d
            ):
                j += 1
            target = self.grid.centre(path[j])
            tripped, _ = self._fly(client, target, self._guard(client, MOVES.index(d), target))
            if tripped:
                log.warning("the safety layer stopped a flight to the episode's start cell")
                self._fly(client, self.grid.snap(self._observed))
                return False
            i = j
        return True

    def _path(self, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]]:
        allowed = ~(self._arena | self._outside_fence | self.grid.blocked)
        for cell in self._seen_blocked:
            allowed[cell] = False
        return shortest_path(self.grid, allowed, start, goal) or [start]


def check_route(scene: Scene, grid: OccupancyGrid, fence: Fence) -> None:
    """Raise :class:`~mfrl.errors.ConfigError` (key ``fence``) unless the start, the goal and a
    shortest path of free cells between them lie inside the fence: learning could not reach the
    goal otherwise, and would fly its whole budget against the fence."""
    arena = OccupancyGrid.empty(scene.bounds, grid.cell_size).blocked
    free = ~(arena | grid.blocked)
    inside = np.array([fence.contains(x, y) for x, y in grid.centres()]).reshape(grid.shape)

    start, goal = grid.cell_of(scene.start), grid.cell_of(scene.goal)
    for what, cell in (("start", start), ("goal", goal)):
        if not fence.contains(*grid.centre(cell)):
            x, y = grid.centre(cell)
            raise ConfigError(
                "fence",
                f"the {what} cell centre ({x:g}, {y:g}) lies outside the fence {fence}: "
                "widen the fence or move the scene's " + what,
            )
    if shortest_path(grid, free & inside, start, goal) is not None:
        return
    path = shortest_path(grid, free, start, goal)
    where = ""
    if path is not None:
        x, y = grid.centre(next(c for c in path if not inside[c]))
        where = f" (the shortest path leaves it at ({x:g}, {y:g}))"
    raise ConfigError(
        "fence",
        f"no path of free cells from the start to the goal stays inside the fence {fence}"
        f"{where}: widen the fence",
    )
