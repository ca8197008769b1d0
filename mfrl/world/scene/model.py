"""What a loaded scene is: :class:`Scene`, its :class:`Obstacle` geoms and their :class:`Motion`.

An obstacle blocks a rung's cells only where it exists (its levels) and where its vertical
extent meets the scene's flight band, the altitude +- the clearance (:attr:`Scene.band`): the
vehicle rungs fly at the altitude, so they fly over a kerb and under a deck.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from mfrl.core import Rewards
from mfrl.world.grid import OccupancyGrid
from mfrl.world.scene.footprint import Footprint, footprint_cells, rasterise, vertical_extent
from mfrl.world.scene.limits import TOUCH_TOL

__all__ = ["CLEARANCE", "Motion", "Obstacle", "Scene"]

#: Default half height of the flight band, metres (``mfrl:clearance``). The quadrotor reaches
#: 0.05 m above and 0.1 m below its centre when level, and with its rotors 0.35 m out it reaches
#: about 0.25 m either way at its 35-degree tilt limit; its altitude stays within 0.06 m of the
#: set point on grid moves, in wind too. 0.5 m keeps a margin of about twice that.
CLEARANCE = 0.5


@dataclass(frozen=True, eq=False)
class Motion:
    """How a mocap body moves: ``p(t) = c + amplitude * sin(2 pi t / period + phase)``.

    From ``<numeric name="mfrl:motion:<body>" data="ax ay period phase_deg"/>``: a horizontal
    back-and-forth along ``(ax, ay)`` m about ``c``, the body's position in the file, with
    ``period`` s, starting (``t = 0``) at ``c + amplitude * sin(phase)`` (``phase`` read in
    degrees, stored in radians).
    """

    body: str
    amplitude: np.ndarray  # (2,) m
    period: float  # s
    phase: float  # rad

    def offset(self, t: float) -> np.ndarray:
        """Horizontal displacement ``(2,)`` from the centre ``c`` at time ``t``."""
        return self.amplitude * np.sin(2.0 * np.pi * t / self.period + self.phase)

    @property
    def max_speed(self) -> float:
        """Peak speed, m/s."""
        return float(np.hypot(*self.amplitude) * 2.0 * np.pi / self.period)


@dataclass(frozen=True, eq=False)
class Obstacle:
    """One obstacle geom, with its world pose and the ladder levels at which it exists.

    It exists from ``level`` up, and only below ``below`` if that is set (a ``belowN`` class):
    at the levels ``level <= L < below``. A moving obstacle (a geom of a mocap body) has a
    ``motion``; its pose is the one in the file, the centre of the motion.
    """

    name: str
    geom_type: str  # "box", "cylinder", "sphere", "capsule", "ellipsoid"
    level: int
    pos: np.ndarray  # (3,) world position of the geom centre (of its motion, if it moves)
    rot: np.ndarray  # (3, 3) world rotation matrix
    size: np.ndarray  # (3,) MuJoCo geom size
    motion: Motion | None = None
    below: int | None = None  # exists only at levels < below (None: at every level >= level)

    @property
    def moving(self) -> bool:
        return self.motion is not None

    def exists_at(self, level: int) -> bool:
        """Whether the obstacle exists at ladder ``level``."""
        return self.level <= level and (self.below is None or level < self.below)

    @property
    def span(self) -> str:
        """Its levels in words: ``level N`` (from N up), ``level N only``, ``levels N to M``."""
        if self.below is None:
            return f"level {self.level}"
        if self.below == self.level + 1:
            return f"level {self.level} only"
        return f"levels {self.level} to {self.below - 1}"

    def overlaps(self, centres: np.ndarray, cell_size: float) -> np.ndarray:
        """Whether the footprint overlaps each square cell (rows of ``centres``) with positive area.

        ``cell_size=0`` asks instead whether each point lies strictly inside the footprint.
        """
        return self.footprint.overlaps(np.atleast_2d(centres), 0.5 * cell_size)

    @cached_property
    def footprint(self) -> Footprint:
        """The ground footprint (computed once: the obstacle never changes)."""
        return Footprint.of(self.geom_type, self.pos, self.rot, self.size)

    def contains(self, xy) -> bool:
        """Whether the point ``xy`` lies strictly inside the footprint."""
        return bool(self.overlaps(np.asarray(xy, dtype=float)[:2], 0.0)[0])

    @cached_property
    def heights(self) -> tuple[float, float]:
        """``(bottom, top)``: the heights of its lowest and highest points, metres."""
        return vertical_extent(self.geom_type, self.pos, self.rot, self.size)

    def passes(self, band: tuple[float, float]) -> str | None:
        """How a vehicle flying in ``band`` (bottom, top heights) passes the obstacle:
        ``"over"`` when it lies wholly below the band, ``"under"`` when wholly above, None
        when it meets the band (with more than a touch) and blocks."""
        bottom, top = self.heights
        if top <= band[0] + TOUCH_TOL:
            return "over"
        if bottom >= band[1] - TOUCH_TOL:
            return "under"
        return None


@dataclass(frozen=True, eq=False)
class Scene:
    """A loaded scene: arena, native cell, start and goal, rewards and every level's obstacles."""

    path: Path
    bounds: tuple[float, float, float, float]  # arena (xmin, ymin, xmax, ymax), metres
    cell_size: float  # the scene's native grid cell
    start: np.ndarray  # (2,)
    goal: np.ndarray  # (2,)
    altitude: float  # flight altitude of the vehicle rungs, metres
    rewards: Rewards
    obstacles: tuple[Obstacle, ...]
    clearance: float = CLEARANCE  # half height of the flight band, metres

    @property
    def band(self) -> tuple[float, float]:
        """``(bottom, top)`` of the flight band: the heights where an obstacle blocks the
        vehicle rungs' moves, the altitude +- the clearance."""
        return self.altitude - self.clearance, self.altitude + self.clearance

    def blocks(self, obstacle: Obstacle) -> bool:
        """Whether ``obstacle`` meets the flight band (where it exists, it blocks cells)."""
        return obstacle.passes(self.band) is None

    @property
    def max_level(self) -> int:
        """The top level: the lowest from which the world no longer changes (an obstacle
        appears at it or at a level below, or exists only below it)."""
        return max([0, *(o.level for o in self.obstacles), *self._ends(self.obstacles)])

    @staticmethod
    def _ends(obstacles) -> list[int]:
        return [o.below for o in obstacles if o.below is not None]

    def obstacles_at(self, level: int) -> tuple[Obstacle, ...]:
        """The obstacles that exist at ``level``."""
        return tuple(o for o in self.obstacles if o.exists_at(level))

    @property
    def motions(self) -> dict[str, Motion]:
        """The motion of every moving (mocap) body, by body name."""
        return {o.motion.body: o.motion for o in self.obstacles if o.motion is not None}

    def occupancy(self, cell_size: float | None = None, level: int = 0) -> OccupancyGrid:
        """The grid at ``cell_size`` (default the scene's) with the obstacles that exist at
        ``level``.

        A cell is blocked when it lies outside the arena or the ground footprint of a static
        obstacle that meets the flight band (:meth:`blocks`) overlaps its interior with positive
        area (touching an edge or corner does not count). Moving obstacles are absent: the grid
        is the static map.
        """
        grid = OccupancyGrid.empty(self.bounds, self.cell_size if cell_size is None else cell_size)
        blocked = grid.blocked.copy()
        for obstacle in self._blocking():
            if obstacle.exists_at(level):
                rasterise(obstacle.footprint, grid, blocked)
        return OccupancyGrid(grid.origin, grid.cell_size, blocked)

    @property
    def levels(self) -> tuple[int, ...]:
        """Level 0 and every level at which the static map changes (a static obstacle that meets
        the flight band appears, or one that exists only below it vanishes): the occupancy at
        level L is that of the highest of these <= L."""
        static = self._blocking()
        return tuple(sorted({0, *(o.level for o in static), *self._ends(static)}))

    def _blocking(self) -> list[Obstacle]:
        """The static obstacles that meet the flight band: those the occupancy grids hold."""
        return [o for o in self.obstacles if not o.moving and self.blocks(o)]

    def occupancies(self, cell_size: float | None = None) -> Iterator[tuple[int, OccupancyGrid]]:
        """``(level, occupancy(cell_size, level))`` for each of :attr:`levels`, in order, each
        built on the one before: every obstacle is rasterised once, and the cells it covers are
        counted in when it appears and out when it vanishes."""
        grid = OccupancyGrid.empty(self.bounds, self.cell_size if cell_size is None else cell_size)
        count = np.zeros(grid.shape, dtype=np.int32)
        leaving: dict[int, list[tuple[tuple[slice, slice], np.ndarray]]] = {}
        static = self._blocking()
        for level in self.levels:
            for obstacle in static:
                if obstacle.level == level and (cells := footprint_cells(obstacle.footprint, grid)):
                    count[cells[0]] += cells[1]
                    if obstacle.below is not None:
                        leaving.setdefault(obstacle.below, []).append(cells)
            for where, mask in leaving.pop(level, ()):
                count[where] -= mask
            yield level, OccupancyGrid(grid.origin, grid.cell_size, grid.blocked | (count > 0))
