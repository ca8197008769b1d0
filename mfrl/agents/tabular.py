"""Tabular bookkeeping shared by the R-max learners: KWIK "known" counts per state-action.

A state-action pair of a rung is *known* once it has been sampled ``m`` times there (the KWIK
threshold of R-max). Its model is then frozen: the ``m`` observed successor cells, each with
probability ``1/m``, and the rewards observed with them. Unknown pairs are planned with an
optimistic value. :func:`transfer_successors` carries a known model from one rung's grid to
another's by its displacement in cells, so rungs with different cell sizes share models the way
the velocity GP does.
"""

from __future__ import annotations

import numpy as np

from mfrl.world.grid import OccupancyGrid


class KnownCounts:
    """Counts, known flags and the frozen first-``m``-samples model of one rung's pairs."""

    def __init__(self, grid: OccupancyGrid, n_actions: int, m: int):
        S = grid.n_cells
        self.grid = grid
        self.m = int(m)
        self.n = np.zeros((S, n_actions), dtype=np.int64)  # every sample of the pair
        self.known = np.zeros((S, n_actions), dtype=bool)
        self.succ = np.zeros((S, n_actions, self.m), dtype=np.int64)  # first m successors
        self.reward = np.zeros((S, n_actions, self.m))  # and their rewards

    def add(self, s: int, a: int, s_next: int, r: float) -> bool:
        """Record one sample of ``(s, a)``; True when this sample made the pair known."""
        k = int(self.n[s, a])
        if k < self.m:
            self.succ[s, a, k] = s_next
            self.reward[s, a, k] = r
        self.n[s, a] = k + 1
        if k + 1 == self.m:
            self.known[s, a] = True
            return True
        return False

    @property
    def n_known(self) -> int:
        return int(self.known.sum())

    def modal_move(self, s: int, a: int) -> np.ndarray:
        """The most frequent displacement (in cells of this grid) among the pair's known samples."""
        c = self.grid.centres()
        moves = np.rint((c[self.succ[s, a]] - c[s]) / self.grid.cell_size).astype(np.int64)
        values, counts = np.unique(moves, axis=0, return_counts=True)
        return values[int(np.argmax(counts))]


def cell_map(src: OccupancyGrid, dst: OccupancyGrid) -> np.ndarray:
    """For every cell of ``src``, the cell of ``dst`` containing its centre (rho on cells)."""
    return dst.cells_of(src.centres())


def transfer_successors(
    counts: KnownCounts, to: OccupancyGrid, cells: np.ndarray, src_cells: np.ndarray, a: np.ndarray
) -> np.ndarray:
    """Successors in grid ``to`` of pairs ``(cells, a)`` modelled by ``counts``' pairs
    ``(src_cells, a)``: each known displacement, scaled from the source's cells to ``to``'s,
    applied to the cell centre in ``to``. Shape ``(len(cells), m)``."""
    g = counts.grid
    cg, ct = g.centres(), to.centres()
    succ = counts.succ[src_cells, a]  # (k, m)
    disp = (cg[succ] - cg[src_cells][:, None, :]) * (to.cell_size / g.cell_size)
    target = ct[cells][:, None, :] + disp
    return to.cells_of(target.reshape(-1, 2)).reshape(succ.shape)
