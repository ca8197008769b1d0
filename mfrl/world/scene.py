"""Scenes: one MJCF file describes the world of every rung (see docs/scenes.md).

    scene = load_scene(path)              # -> Scene, raises SceneError naming file and element
    grid = scene.occupancy(cell_size=1.0, level=0)   # -> OccupancyGrid (obstacles + outside)

MuJoCo compiles the file (world poses of geoms in nested bodies, sites, ``<custom>`` numerics);
the class hierarchy of ``<default>`` elements, which MjSpec does not expose, comes from the XML.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from xml.parsers import expat

import mujoco
import numpy as np
from scipy import ndimage

from mfrl.core import Rewards
from mfrl.errors import SceneError
from mfrl.world.grid import GridSizeError, OccupancyGrid, grid_shape

__all__ = ["Motion", "Obstacle", "OccupancyGrid", "Rewards", "Scene", "SceneError", "load_scene"]

#: Prefix of the scene's ``<custom><numeric>`` elements.
PREFIX = "mfrl:"
#: Prefix (after :data:`PREFIX`) of a mocap body's motion, ``mfrl:motion:<body>``.
MOTION = "motion:"
#: Default class of obstacle geoms (the class itself or any class nested inside it).
OBSTACLE_CLASS = "obstacle"
#: Geom types an obstacle may have, by MuJoCo type.
OBSTACLE_TYPES: dict[int, str] = {
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
}
#: Footprints overlapping a cell by less than this (metres) only touch it.
TOUCH_TOL = 1e-9
#: Highest ladder level a class ``levelN`` may name: loading checks each distinct level (one
#: rasterisation and labelling, about 0.1 s at the grid's cell cap) and ``mfrl scene check``
#: reports each (a search, about 0.5 s there). 16 levels is five times the thesis's ladder.
MAX_LEVEL = 15
#: Largest coordinate, length or motion amplitude, metres: a double resolves 1e6 to 1.2e-10 m,
#: so the footprint tests keep their TOUCH_TOL of slack anywhere inside it.
MAX_COORD = 1e6
#: Smallest cell, metres: a thousand times coarser than the double resolution at MAX_COORD, and
#: a million times TOUCH_TOL.
MIN_CELL = 1e-3
#: Largest reward magnitude and motion period (s): finite values a value function can add up.
MAX_REWARD = 1e6
MAX_PERIOD = 1e6
#: Largest scene file, bytes: the shipped scenes are under 10 KB, and MAX_OBSTACLES geoms take
#: under 1 MB.
MAX_FILE_BYTES = 4_000_000
#: Most obstacle geoms: loading rasterises each once and checks it against the start and goal;
#: 10,000 boxes on two levels loaded in about 6 s on a busy core.
MAX_OBSTACLES = 10_000

_LEVEL_RE = re.compile(r"level(\d+)")
_LINE_RE = re.compile(r"line (\d+)")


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
    """One obstacle geom, with its world pose and the lowest ladder level at which it exists.

    A moving obstacle (a geom of a mocap body) has a ``motion``; its pose is the one in the file,
    the centre of the motion.
    """

    name: str
    geom_type: str  # "box", "cylinder", "sphere", "capsule", "ellipsoid"
    level: int
    pos: np.ndarray  # (3,) world position of the geom centre (of its motion, if it moves)
    rot: np.ndarray  # (3, 3) world rotation matrix
    size: np.ndarray  # (3,) MuJoCo geom size
    motion: Motion | None = None

    @property
    def moving(self) -> bool:
        return self.motion is not None

    def overlaps(self, centres: np.ndarray, cell_size: float) -> np.ndarray:
        """Whether the footprint overlaps each square cell (rows of ``centres``) with positive area.

        ``cell_size=0`` asks instead whether each point lies strictly inside the footprint.
        """
        return self.footprint.overlaps(np.atleast_2d(centres), 0.5 * cell_size)

    @cached_property
    def footprint(self) -> _Footprint:
        """The ground footprint (computed once: the obstacle never changes)."""
        return _Footprint.of(self)

    def contains(self, xy) -> bool:
        """Whether the point ``xy`` lies strictly inside the footprint."""
        return bool(self.overlaps(np.asarray(xy, dtype=float)[:2], 0.0)[0])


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

    @property
    def max_level(self) -> int:
        return max((o.level for o in self.obstacles), default=0)

    def obstacles_at(self, level: int) -> tuple[Obstacle, ...]:
        return tuple(o for o in self.obstacles if o.level <= level)

    @property
    def motions(self) -> dict[str, Motion]:
        """The motion of every moving (mocap) body, by body name."""
        return {o.motion.body: o.motion for o in self.obstacles if o.motion is not None}

    def occupancy(self, cell_size: float | None = None, level: int = 0) -> OccupancyGrid:
        """The grid at ``cell_size`` (default the scene's) with obstacles of levels <= ``level``.

        A cell is blocked when it lies outside the arena or a static obstacle's ground footprint
        overlaps its interior with positive area (touching an edge or corner does not count).
        Moving obstacles are absent: the grid is the static map.
        """
        grid = OccupancyGrid.empty(self.bounds, self.cell_size if cell_size is None else cell_size)
        blocked = grid.blocked.copy()
        for obstacle in self.obstacles_at(level):
            if not obstacle.moving:
                _rasterise(obstacle, grid, blocked)
        return OccupancyGrid(grid.origin, grid.cell_size, blocked)

    @property
    def levels(self) -> tuple[int, ...]:
        """Level 0 and every level at which a static obstacle appears: the occupancy at level L
        is that of the highest of these <= L."""
        return tuple(sorted({0} | {o.level for o in self.obstacles if not o.moving}))

    def occupancies(self, cell_size: float | None = None) -> Iterator[tuple[int, OccupancyGrid]]:
        """``(level, occupancy(cell_size, level))`` for each of :attr:`levels`, in order, each
        built on the one before (every obstacle is rasterised once)."""
        grid = OccupancyGrid.empty(self.bounds, self.cell_size if cell_size is None else cell_size)
        blocked = grid.blocked.copy()
        for level in self.levels:
            for obstacle in self.obstacles:
                if obstacle.level == level and not obstacle.moving:
                    _rasterise(obstacle, grid, blocked)
            yield level, OccupancyGrid(grid.origin, grid.cell_size, blocked.copy())


def _rasterise(obstacle: Obstacle, grid: OccupancyGrid, blocked: np.ndarray) -> None:
    """Mark in ``blocked`` the cells of ``grid`` that the obstacle's footprint overlaps, testing
    only the cells of its bounding box."""
    fp = obstacle.footprint
    half = 0.5 * grid.cell_size
    reach = fp.half_extent() + half
    box = []
    for axis, n in enumerate(grid.shape):
        lo = (fp.centre[axis] - reach[axis] - grid.origin[axis]) / grid.cell_size - 0.5
        hi = (fp.centre[axis] + reach[axis] - grid.origin[axis]) / grid.cell_size - 0.5
        box.append((min(max(math.floor(lo), 0), n), min(max(math.ceil(hi) + 1, 0), n)))
    (x0, x1), (y0, y1) = box
    if x0 >= x1 or y0 >= y1:
        return
    if fp.axes is None and (np.abs(fp.gens).min(axis=1) == 0.0).all():
        # An axis-aligned rectangle: a cell is blocked when its centre lies strictly inside the
        # rectangle grown by the cell, axis by axis (what the general test below computes).
        grown = np.abs(fp.gens).sum(axis=0) + half - TOUCH_TOL
        inside = [
            np.abs(fp.centre[k] - (grid.origin[k] + (np.arange(a, b) + 0.5) * grid.cell_size))
            < grown[k]
            for k, (a, b) in enumerate(box)
        ]
        blocked[x0:x1, y0:y1] |= inside[0][:, None] & inside[1][None, :]
        return
    ix, iy = np.meshgrid(np.arange(x0, x1), np.arange(y0, y1), indexing="ij")
    centres = np.stack(
        [
            grid.origin[0] + (ix.ravel() + 0.5) * grid.cell_size,
            grid.origin[1] + (iy.ravel() + 0.5) * grid.cell_size,
        ],
        axis=1,
    )
    blocked[x0:x1, y0:y1] |= fp.overlaps(centres, half).reshape(x1 - x0, y1 - y0)


# --- footprints ------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Footprint:
    """A ground-plane footprint ``centre + A·disc ⊕ Σ [-1, 1]·g_i``: an ellipse plus a zonotope.

    Every supported geom projects to one: a box to a zonotope (no ellipse), a sphere or ellipsoid
    to an ellipse, a capsule or cylinder to an ellipse swept along its projected axis.
    """

    centre: np.ndarray  # (2,)
    gens: np.ndarray  # (k, 2) zonotope generators (half edges)
    axes: np.ndarray | None  # (2, 2) ellipse semi-axes as orthogonal columns, None for a point

    @classmethod
    def of(cls, ob: Obstacle) -> _Footprint:
        P = ob.rot[:2, :]  # world xy of the geom's local axes
        s = ob.size
        if ob.geom_type == "box":
            return cls._make(ob.pos[:2], (P * s).T, None)
        if ob.geom_type == "sphere":
            return cls._make(ob.pos[:2], np.zeros((0, 2)), s[0] * np.eye(2))
        if ob.geom_type == "ellipsoid":
            return cls._make(ob.pos[:2], np.zeros((0, 2)), P * s)
        if ob.geom_type == "capsule":
            return cls._make(ob.pos[:2], (P[:, 2] * s[1])[None], s[0] * np.eye(2))
        if ob.geom_type == "cylinder":
            return cls._make(ob.pos[:2], (P[:, 2] * s[1])[None], s[0] * P[:, :2])
        raise ValueError(f"unsupported obstacle type {ob.geom_type!r}")

    @classmethod
    def _make(cls, centre: np.ndarray, gens: np.ndarray, ellipse: np.ndarray | None) -> _Footprint:
        """Normalise ``ellipse`` (the image of the unit ball under this 2 x k map)."""
        gens = list(gens)
        axes = None
        if ellipse is not None:
            U, S, _ = np.linalg.svd(ellipse, full_matrices=False)
            if S[1] > 1e-12:
                axes = U * S
            elif S[0] > 1e-12:  # flat ellipse: a segment, part of the zonotope
                gens.append(U[:, 0] * S[0])
        gens = np.array([g for g in gens if np.hypot(*g) > 1e-12]).reshape(-1, 2)
        return cls(np.asarray(centre, dtype=float), gens, axes)

    def half_extent(self) -> np.ndarray:
        """Half widths of the axis-aligned bounding box."""
        ext = np.abs(self.gens).sum(axis=0)
        if self.axes is not None:
            ext = ext + np.sqrt((self.axes**2).sum(axis=1))
        return ext

    def overlaps(self, centres: np.ndarray, half: float) -> np.ndarray:
        """Positive-area overlap with squares of half width ``half`` (strict containment at 0)."""
        out = np.zeros(len(centres), dtype=bool)
        near = np.all(np.abs(centres - self.centre) < self.half_extent() + half, axis=1)
        if not near.any():
            return out
        d = self.centre - centres[near]
        gens = self.gens
        if half > 0:
            gens = np.vstack([gens, [[half, 0.0], [0.0, half]]])
        # The footprint meets the open square iff its ellipse part meets the open zonotope
        # square ⊕ (-gens); mapping the ellipse to the unit disc, iff that zonotope lies nearer
        # than 1 to the origin. Without an ellipse: iff the centre lies inside it.
        if self.axes is None:
            out[near] = _signed_distance(d, _zonotope(gens)) < -TOUCH_TOL
        else:
            S = np.linalg.norm(self.axes, axis=0)
            inv = (self.axes / S**2).T  # inverse of the orthogonal-column matrix
            sd = _signed_distance(d @ inv.T, _zonotope(gens @ inv.T))
            out[near] = sd < 1.0 - TOUCH_TOL / S.max()
        return out


def _zonotope(gens: np.ndarray) -> np.ndarray:
    """Counter-clockwise vertices of ``{Σ t_i g_i : |t_i| <= 1}`` (a single vertex if empty)."""
    if len(gens) == 0:
        return np.zeros((1, 2))
    g = np.where(((gens[:, 1] < 0) | ((gens[:, 1] == 0) & (gens[:, 0] < 0)))[:, None], -gens, gens)
    g = g[np.argsort(np.arctan2(g[:, 1], g[:, 0]))]
    steps = np.vstack([2 * g, -2 * g])
    return -g.sum(axis=0) + np.vstack([np.zeros(2), np.cumsum(steps, axis=0)[:-1]])


def _signed_distance(points: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Signed distance of each point to the convex CCW polygon ``verts`` (negative inside)."""
    a = verts
    e = np.roll(verts, -1, axis=0) - a
    ap = points[:, None, :] - a[None, :, :]
    length2 = (e**2).sum(axis=1)
    t = np.clip((ap * e).sum(axis=2) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    dist = np.linalg.norm(ap - t[..., None] * e, axis=2).min(axis=1)
    cross = e[:, 0] * ap[..., 1] - e[:, 1] * ap[..., 0]
    inside = (cross > 0).all(axis=1) if len(verts) >= 3 else np.zeros(len(points), dtype=bool)
    return np.where(inside, -dist, dist)


# --- loading ---------------------------------------------------------------------------------
def _parse_xml(path: Path) -> tuple[ET.Element, dict[int, int]]:
    """The element tree of ``path`` and the line of each element (keyed by ``id``)."""
    builder = ET.TreeBuilder()
    lines: dict[int, int] = {}
    parser = expat.ParserCreate()

    def start(tag: str, attrs: dict[str, str]) -> None:
        lines[id(builder.start(tag, attrs))] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    try:
        with path.open("rb") as f:
            parser.ParseFile(f)
    except expat.ExpatError as e:
        raise SceneError(
            path,
            f"malformed XML: {expat.errors.messages[e.code]} (column {e.offset + 1})",
            line=e.lineno,
        ) from None
    return builder.close(), lines


def _class_parents(root: ET.Element) -> dict[str, str | None]:
    """Parent of each ``<default>`` class (``main`` is the unnamed top level)."""
    parents: dict[str, str | None] = {}

    def walk(el: ET.Element, parent: str | None) -> None:
        name = el.get("class", "main")
        parents[name] = parent
        for child in el.findall("default"):
            walk(child, name)

    for top in root.findall("default"):
        walk(top, None)
    parents.setdefault("main", None)
    return parents


def _line(element) -> int | None:
    """The source line MjSpec recorded for a spec element."""
    m = _LINE_RE.search(getattr(element, "info", "") or "")
    return int(m.group(1)) if m else None


def _mujoco_error(path: Path, err: Exception) -> SceneError:
    text = " ".join(str(err).split())
    m = _LINE_RE.search(text)
    el = re.search(r"Element '(\w+)'", text)
    return SceneError(
        path,
        f"MuJoCo cannot load the scene: {text}",
        element=el.group(1) if el else None,
        line=int(m.group(1)) if m else None,
    )


def _numerics(
    path: Path,
    spec: mujoco.MjSpec,
    model: mujoco.MjModel,
    lines: dict[str, tuple[str, int | None]],
) -> dict[str, np.ndarray]:
    """The ``mfrl:*`` numerics, checked for names, value counts and ranges.

    Motions are returned under ``motion:<body>`` (``ax ay period phase_deg``). ``lines`` gets the
    element and line of each setting, by key.
    """
    counts = {"arena": 4, "cell_size": 1, "altitude": 1, "rewards": 3}
    found: dict[str, np.ndarray] = {}
    for num in spec.numerics:
        if not num.name.startswith(PREFIX):
            continue
        key = num.name[len(PREFIX) :]
        element, line = f'numeric name="{num.name}"', _line(num)
        if key.startswith(MOTION):
            found[key] = _motion_numeric(path, model, num.name, key, element, line)
            continue
        if key not in counts:
            known = ", ".join(PREFIX + k for k in (*counts, MOTION + "<body>"))
            raise SceneError(path, f"unknown scene setting (known: {known})", element, line)
        data = np.array(model.numeric(num.name).data, dtype=float)
        if data.size != counts[key]:
            raise SceneError(
                path, f"needs {counts[key]} value(s) in data, got {data.size}", element, line
            )
        if not np.isfinite(data).all():
            raise SceneError(path, f"values must be finite, got {data.tolist()}", element, line)
        if key == "arena" and not (data[0] < data[2] and data[1] < data[3]):
            raise SceneError(
                path, f"needs xmin < xmax and ymin < ymax, got {data.tolist()}", element, line
            )
        if key in ("cell_size", "altitude") and not data[0] > 0:
            raise SceneError(path, f"must be positive, got {data[0]:g}", element, line)
        low, high, unit = {
            "arena": (-MAX_COORD, MAX_COORD, " m"),
            "cell_size": (MIN_CELL, MAX_COORD, " m"),
            "altitude": (MIN_CELL, MAX_COORD, " m"),
            "rewards": (-MAX_REWARD, MAX_REWARD, ""),
        }[key]
        if not ((data >= low) & (data <= high)).all():
            raise SceneError(
                path,
                f"values must lie in [{low:g}, {high:g}]{unit}, got {data.tolist()}",
                element,
                line,
            )
        found[key] = data
        lines[key] = (element, line)
    if "arena" not in found:
        raise SceneError(
            path,
            'missing arena: add <numeric name="mfrl:arena" data="xmin ymin xmax ymax"/> '
            "inside <custom>",
            element='numeric name="mfrl:arena"',
        )
    return found


def _motion_numeric(
    path: Path, model: mujoco.MjModel, name: str, key: str, element: str, line: int | None
) -> np.ndarray:
    """``ax ay period phase_deg`` of ``mfrl:motion:<body>``, naming a mocap body."""
    body = key[len(MOTION) :]
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body) if body else -1
    if bid < 0 or model.body_mocapid[bid] < 0:
        what = "no body" if bid < 0 else "a body that is not mocap"
        raise SceneError(
            path,
            f'names {what} {body!r}; a motion needs a mocap body (mocap="true")',
            element,
            line,
        )
    data = np.array(model.numeric(name).data, dtype=float)
    if data.size != 4:
        raise SceneError(
            path,
            f"needs 4 value(s) in data (ax ay period phase_deg), got {data.size}",
            element,
            line,
        )
    if not np.isfinite(data).all():
        raise SceneError(path, f"values must be finite, got {data.tolist()}", element, line)
    if not data[2] > 0:
        raise SceneError(path, f"period must be positive, got {data[2]:g}", element, line)
    limits = ((abs(data[:2]) <= MAX_COORD).all(), data[2] <= MAX_PERIOD, abs(data[3]) <= 360)
    if not all(limits):
        raise SceneError(
            path,
            f"needs |ax|, |ay| <= {MAX_COORD:g} m, period <= {MAX_PERIOD:g} s and |phase_deg| "
            f"<= 360, got {data.tolist()}",
            element,
            line,
        )
    return data


def _level(path: Path, below: list[str], root: ET.Element, lines: dict[int, int]) -> int:
    """The level of the nearest ``levelN`` class on an obstacle's class chain ``below``."""
    for name in below:
        m = _LEVEL_RE.fullmatch(name)
        if m is None:
            continue
        digits = m.group(1)
        if len(digits) <= len(str(MAX_LEVEL)) and int(digits) <= MAX_LEVEL:
            return int(digits)
        el = next((d for d in root.iter("default") if d.get("class") == name), None)
        raise SceneError(
            path,
            f"class {name!r} names level {digits}; levels are 0 to {MAX_LEVEL}",
            f'default class="{name}"',
            lines.get(id(el)) if el is not None else None,
        )
    return 0


def _check_pose(path: Path, arrays: tuple[np.ndarray, ...], element: str, line: int | None) -> None:
    """An obstacle's world position, rotation and size are finite and within MAX_COORD."""
    pos, rot, size = arrays
    if not (np.isfinite(rot).all() and np.isfinite(pos).all() and np.isfinite(size).all()):
        raise SceneError(
            path,
            f"obstacle pose and size must be finite, got pos {pos.tolist()}, size {size.tolist()}",
            element,
            line,
        )
    if not ((abs(pos) <= MAX_COORD).all() and (size <= MAX_COORD).all()):
        raise SceneError(
            path,
            f"obstacle position and size must lie within {MAX_COORD:g} m, got pos "
            f"{pos.tolist()}, size {size.tolist()}",
            element,
            line,
        )


def _obstacles(
    path: Path,
    spec: mujoco.MjSpec,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    root: ET.Element,
    motions: dict[str, np.ndarray] | None = None,
    lines: dict[int, int] | None = None,
) -> list[Obstacle]:
    motions = motions or {}
    parents = _class_parents(root)
    obstacles = []
    for geom in spec.geoms:
        cls = geom.classname.name
        gid = geom.id
        label = geom.name or f"geom #{gid}"
        element = f'geom name="{geom.name}"' if geom.name else f"geom #{gid}"
        if cls not in parents:
            raise SceneError(path, f"uses undefined default class {cls!r}", element, _line(geom))
        chain = [cls]
        while (parent := parents[chain[-1]]) is not None:
            chain.append(parent)
        if OBSTACLE_CLASS not in chain:
            continue
        below = chain[: chain.index(OBSTACLE_CLASS) + 1]
        level = _level(path, below, root, lines or {})
        gtype = int(model.geom_type[gid])
        if gtype not in OBSTACLE_TYPES:
            kind = mujoco.mjtGeom(gtype).name.removeprefix("mjGEOM_").lower()
            allowed = ", ".join(OBSTACLE_TYPES.values())
            raise SceneError(
                path,
                f"obstacle of unsupported type {kind!r} (allowed: {allowed})",
                element,
                _line(geom),
            )
        weld = int(model.body_weldid[model.geom_bodyid[gid]])
        motion = None
        if weld != 0:
            body = model.body(weld).name
            if model.body_mocapid[weld] < 0:
                raise SceneError(
                    path,
                    "obstacle sits in a body that can move (joint); obstacles are static, or "
                    "moving in a mocap body with an mfrl:motion:<body>",
                    element,
                    _line(geom),
                )
            spec_data = motions.get(MOTION + body)
            if spec_data is None:
                raise SceneError(
                    path,
                    f"obstacle sits in mocap body {body!r}, which has no motion: add "
                    f'<numeric name="{PREFIX}{MOTION}{body}" data="ax ay period phase_deg"/>',
                    element,
                    _line(geom),
                )
            amp = np.array(spec_data[:2], dtype=float)
            amp.setflags(write=False)
            motion = Motion(body, amp, float(spec_data[2]), float(np.radians(spec_data[3])))
        arrays = (
            data.geom_xpos[gid].copy(),
            data.geom_xmat[gid].reshape(3, 3).copy(),
            model.geom_size[gid].copy(),
        )
        _check_pose(path, arrays, element, _line(geom))
        for a in arrays:
            a.setflags(write=False)
        obstacles.append(Obstacle(label, OBSTACLE_TYPES[gtype], level, *arrays, motion=motion))
        if len(obstacles) > MAX_OBSTACLES:
            raise SceneError(
                path, f"more than {MAX_OBSTACLES:,} obstacles; at most {MAX_OBSTACLES:,}", element
            )
    return obstacles


def _site(
    path: Path, spec: mujoco.MjSpec, model: mujoco.MjModel, data: mujoco.MjData, name: str
) -> tuple[np.ndarray, int | None]:
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if sid < 0:
        raise SceneError(
            path,
            f'missing {name} site: add <site name="{name}" pos="x y z"/> to <worldbody>',
            element=f'site name="{name}"',
        )
    line = next((_line(s) for s in spec.sites if s.name == name), None)
    xy = data.site_xpos[sid][:2].copy()
    if not np.isfinite(xy).all():
        raise SceneError(
            path, f"{name} position must be finite, got {xy.tolist()}", f'site name="{name}"', line
        )
    xy.setflags(write=False)
    return xy, line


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
    root, lines = _parse_xml(path)
    if root.tag != "mujoco":
        raise SceneError(path, "the root element must be <mujoco>", root.tag, lines.get(id(root)))
    for inc in root.iter("include"):
        raise SceneError(
            path, "a scene is one file: <include> is not supported", "include", lines.get(id(inc))
        )
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        model = spec.compile()
    except (ValueError, RuntimeError) as e:
        raise _mujoco_error(path, e) from None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    where: dict[str, tuple[str, int | None]] = {}
    nums = _numerics(path, spec, model, where)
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
    rewards = Rewards(*(float(v) for v in nums["rewards"])) if "rewards" in nums else Rewards()
    obstacles = _obstacles(path, spec, model, data, root, nums, lines)
    sites = {name: _site(path, spec, model, data, name) for name in ("start", "goal")}
    scene = Scene(
        path=path,
        bounds=(xmin, ymin, xmax, ymax),
        cell_size=cell_size,
        start=sites["start"][0],
        goal=sites["goal"][0],
        altitude=altitude,
        rewards=rewards,
        obstacles=tuple(obstacles),
    )
    _check_sites(scene, sites)
    _check_reachable(scene, sites["goal"][1])
    return scene


def _fmt(xy) -> str:
    return f"({xy[0]:g}, {xy[1]:g})"


def _check_sites(scene: Scene, sites: dict[str, tuple[np.ndarray, int | None]]) -> None:
    """Start and goal lie inside the arena, outside every obstacle, in free cells."""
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
            if ob.moving:  # absent from the grid, like the occupancy
                continue
            reach = ob.footprint.half_extent() + 0.5 * grid.cell_size
            if (np.abs(square - ob.footprint.centre) >= reach).any():
                continue  # the footprint's bounding box misses the site's cell
            if ob.contains(xy):
                what = f"inside obstacle '{ob.name}' (level {ob.level})"
            elif ob.overlaps(square, grid.cell_size)[0]:
                what = f"in cell {cell}, which obstacle '{ob.name}' (level {ob.level}) blocks"
            else:
                continue
            raise SceneError(scene.path, f"{name} {_fmt(xy)} lies {what}", element, line)


def _check_reachable(scene: Scene, goal_line: int | None) -> None:
    """The goal can be reached from the start at every ladder level (the occupancy changes only
    at the levels in ``scene.levels``)."""
    for level, grid in scene.occupancies():
        start, goal = grid.cell_of(scene.start), grid.cell_of(scene.goal)
        region = grid.region_of(start)
        if region[goal]:
            continue
        cut = cut_obstacles(scene, grid, level, region, grid.region_of(goal))
        names = ", ".join(f"'{o.name}' (level {o.level})" for o in cut[:CUT_NAMES])
        more = f" and {len(cut) - CUT_NAMES} more" if len(cut) > CUT_NAMES else ""
        why = f"cut off by {names}{more}" if cut else "cut off by the arena's edge"
        raise SceneError(
            scene.path,
            f"goal {_fmt(scene.goal)} is unreachable from start {_fmt(scene.start)} at "
            f"level {level} (cell size {scene.cell_size:g} m): {why}",
            'site name="goal"',
            goal_line,
        )


#: The unreachable-goal error names at most this many obstacles.
CUT_NAMES = 8


def cut_obstacles(
    scene: Scene, grid: OccupancyGrid, level: int, region: np.ndarray, goal_region: np.ndarray
) -> list[Obstacle]:
    """The static obstacles (of levels <= ``level``) that wall in ``region``, the free cells
    reachable from the start, and so keep it from ``goal_region``.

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
        if ob.moving:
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
