"""Which geoms are obstacles and at which ladder levels they exist: the ``<default>`` classes.

A geom is an obstacle when its class chain (its class, then each parent class) passes through
:data:`~mfrl.world.scene.limits.OBSTACLE_CLASS`; the nearest ``levelN`` class on the chain below
it gives the lowest level the obstacle exists at (docs/scenes.md, "Obstacles"). MjSpec does not
expose a class's parent, so the hierarchy comes from the XML.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from mfrl.errors import SceneError
from mfrl.world.scene.limits import MAX_LEVEL, OBSTACLE_CLASS

__all__ = ["class_chain", "class_parents", "obstacle_level"]

_LEVEL_RE = re.compile(r"level(\d+)")


def class_parents(root: ET.Element) -> dict[str, str | None]:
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


def class_chain(parents: dict[str, str | None], cls: str) -> list[str] | None:
    """The classes from ``cls`` up to and including :data:`OBSTACLE_CLASS`, nearest first; None
    when ``cls`` is not an obstacle class."""
    chain = [cls]
    while (parent := parents[chain[-1]]) is not None:
        chain.append(parent)
    if OBSTACLE_CLASS not in chain:
        return None
    return chain[: chain.index(OBSTACLE_CLASS) + 1]


def obstacle_level(path: Path, below: list[str], root: ET.Element, lines: dict[int, int]) -> int:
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
