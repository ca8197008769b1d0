"""The kinematic grid rung: a point vehicle hopping between cell centres.

An action moves one cell N, S, E or W; Gaussian noise of ``noise`` metres is added to the
displacement from the cell's centre and the result is snapped to the nearest cell centre. A move
into an obstacle or out of the arena, or one whose straight path from the cell's centre crosses
an obstacle (noise that would carry it diagonally past a wall's corner or two cells through a
wall), is blocked: the vehicle stays where it is and the reward is the scene's collision reward.

:meth:`GridRung.reset` places the vehicle at the given point of a free cell (an episode's
jittered start, ``start_jitter`` in docs/config.md), not at its centre: the first move's state is
that point, its next state a cell centre; which cell a move reaches does not depend on where in
its cell the vehicle was.
"""

from __future__ import annotations

import numpy as np

from mfrl.core import ACTIONS, Transition
from mfrl.rungs.base import Rung
from mfrl.world.scene import Scene


class GridRung(Rung):
    name = "grid"

    def __init__(
        self,
        scene: Scene,
        *,
        level: int = 0,
        cell_size: float | None = None,
        dt: float | None = None,
        cost: float = 1.0,
        noise: float = 0.1,
        seed: int | None = None,
    ):
        if noise < 0:
            raise ValueError(f"noise must be >= 0, got {noise}")
        self.scene = scene
        self.level = level
        self.grid = scene.occupancy(cell_size or scene.cell_size, level)
        self.dt = float(dt if dt is not None else self.grid.cell_size)
        self.cost = float(cost)
        self.noise = float(noise)
        self._rng = np.random.default_rng(seed)
        self._cell = self.grid.cell_of(scene.start)
        self._offset = np.zeros(2)  # from the cell's centre: nonzero only at a jittered start

    @property
    def position(self) -> np.ndarray:
        return self.grid.centre(self._cell) + self._offset

    def reset(self, *, seed: int | None = None, position: np.ndarray | None = None) -> np.ndarray:
        """Start at ``position`` if it lies in a free cell (default: the start cell's centre),
        else at the centre of the nearest free cell."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        target = self.scene.start if position is None else np.asarray(position, dtype=float)
        cell = self.grid.cell_of(target)
        free = self.grid.is_free(cell) and self._inside(target)
        self._cell = cell if free else self.grid.nearest_free(target)
        given = free and position is not None
        self._offset = target - self.grid.centre(cell) if given else np.zeros(2)
        return self.position

    def step(self, action: int) -> Transition:
        state = self.position
        centre = self.grid.centre(self._cell)
        move = ACTIONS[action] * self.grid.cell_size
        if self.noise > 0:
            move = move + self._rng.normal(0.0, self.noise, size=2)
        end = centre + move
        target = self.grid.cell_of(end)
        # cell_of clips to the grid: a move that leaves the grid is blocked too. A move that
        # ends beyond a neighbour (the noise carried it diagonally or two cells) is blocked
        # where its path crosses an obstacle: noise never carries the vehicle through a wall.
        leaves = not self._inside(end)
        far = abs(target[0] - self._cell[0]) + abs(target[1] - self._cell[1]) > 1
        if (
            leaves
            or not self.grid.is_free(target)
            or (far and not self.grid.segment_clear(centre, end))
        ):
            return self.transition(state, action, state, {"blocked": True}, blocked=True)
        self._cell = target
        self._offset = np.zeros(2)
        return self.transition(state, action, self.position, {"blocked": False})

    def _inside(self, xy: np.ndarray) -> bool:
        nx, ny = self.grid.shape
        x0, y0 = self.grid.origin
        c = self.grid.cell_size
        return x0 <= xy[0] < x0 + nx * c and y0 <= xy[1] < y0 + ny * c
