"""The lower bounds in pyproject.toml are the versions uv.lock installs, the ones tested.

Where the lock forks by Python version (numpy 2.5 needs Python 3.12), the floor is the version
locked for the oldest Python the package supports."""

import re
import tomllib
from pathlib import Path

from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
BOUND = re.compile(r"^\s*([A-Za-z0-9_.-]+)\s*(>=|==)\s*([0-9][\w.]*)\s*$")


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _declared() -> list[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    deps = list(project["project"]["dependencies"])
    for extra in project["project"]["optional-dependencies"].values():
        deps += extra
    return deps + list(project["build-system"]["requires"])


def test_every_declared_dependency_has_a_floor_or_a_pin():
    assert all(BOUND.match(d) for d in _declared()), [d for d in _declared() if not BOUND.match(d)]


def test_every_lower_bound_is_the_locked_version():
    lock = tomllib.loads((ROOT / "uv.lock").read_text())
    locked: dict[str, str] = {}
    for p in lock["package"]:
        name = _norm(p["name"])
        if "version" in p and (name not in locked or Version(p["version"]) < Version(locked[name])):
            locked[name] = p["version"]
    wrong = {}
    for dep in _declared():
        name, _, version = BOUND.match(dep).groups()
        if locked.get(_norm(name)) != version:
            wrong[name] = (version, locked.get(_norm(name)))
    assert not wrong, f"declared bound vs locked version: {wrong}"
