"""The checks a scene passes on loading: start and goal in free cells, the goal reachable.

When the goal is cut off, :func:`cut_obstacles` names the obstacles that wall the start in, so
the author knows what to move (docs/scenes.md, "Errors").
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from mfrl.errors import SceneError
from mfrl.world.grid import OccupancyGrid
from mfrl.world.scene.model import Obstacle, Scene

__all__ = ["CUT_NAMES", "check_reachable", "check_sites", "cut_obstacles"]

#: The unreachable-goal error names at most this many obstacles.
CUT_NAMES = 8


def _fmt(xy) -> str:
    return f"({xy[0]:g}, {xy[1]:g})"


def check_sites(scene: Scene, sites: dict[str, tuple[np.ndarray, int | None]]) -> None:
    """Start and goal lie inside the arena, outside every obstacle of any level that meets the
    flight band, in free cells."""
    xmin, ymin, xmax, ymax = scene.bounds
    grid = OccupancyGrid.empty(scene.bounds, scene.cell_size)
    for name, (xy, line) in sites.items():
        element = f'site name="{name}"'
        eps = 1e-9
        if not (xmin - eps <= xy[0] <= xmax + eps and ymin - eps <= xy[1] <= ymax + eps):
            raise SceneError(
                scene.path,
                f"{name} {_fmt(xy)} lies outside the arena [{xmin:g}, {xmax:g}] x "
                f"[{ymin:g}, {ymax:g}]",
                element,
                line,
            )
        cell = grid.cell_of(xy)
        square = grid.centre(cell)
        for ob in scene.obstacles:
            if ob.moving or not scene.blocks(ob):  # absent from the grid, like the occupancy
                continue
            reach = ob.footprint.half_extent() + 0.5 * grid.cell_size
            if (np.abs(square - ob.footprint.centre) >= reach).any():
                continue  # the footprint's bounding box misses the site's cell
            if ob.contains(xy):
                what = f"inside obstacle '{ob.name}' ({ob.span})"
            elif ob.overlaps(square, grid.cell_size)[0]:
                what = f"in cell {cell}, which obstacle '{ob.name}' ({ob.span}) blocks"
            else:
                continue
            raise SceneError(scene.path, f"{name} {_fmt(xy)} lies {what}", element, line)


def check_reachable(scene: Scene, goal_line: int | None) -> None:
    """The goal can be reached from the start at every ladder level (the occupancy changes only
    at the levels in ``scene.levels``)."""
    for level, grid in scene.occupancies():
        start, goal = grid.cell_of(scene.start), grid.cell_of(scene.goal)
        region = grid.region_of(start)
        if region[goal]:
            continue
        cut = cut_obstacles(scene, grid, level, region, grid.region_of(goal))
        names = ", ".join(f"'{o.name}' ({o.span})" for o in cut[:CUT_NAMES])
        more = f" and {len(cut) - CUT_NAMES} more" if len(cut) > CUT_NAMES else ""
        why = f"cut off by {names}{more}" if cut else "cut off by the arena's edge"
        raise SceneError(
            scene.path,
            f"goal {_fmt(scene.goal)} is unreachable from start {_fmt(scene.start)} at "
            f"level {level} (cell size {scene.cell_size:g} m): {why}",
            'site name="goal"',
            goal_line,
        )


def cut_obstacles(
    scene: Scene, grid: OccupancyGrid, level: int, region: np.ndarray, goal_region: np.ndarray
) -> list[Obstacle]:
    """The static obstacles (that exist at ``level`` and meet the flight band) that wall in
    ``region``, the free cells reachable from the start, and so keep it from ``goal_region``.

    Of the obstacles that block a cell next to ``region``: those that also block a cell next to
    ``goal_region`` (a wall between the two) if there are any; else those that also border
    free cells outside ``region`` (a wall between it and another pocket); else all of them.
    """
    outside = OccupancyGrid.empty(scene.bounds, grid.cell_size).blocked
    walls = grid.blocked & ~outside

    def next_to(mask: np.ndarray) -> np.ndarray:
        return ndimage.binary_dilation(mask, structure=ndimage.generate_binary_structure(2, 1))

    around = next_to(region) & walls
    cells = {
        "start": around,
        "goal": next_to(goal_region) & walls,
        "other": next_to(~grid.blocked & ~region) & walls,
    }
    candidates = np.flatnonzero(around.ravel() | cells["goal"].ravel() | cells["other"].ravel())
    centres = grid.centres()[candidates]
    touches: dict[str, list[Obstacle]] = {key: [] for key in cells}
    for ob in scene.obstacles_at(level):
        if ob.moving or not scene.blocks(ob):
            continue
        hit = candidates[ob.overlaps(centres, grid.cell_size)]
        for key, mask in cells.items():
            if mask.ravel()[hit].any():
                touches[key].append(ob)
    start = touches["start"]
    for other in (touches["goal"], touches["other"]):
        both = [o for o in start if any(o is x for x in other)]
        if both:
            return both
    return start
