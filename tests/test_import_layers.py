"""The import-layer contracts of pyproject.toml's [tool.importlinter] hold (docs/architecture.md).

A broken contract fails here with lint-imports' report: which import, on which line, breaks it.
"""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_layer_contracts_hold():
    lint = Path(sys.executable).with_name("lint-imports")
    if not lint.exists():
        pytest.fail(f"{lint} is missing: install the test extra (import-linter)")
    done = subprocess.run(
        [str(lint), "--no-cache", "--config", str(ROOT / "pyproject.toml")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    report = done.stdout + done.stderr
    assert done.returncode == 0, report
    assert "0 broken" in report, report


def test_the_command_line_starts_without_the_numerical_stack():
    """``mfrl --help`` loads click and the command modules, not numpy, scipy or MuJoCo."""
    code = "import sys, mfrl.cli; print(sorted({'numpy', 'scipy', 'mujoco'} & set(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_every_module_has_a_place_in_the_contracts():
    """A new top-level module must be placed in the layers (or named by another contract)."""
    import pkgutil
    import tomllib

    import mfrl

    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    named = set()
    for c in contracts["contracts"]:
        prefixes = [f"{p}." for p in c.get("containers", [])] or [""]  # layers inside a package
        for key in ("layers", "source_modules", "modules"):
            for entry in c.get(key, []):
                for m in entry.replace(":", "|").split("|"):
                    named |= {(p + m.strip()).split(".")[1] for p in prefixes}
    modules = {m.name for m in pkgutil.iter_modules(mfrl.__path__) if not m.name.startswith("_")}
    assert modules - named == set()
