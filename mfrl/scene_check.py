"""``mfrl scene check FILE``: validate a scene and report what each ladder level sees."""

from __future__ import annotations

import textwrap
from pathlib import Path

from mfrl.world.grid import OccupancyGrid
from mfrl.world.scene import load_scene

__all__ = ["check_scene"]

_INDENT = " " * 12


def _xy(v) -> str:
    return f"({v[0]:g}, {v[1]:g})"


def check_scene(path: str | Path) -> str:
    """Load and validate the scene at ``path``; return the report (raises SceneError)."""
    scene = load_scene(path)
    xmin, ymin, xmax, ymax = scene.bounds
    grid = OccupancyGrid.empty(scene.bounds, scene.cell_size)
    outside = grid.blocked
    nx, ny = grid.shape
    start, goal = grid.cell_of(scene.start), grid.cell_of(scene.goal)
    r = scene.rewards
    lines = [
        f"scene       {scene.path}",
        f"arena       x {xmin:g} .. {xmax:g} m, y {ymin:g} .. {ymax:g} m "
        f"({xmax - xmin:g} x {ymax - ymin:g} m)",
        f"cell size   {scene.cell_size:g} m: {nx} x {ny} = {grid.n_cells} cells"
        + (f" ({int(outside.sum())} outside the arena)" if outside.any() else ""),
        f"altitude    {scene.altitude:g} m",
        f"band        {scene.band[0]:g} .. {scene.band[1]:g} m (altitude +- clearance "
        f"{scene.clearance:g} m): obstacles block where they meet it",
        f"rewards     goal {r.goal:+g}, step {r.step:+g}, collision {r.collision:+g}",
        f"start       {_xy(scene.start)} in cell {start}",
        f"goal        {_xy(scene.goal)} in cell {goal}",
    ]
    seen = {  # by each level where obstacles appear: blocked cells, moves to the goal
        level: (int((g.blocked & ~outside).sum()), g.shortest_path_steps(start, goal))
        for level, g in scene.occupancies()
    }
    for level in range(scene.max_level + 1):
        obstacles = scene.obstacles_at(level)
        n_blocked, steps = seen[max(v for v in seen if v <= level)]
        names = ", ".join(f"{o.name} ({o.geom_type})" for o in obstacles) or "none"
        listing = textwrap.wrap(
            f"{len(obstacles)} obstacle{'s' * (len(obstacles) != 1)}: {names}",
            width=100 - len(_INDENT),
        )
        lines.append(f"level {level:<6d}{listing[0]}")
        lines.extend(_INDENT + more for more in listing[1:])
        path = "unreachable" if steps is None else f"reachable in {steps} moves"
        lines.append(f"{_INDENT}{n_blocked} blocked cells; goal {path}")
        passed = [(o.name, o.passes(scene.band)) for o in obstacles]
        ways = (("under", "flown under (above the band)"), ("over", "flown over (below it)"))
        for way, what in ways:
            names = [name for name, w in passed if w == way]
            if names:
                text = f"{len(names)} {what}: {', '.join(names)}"
                lines.extend(_INDENT + t for t in textwrap.wrap(text, width=100 - len(_INDENT)))
    return "\n".join(lines)
