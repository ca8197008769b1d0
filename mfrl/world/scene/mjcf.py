"""Reading a scene file: the XML and its lines, the ``mfrl:*`` numerics, obstacle geoms, sites.

MuJoCo compiles the file (world poses of geoms in nested bodies, sites, ``<custom>`` numerics);
every problem raises one :class:`~mfrl.errors.SceneError` naming the file, the element and its
line (docs/scenes.md, "Errors").
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.parsers import expat

import mujoco
import numpy as np

from mfrl.errors import SceneError
from mfrl.world.scene.levels import class_chain, class_parents, obstacle_levels
from mfrl.world.scene.limits import (
    MAX_COORD,
    MAX_OBSTACLES,
    MAX_PERIOD,
    MAX_REWARD,
    MIN_CELL,
    MOTION,
    PREFIX,
)
from mfrl.world.scene.model import Motion, Obstacle

__all__ = ["OBSTACLE_TYPES", "mujoco_error", "numerics", "obstacles", "parse_xml", "site"]

#: Geom types an obstacle may have, by MuJoCo type.
OBSTACLE_TYPES: dict[int, str] = {
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
}

_LINE_RE = re.compile(r"line (\d+)")


def parse_xml(path: Path) -> tuple[ET.Element, dict[int, int]]:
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


def _line(element) -> int | None:
    """The source line MjSpec recorded for a spec element."""
    m = _LINE_RE.search(getattr(element, "info", "") or "")
    return int(m.group(1)) if m else None


def mujoco_error(path: Path, err: Exception) -> SceneError:
    text = " ".join(str(err).split())
    m = _LINE_RE.search(text)
    el = re.search(r"Element '(\w+)'", text)
    return SceneError(
        path,
        f"MuJoCo cannot load the scene: {text}",
        element=el.group(1) if el else None,
        line=int(m.group(1)) if m else None,
    )


def numerics(
    path: Path,
    spec: mujoco.MjSpec,
    model: mujoco.MjModel,
    lines: dict[str, tuple[str, int | None]],
) -> dict[str, np.ndarray]:
    """The ``mfrl:*`` numerics, checked for names, value counts and ranges.

    Motions are returned under ``motion:<body>`` (``ax ay period phase_deg``). ``lines`` gets the
    element and line of each setting, by key.
    """
    counts = {"arena": 4, "cell_size": 1, "altitude": 1, "clearance": 1, "rewards": 3}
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
        if key in ("cell_size", "altitude", "clearance") and not data[0] > 0:
            raise SceneError(path, f"must be positive, got {data[0]:g}", element, line)
        low, high, unit = {
            "arena": (-MAX_COORD, MAX_COORD, " m"),
            "cell_size": (MIN_CELL, MAX_COORD, " m"),
            "altitude": (MIN_CELL, MAX_COORD, " m"),
            "clearance": (MIN_CELL, MAX_COORD, " m"),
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


def obstacles(
    path: Path,
    spec: mujoco.MjSpec,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    root: ET.Element,
    motions: dict[str, np.ndarray] | None = None,
    lines: dict[int, int] | None = None,
) -> list[Obstacle]:
    motions = motions or {}
    parents = class_parents(root)
    found = []
    for geom in spec.geoms:
        cls = geom.classname.name
        gid = geom.id
        label = geom.name or f"geom #{gid}"
        element = f'geom name="{geom.name}"' if geom.name else f"geom #{gid}"
        if cls not in parents:
            raise SceneError(path, f"uses undefined default class {cls!r}", element, _line(geom))
        chain = class_chain(parents, cls)
        if chain is None:
            continue
        level, below = obstacle_levels(path, chain, root, lines or {})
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
        found.append(
            Obstacle(label, OBSTACLE_TYPES[gtype], level, *arrays, motion=motion, below=below)
        )
        if len(found) > MAX_OBSTACLES:
            raise SceneError(
                path, f"more than {MAX_OBSTACLES:,} obstacles; at most {MAX_OBSTACLES:,}", element
            )
    return found


def site(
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
