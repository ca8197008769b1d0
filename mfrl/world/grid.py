"""A grid of square cells over a rectangular arena: a rung's discrete state space.

Cells are indexed ``(ix, iy)`` with ``ix`` along x (east) and ``iy`` along y (north), and
flattened as ``ix * ny + iy``. The grid is centred on the arena; a cell whose centre lies outside
the arena is out of bounds and counts as blocked.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mfrl.core import MOVES


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """Cells of ``cell_size`` metres; ``blocked[ix, iy]`` marks obstacle and outside cells."""

    origin: tuple[float, float]  # lower-left corner of cell (0, 0)
    cell_size: float
    blocked: np.ndarray  # bool, shape (nx, ny)

    @classmethod
    def empty(cls, bounds: tuple[float, float, float, float], cell_size: float) -> OccupancyGrid:
        """A grid of free cells covering ``bounds = (xmin, ymin, xmax, ymax)``, centred on it."""
        if not cell_size > 0:
            raise ValueError(f"cell size must be positive, got {cell_size}")
        xmin, ymin, xmax, ymax = bounds
        nx = max(1, math.ceil((xmax - xmin) / cell_size - 1e-9))
        ny = max(1, math.ceil((ymax - ymin) / cell_size - 1e-9))
        x0 = 0.5 * (xmin + xmax) - 0.5 * nx * cell_size
        y0 = 0.5 * (ymin + ymax) - 0.5 * ny * cell_size
        centres_x = x0 + (np.arange(nx) + 0.5) * cell_size
        centres_y = y0 + (np.arange(ny) + 0.5) * cell_size
        outside_x = (centres_x < xmin - 1e-9) | (centres_x > xmax + 1e-9)
        outside_y = (centres_y < ymin - 1e-9) | (centres_y > ymax + 1e-9)
        blocked = outside_x[:, None] | outside_y[None, :]
        return cls((float(x0), float(y0)), float(cell_size), blocked)

    # --- shape -------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape  # type: ignore[return-value]

    @property
    def n_cells(self) -> int:
        return int(self.blocked.size)

    # --- coordinates -------------------------------------------------------------------------
    def cell_of(self, xy) -> tuple[int, int]:
        """The cell containing point ``xy`` (clipped to the grid)."""
        nx, ny = self.shape
        ix = int(np.clip(math.floor((xy[0] - self.origin[0]) / self.cell_size), 0, nx - 1))
        iy = int(np.clip(math.floor((xy[1] - self.origin[1]) / self.cell_size), 0, ny - 1))
        return ix, iy

    def cells_of(self, xy: np.ndarray) -> np.ndarray:
        """Flat indices of the cells containing each row of ``xy`` (clipped to the grid)."""
        xy = np.atleast_2d(xy)
        nx, ny = self.shape
        ix = np.clip(np.floor((xy[:, 0] - self.origin[0]) / self.cell_size), 0, nx - 1)
        iy = np.clip(np.floor((xy[:, 1] - self.origin[1]) / self.cell_size), 0, ny - 1)
        return ix.astype(np.int64) * ny + iy.astype(np.int64)

    def centre(self, cell: tuple[int, int]) -> np.ndarray:
        return np.array(
            [
                self.origin[0] + (cell[0] + 0.5) * self.cell_size,
                self.origin[1] + (cell[1] + 0.5) * self.cell_size,
            ]
        )

    def centres(self) -> np.ndarray:
        """Centres of all cells in flat-index order, shape ``(n_cells, 2)``."""
        nx, ny = self.shape
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        return np.stack(
            [
                self.origin[0] + (ix.ravel() + 0.5) * self.cell_size,
                self.origin[1] + (iy.ravel() + 0.5) * self.cell_size,
            ],
            axis=1,
        )

    def flat_index(self, cell: tuple[int, int]) -> int:
        return int(cell[0] * self.shape[1] + cell[1])

    def unflat(self, index: int) -> tuple[int, int]:
        return divmod(int(index), self.shape[1])

    def snap(self, xy) -> np.ndarray:
        """The centre of the cell containing ``xy``."""
        return self.centre(self.cell_of(xy))

    def in_bounds(self, cell: tuple[int, int]) -> bool:
        nx, ny = self.shape
        return 0 <= cell[0] < nx and 0 <= cell[1] < ny

    def is_free(self, cell: tuple[int, int]) -> bool:
        return self.in_bounds(cell) and not bool(self.blocked[cell])

    def nearest_free(self, xy) -> tuple[int, int]:
        """The free cell whose centre is nearest to ``xy``."""
        free = np.flatnonzero(~self.blocked.ravel())
        if free.size == 0:
            raise ValueError("the grid has no free cell")
        d = np.linalg.norm(self.centres()[free] - np.asarray(xy)[:2], axis=1)
        return self.unflat(int(free[int(np.argmin(d))]))

    # --- paths -------------------------------------------------------------------------------
    def distances_to(self, target: tuple[int, int]) -> np.ndarray:
        """Fewest four-connected moves from every cell to ``target`` (-1 where unreachable)."""
        dist = np.full(self.shape, -1, dtype=np.int64)
        if not self.is_free(target):
            return dist
        dist[target] = 0
        queue = deque([target])
        while queue:
            cx, cy = queue.popleft()
            for dx, dy in MOVES:
                nb = (cx + dx, cy + dy)
                if self.is_free(nb) and dist[nb] < 0:
                    dist[nb] = dist[cx, cy] + 1
                    queue.append(nb)
        return dist

    def shortest_path_steps(self, start: tuple[int, int], goal: tuple[int, int]) -> int | None:
        """Fewest moves from ``start`` to ``goal``, or None if the goal cannot be reached."""
        d = int(self.distances_to(goal)[start])
        return None if d < 0 else d
