"""The suite cannot hang: every test has a timeout, and a test that loops fails, the next runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_test_has_a_timeout(pytestconfig):
    assert float(pytestconfig.getini("timeout")) > 0
    assert pytestconfig.getini("timeout_method") == "signal"


def test_a_looping_test_fails_and_the_next_one_runs(tmp_path):
    (tmp_path / "test_loop.py").write_text(
        "import pytest\n\n"
        "@pytest.mark.timeout(1)\n"
        "def test_loops():\n"
        "    while True:\n"
        "        pass\n\n"
        "def test_next():\n"
        "    pass\n"
    )
    ini = str(ROOT / "pyproject.toml")
    args = ["-c", ini, "-p", "no:cacheprovider", "--rootdir", str(tmp_path), "test_loop.py"]
    result = subprocess.run(
        [sys.executable, "-m", "pytest", *args],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=tmp_path,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    assert "1 failed, 1 passed" in result.stdout and "Timeout" in result.stdout
