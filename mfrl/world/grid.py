"""A grid of square cells over a rectangular arena: a rung's discrete state space.

Cells are indexed ``(ix, iy)`` with ``ix`` along x (east) and ``iy`` along y (north), and
flattened as ``ix * ny + iy``. The grid is centred on the arena; a cell whose centre lies outside
the arena is out of bounds and counts as blocked.

Every grid holds at most :data:`MAX_CELLS` cells (docs/scenes.md, "Size limits");
:func:`grid_shape` computes a grid's shape, and refuses one that is too large, without allocating.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy import ndimage
from scipy.sparse import csgraph

#: Most cells in one grid: 1000 x 1000. The grid machinery (cell centres, rasterising,
#: reachability) needs about 100 bytes and well under a microsecond per cell, so a grid at the
#: cap takes about 100 MB and a second (docs/scenes.md, "Size limits").
MAX_CELLS = 1_000_000


class GridSizeError(ValueError):
    """A grid's shape is not finite or holds more than :data:`MAX_CELLS` cells."""


def grid_shape(bounds: tuple[float, float, float, float], cell_size: float) -> tuple[int, int]:
    """``(nx, ny)`` of the grid of ``cell_size`` cells over ``bounds``, without allocating it.

    Raises :class:`GridSizeError` when the arena or the cell size is not finite and positive, or
    the grid would hold more than :data:`MAX_CELLS` cells.
    """
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    cell_size = float(cell_size)
    if not (math.isfinite(cell_size) and cell_size > 0):
        raise GridSizeError(f"cell size must be a finite number > 0, got {cell_size:g}")
    wx, wy = xmax - xmin, ymax - ymin
    if not all(math.isfinite(v) and v >= 0 for v in (wx, wy)):
        raise GridSizeError(f"arena {list(bounds)} has no finite size")
    fx, fy = wx / cell_size - 1e-9, wy / cell_size - 1e-9
    if not (fx * fy <= MAX_CELLS and fx <= MAX_CELLS and fy <= MAX_CELLS):  # also inf, NaN
        raise GridSizeError(
            f"{wx:g} x {wy:g} m in cells of {cell_size:g} m is about {max(fx, 1.0):.3g} x "
            f"{max(fy, 1.0):.3g} cells; at most {MAX_CELLS:,} cells"
        )
    nx, ny = max(1, math.ceil(fx)), max(1, math.ceil(fy))
    if nx * ny > MAX_CELLS:
        raise GridSizeError(f"{nx} x {ny} cells of {cell_size:g} m; at most {MAX_CELLS:,} cells")
    return nx, ny


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """Cells of ``cell_size`` metres; ``blocked[ix, iy]`` marks obstacle and outside cells."""

    origin: tuple[float, float]  # lower-left corner of cell (0, 0)
    cell_size: float
    blocked: np.ndarray  # bool, shape (nx, ny)

    @classmethod
    def empty(cls, bounds: tuple[float, float, float, float], cell_size: float) -> OccupancyGrid:
        """A grid of free cells covering ``bounds = (xmin, ymin, xmax, ymax)``, centred on it."""
        nx, ny = grid_shape(bounds, cell_size)
        xmin, ymin, xmax, ymax = bounds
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
        ix = math.floor((float(xy[0]) - self.origin[0]) / self.cell_size)
        iy = math.floor((float(xy[1]) - self.origin[1]) / self.cell_size)
        return min(max(ix, 0), nx - 1), min(max(iy, 0), ny - 1)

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

    def segment_clear(self, a, b) -> bool:
        """Whether the straight segment from point ``a`` to point ``b`` passes through free cells
        only (the cells it crosses, found by walking the grid lines; through a cell corner,
        both cells beside the corner count)."""
        c, (ox, oy) = self.cell_size, self.origin
        x0, y0 = (float(a[0]) - ox) / c, (float(a[1]) - oy) / c
        x1, y1 = (float(b[0]) - ox) / c, (float(b[1]) - oy) / c
        ix, iy, jx, jy = math.floor(x0), math.floor(y0), math.floor(x1), math.floor(y1)
        dx, dy = x1 - x0, y1 - y0
        sx, sy = (1 if dx > 0 else -1), (1 if dy > 0 else -1)
        tdx = abs(1.0 / dx) if dx else math.inf
        tdy = abs(1.0 / dy) if dy else math.inf
        tx = ((ix + 1 - x0) if dx > 0 else (x0 - ix)) * tdx if dx else math.inf
        ty = ((iy + 1 - y0) if dy > 0 else (y0 - iy)) * tdy if dy else math.inf
        if not self.is_free((ix, iy)):
            return False
        for _ in range(abs(jx - ix) + abs(jy - iy)):
            if (ix, iy) == (jx, jy):
                break
            if math.isclose(tx, ty):  # through a corner: both cells beside it
                if not (self.is_free((ix + sx, iy)) and self.is_free((ix, iy + sy))):
                    return False
                ix, iy, tx, ty = ix + sx, iy + sy, tx + tdx, ty + tdy
            elif tx < ty:
                ix, tx = ix + sx, tx + tdx
            else:
                iy, ty = iy + sy, ty + tdy
            if not self.is_free((ix, iy)):
                return False
        return True

    # --- paths -------------------------------------------------------------------------------
    def free_graph(self) -> sp.csr_matrix:
        """Adjacency of the free cells (flat indices; an edge joins free four-neighbours)."""
        free = ~self.blocked
        index = np.arange(self.n_cells).reshape(self.shape)
        east = free[:-1, :] & free[1:, :]
        north = free[:, :-1] & free[:, 1:]
        rows = np.concatenate([index[:-1, :][east], index[:, :-1][north]])
        cols = np.concatenate([index[1:, :][east], index[:, 1:][north]])
        ones = np.ones(rows.size, dtype=np.int8)
        return sp.csr_matrix((ones, (rows, cols)), shape=(self.n_cells, self.n_cells))

    def distances_to(self, target: tuple[int, int]) -> np.ndarray:
        """Fewest four-connected moves from every cell to ``target`` (-1 where unreachable).

        A breadth-first search in compiled code (``scipy.sparse.csgraph``): O(cells).
        """
        if not self.is_free(target):
            return np.full(self.shape, -1, dtype=np.int64)
        d = csgraph.shortest_path(
            self.free_graph(),
            method="D",
            directed=False,
            unweighted=True,
            indices=self.flat_index(target),
        )
        return np.where(np.isfinite(d), d, -1).astype(np.int64).reshape(self.shape)

    def region_of(self, cell: tuple[int, int]) -> np.ndarray:
        """Boolean mask of the free cells four-connected to ``cell`` (empty if it is blocked)."""
        if not self.is_free(cell):
            return np.zeros(self.shape, dtype=bool)
        labels, _ = ndimage.label(~self.blocked)  # four-connected (the default structure)
        return labels == labels[cell]

    def shortest_path_steps(self, start: tuple[int, int], goal: tuple[int, int]) -> int | None:
        """Fewest moves from ``start`` to ``goal``, or None if the goal cannot be reached."""
        d = int(self.distances_to(goal)[start])
        return None if d < 0 else d
