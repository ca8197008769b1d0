"""Which geoms are obstacles and at which ladder levels they exist: the ``<default>`` classes.

A geom is an obstacle when its class chain (its class, then each parent class) passes through
:data:`~mfrl.world.scene.limits.OBSTACLE_CLASS`; the nearest ``levelN`` class on the chain below
it gives the lowest level the obstacle exists at, the nearest ``belowN`` class the level from which
it no longer exists (docs/scenes.md, "Obstacles"). MjSpec does not expose a class's parent, so the
hierarchy comes from the XML.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from mfrl.errors import SceneError
from mfrl.world.scene.limits import MAX_LEVEL, OBSTACLE_CLASS

__all__ = ["class_chain", "class_parents", "obstacle_levels"]

_CLASS_RE = re.compile(r"(level|below)(\d+)")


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


def obstacle_levels(
    path: Path, chain: list[str], root: ET.Element, lines: dict[int, int]
) -> tuple[int, int | None]:
    """``(level, below)`` of an obstacle whose class chain (below ``obstacle``) is ``chain``.

    The nearest ``levelN`` class gives ``level`` (0 without one): the obstacle exists from level
    N up. The nearest ``belowN`` class gives ``below`` (None without one): it exists only at the
    levels under N. Both together: at ``level`` to ``below - 1``.
    """
    found: dict[str, tuple[int, str]] = {}
    for name in chain:
        m = _CLASS_RE.fullmatch(name)
        if m is None or m.group(1) in found:
            continue
        kind, digits = m.groups()
        low = 0 if kind == "level" else 1
        if len(digits) <= len(str(MAX_LEVEL)) and low <= int(digits) <= MAX_LEVEL:
            found[kind] = (int(digits), name)
            continue
        levels = f"levels are 0 to {MAX_LEVEL}"
        if kind == "below":
            levels = f"belowN needs N from 1 to {MAX_LEVEL} (the obstacle exists below level N)"
        raise SceneError(
            path,
            f"class {name!r} names level {digits}; {levels}",
            f'default class="{name}"',
            _class_line(root, name, lines),
        )
    level = found["level"][0] if "level" in found else 0
    if "below" not in found:
        return level, None
    below, name = found["below"]
    if below <= level:
        raise SceneError(
            path,
            f"class {name!r} keeps its obstacles below level {below}, but class "
            f"{found['level'][1]!r} puts them at level {level} and up: they exist at no level",
            f'default class="{name}"',
            _class_line(root, name, lines),
        )
    return level, below


def _class_line(root: ET.Element, name: str, lines: dict[int, int]) -> int | None:
    el = next((d for d in root.iter("default") if d.get("class") == name), None)
    return lines.get(id(el)) if el is not None else None
