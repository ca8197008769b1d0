"""One grid move of a flying vehicle: what the MuJoCo and the MAVLink rungs share.

A move flies from the centre of the vehicle's cell to the centre of the neighbouring cell
(:func:`neighbour`). A target cell whose centre lies outside the arena is refused
(:func:`arena_mask`, :func:`in_arena`): the vehicle holds its cell, as in the grid rung.

**The safety layer.** While a move is flown, the horizontal rangefinder whose beam points along
the direction of travel (:func:`beam_toward`) is read. With ``r`` the distance it reads and
``ahead`` the distance still to go to the target centre, the move is unsafe when the return lies
nearer along the move than ``ahead + safety_distance`` (:func:`obstacle_ahead`): the target would
leave less than ``safety_distance`` of clearance. A beam whose hit point lies below
:data:`FLOOR_RETURN` sees the floor (a tilted vehicle), not an obstacle; one whose hit point lies
outside the scene's flight band (:attr:`Scene.band <mfrl.world.scene.Scene.band>`) sees an
obstacle the vehicle flies over or under (a tilted beam reaching a kerb or a deck), which the
grids do not count either. The default safety distance is :data:`SAFETY_FRACTION` of the cell
(:func:`default_safety_distance`). What a rung does with an unsafe move (fly back to its cell
centre, a blocked move) is the rung's; the reward and ``done`` of a move are
:func:`mfrl.core.outcome`'s, through :meth:`Rung.transition <mfrl.rungs.base.Rung.transition>`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mfrl.core import ACTIONS, MOVES
from mfrl.world.grid import OccupancyGrid
from mfrl.world.scene import Scene

__all__ = [
    "FLOOR_RETURN",
    "SAFETY_FRACTION",
    "arena_mask",
    "beam_toward",
    "default_safety_distance",
    "in_arena",
    "is_floor_return",
    "neighbour",
    "obstacle_ahead",
]

#: Default safety distance as a fraction of the cell size (0.35 m for 1-m cells).
SAFETY_FRACTION = 0.35
#: Range readings whose hit point lies below this height (m) are floor returns of a tilted beam.
FLOOR_RETURN = 0.1
#: Angle between neighbouring horizontal beams (8 beams, counter-clockwise from body forward).
BEAM_SPACING = math.pi / 4


def default_safety_distance(cell_size: float) -> float:
    """Safety distance of a vehicle rung with ``cell_size`` m cells, m."""
    return SAFETY_FRACTION * cell_size


def neighbour(cell: tuple[int, int], action: int) -> tuple[int, int]:
    """The cell ``action`` moves to from ``cell`` (it may lie off the grid)."""
    dx, dy = MOVES[action]
    return cell[0] + dx, cell[1] + dy


def arena_mask(scene: Scene, cell_size: float) -> np.ndarray:
    """Cells of a ``cell_size`` grid whose centres lie outside the arena (True), obstacles not."""
    return OccupancyGrid.empty(scene.bounds, cell_size).blocked


def in_arena(grid: OccupancyGrid, outside: np.ndarray, cell: tuple[int, int]) -> bool:
    """Whether ``cell`` is on ``grid`` and inside the arena (``outside``: :func:`arena_mask`)."""
    return grid.in_bounds(cell) and not outside[cell]


def beam_toward(action: int, yaw: float) -> int:
    """The horizontal beam (0-7, body azimuth ``k * 45`` degrees) nearest the direction of
    ``action`` for a vehicle heading ``yaw`` (rad, scene frame)."""
    ux, uy = ACTIONS[action]
    return round((math.atan2(uy, ux) - yaw) / BEAM_SPACING) % 8


def is_floor_return(distance: float, dz: float, beam_height: float) -> bool:
    """Whether a return at ``distance`` m along a beam with vertical component ``dz``, from
    ``beam_height`` m above the floor, hits the floor (below :data:`FLOOR_RETURN`)."""
    return beam_height + distance * dz < FLOOR_RETURN


def obstacle_ahead(
    distance: float,
    beam: Sequence[float],
    beam_height: float,
    position: Sequence[float],
    target: Sequence[float],
    direction: Sequence[float],
    safety: float,
    band: tuple[float, float] | None = None,
) -> bool:
    """Whether a return at ``distance`` m along the unit world vector ``beam``, seen from
    ``beam_height`` m above the floor at ``position`` (x, y), leaves less than ``safety`` m of
    clearance before ``target`` on a move along the unit vector ``direction``; floor returns
    never do, nor returns whose hit point lies outside ``band`` (bottom and top heights, m)."""
    dx, dy, dz = beam
    if is_floor_return(distance, dz, beam_height):
        return False
    if band is not None and not band[0] < beam_height + distance * dz < band[1]:
        return False
    ux, uy = direction
    ahead = max(0.0, (target[0] - position[0]) * ux + (target[1] - position[1]) * uy)
    return distance * (dx * ux + dy * uy) < ahead + safety
