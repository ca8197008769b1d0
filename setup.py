"""Build hook: the wheel carries the top-level scenes/ and models/ inside the package.

Everything else about the package is declared in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

DATA = ("scenes", "models")


class BuildPyWithData(build_py):
    """Copy ``scenes/`` and ``models/`` to ``mfrl/_data/`` in the build (not in editable mode,
    where mfrl.resources reads them from the checkout)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        root = Path(__file__).resolve().parent
        for kind in DATA:
            target = Path(self.build_lib) / "mfrl" / "_data" / kind
            shutil.rmtree(target, ignore_errors=True)
            shutil.copytree(root / kind, target, ignore=shutil.ignore_patterns("*.png"))


setup(cmdclass={"build_py": BuildPyWithData})
