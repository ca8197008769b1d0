"""Scenes: one MJCF file describes the world of every rung (see docs/scenes.md).

    scene = load_scene(path)              # -> Scene, raises SceneError naming file and element
    grid = scene.occupancy(cell_size=1.0, level=0)   # -> OccupancyGrid (obstacles + outside)

The package's modules, each with one job:

* :mod:`~mfrl.world.scene.model`: :class:`Scene`, :class:`Obstacle`, :class:`Motion`, the
  occupancy grid of each level;
* :mod:`~mfrl.world.scene.footprint`: ground footprints and their rasterisation;
* :mod:`~mfrl.world.scene.mjcf`: reading the file (XML lines, ``mfrl:*`` numerics, obstacle
  geoms, sites) with one-line errors naming file and element;
* :mod:`~mfrl.world.scene.levels`: obstacle classes and the levels they name;
* :mod:`~mfrl.world.scene.checks`: start, goal and reachability checks;
* :mod:`~mfrl.world.scene.limits`: the caps on sizes and values.

Their public names are importable from here, as before the split.
"""

from __future__ import annotations

from pathlib import Path

import mujoco

from mfrl.core import Rewards
from mfrl.errors import SceneError
from mfrl.world.grid import GridSizeError, OccupancyGrid, grid_shape
from mfrl.world.scene import mujoco_warnings
from mfrl.world.scene.checks import CUT_NAMES, check_reachable, check_sites, cut_obstacles
from mfrl.world.scene.footprint import Footprint
from mfrl.world.scene.limits import (
    MAX_COORD,
    MAX_FILE_BYTES,
    MAX_LEVEL,
    MAX_OBSTACLES,
    MAX_PERIOD,
    MAX_REWARD,
    MIN_CELL,
    MOTION,
    OBSTACLE_CLASS,
    PREFIX,
    TOUCH_TOL,
)
from mfrl.world.scene.mjcf import OBSTACLE_TYPES, mujoco_error, numerics, obstacles, parse_xml, site
from mfrl.world.scene.model import CLEARANCE, Motion, Obstacle, Scene

__all__ = [
    "CLEARANCE",
    "CUT_NAMES",
    "MAX_COORD",
    "MAX_FILE_BYTES",
    "MAX_LEVEL",
    "MAX_OBSTACLES",
    "MAX_PERIOD",
    "MAX_REWARD",
    "MIN_CELL",
    "MOTION",
    "OBSTACLE_CLASS",
    "OBSTACLE_TYPES",
    "PREFIX",
    "TOUCH_TOL",
    "Footprint",
    "Motion",
    "Obstacle",
    "OccupancyGrid",
    "Rewards",
    "Scene",
    "SceneError",
    "cut_obstacles",
    "load_scene",
]


def load_scene(path: str | Path) -> Scene:
    """Load and validate a scene file; every problem raises one SceneError."""
    path = Path(path)
    try:
        exists, is_file = path.exists(), path.is_file()
    except (OSError, ValueError) as e:  # a name too long, a NUL character
        raise SceneError(path, f"not a usable file name: {e}") from None
    if not exists:
        raise SceneError(path, "file not found")
    if not is_file:
        raise SceneError(path, "not a file")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise SceneError(path, f"larger than {MAX_FILE_BYTES:,} bytes: not a scene file")
    root, lines = parse_xml(path)
    if root.tag != "mujoco":
        raise SceneError(path, "the root element must be <mujoco>", root.tag, lines.get(id(root)))
    for inc in root.iter("include"):
        raise SceneError(
            path, "a scene is one file: <include> is not supported", "include", lines.get(id(inc))
        )
    with mujoco_warnings.captured() as warned:
        try:
            spec = mujoco.MjSpec.from_file(str(path))
            model = spec.compile()
        except (ValueError, RuntimeError) as e:
            raise mujoco_error(path, e) from None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    where: dict[str, tuple[str, int | None]] = {}
    nums = numerics(path, spec, model, where)
    xmin, ymin, xmax, ymax = (float(v) for v in nums["arena"])
    cell_size = float(nums["cell_size"][0]) if "cell_size" in nums else 1.0
    try:
        grid_shape((xmin, ymin, xmax, ymax), cell_size)
    except GridSizeError as e:
        element, line = where.get("cell_size", where["arena"])
        raise SceneError(
            path, f"the native grid is too large: {e} (docs/scenes.md, Size limits)", element, line
        ) from None
    altitude = float(nums["altitude"][0]) if "altitude" in nums else 1.0
    clearance = float(nums["clearance"][0]) if "clearance" in nums else CLEARANCE
    rewards = Rewards(*(float(v) for v in nums["rewards"])) if "rewards" in nums else Rewards()
    found = obstacles(path, spec, model, data, root, nums, lines)
    sites = {name: site(path, spec, model, data, name) for name in ("start", "goal")}
    scene = Scene(
        path=path,
        bounds=(xmin, ymin, xmax, ymax),
        cell_size=cell_size,
        start=sites["start"][0],
        goal=sites["goal"][0],
        altitude=altitude,
        rewards=rewards,
        obstacles=tuple(found),
        clearance=clearance,
    )
    check_sites(scene, sites)
    mujoco_warnings.refuse(path, warned, root, lines)  # what the checks above did not name
    check_reachable(scene, sites["goal"][1])
    return scene
