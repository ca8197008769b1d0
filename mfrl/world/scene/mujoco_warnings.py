"""MuJoCo's warnings while a scene is read, kept instead of printed.

MuJoCo prints a warning such as ``WARNING: XML contains a 'NaN'`` on standard output, beside the
one-line error a bad scene gets. While :func:`captured` is active its warnings are collected; a
scene that still loads is then refused naming the first element with a non-finite number.
"""

from __future__ import annotations

import math
import threading
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import mujoco

from mfrl.errors import SceneError

#: MuJoCo's warning handler is one per process.
_lock = threading.Lock()


@contextmanager
def captured() -> Iterator[list[str]]:
    """Collect MuJoCo's warnings (not printed) for the block."""
    got: list[str] = []
    with _lock:
        old = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(got.append)
        try:
            yield got
        finally:
            mujoco.set_mju_user_warning(old)


def refuse(path: Path, warnings: list[str], root: ET.Element, lines: dict[int, int]) -> None:
    """Raise one SceneError for MuJoCo's warnings: the first element whose attribute holds a
    non-finite number, else MuJoCo's first warning."""
    if not warnings:
        return
    for element in root.iter():
        for attr, value in element.attrib.items():
            if any(_non_finite(token) for token in value.split()):
                name = element.get("name")
                tag = f'{element.tag} name="{name}"' if name else element.tag
                raise SceneError(
                    path,
                    f"{attr}={value!r}: every number must be finite",
                    tag,
                    lines.get(id(element)),
                )
    raise SceneError(path, f"MuJoCo: {' '.join(warnings[0].split())}")


def _non_finite(token: str) -> bool:
    try:
        return not math.isfinite(float(token))
    except ValueError:
        return False
