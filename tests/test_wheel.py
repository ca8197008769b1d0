"""The built wheel works outside the checkout: scenes and the vehicle model travel with it."""

import json
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(args: list[str], cwd: Path, timeout: float = 600) -> str:
    out = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{args} failed:\n{out.stdout}\n{out.stderr}"
    return out.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """A wheel built from a copy of the sources, installed in a fresh venv that borrows only the
    dependencies (not mfrl) from the test environment; returns (venv bin dir, work dir)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    files = _run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], ROOT)
    for name in files.splitlines():
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    dist = tmp / "dist"
    _run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist)], src)
    (wheel,) = dist.glob("mfrl-*.whl")
    env = tmp / "venv"
    venv.create(env, with_pip=True)
    site = next((env / "lib").glob("python3*/site-packages"))
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    bin_dir = env / "bin"
    pip = [str(bin_dir / "python"), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index"]
    _run([*pip, str(wheel)], tmp)
    work = tmp / "elsewhere"
    work.mkdir()
    return bin_dir, work


def test_wheel_carries_every_scene_and_the_vehicle_model(installed):
    bin_dir, work = installed
    code = (
        "import mfrl, mfrl.config as c, mfrl.vehicle as v;"
        "print(mfrl.__file__, c.SCENES_DIR, v.DEFAULT_MODEL)"
    )
    where, scenes, model = _run([str(bin_dir / "python"), "-c", code], work).split()
    assert not Path(where).is_relative_to(ROOT), "imported the checkout, not the wheel"
    shipped = sorted(p.name for p in (ROOT / "scenes").glob("*.xml"))
    assert sorted(p.name for p in Path(scenes).glob("*.xml")) == shipped
    assert Path(model).is_file() and not Path(model).is_relative_to(ROOT)


def test_installed_package_runs_checks_and_builds_the_vehicle(installed):
    bin_dir, work = installed
    report = _run([str(bin_dir / "mfrl"), "scene", "check", "four_walls"], work)
    assert "wall_C" in report
    code = "from mfrl.vehicle import Quadrotor; q = Quadrotor(); print(q.model.nbody)"
    assert int(_run([str(bin_dir / "python"), "-c", code], work)) > 1
    _run([str(bin_dir / "mfrl"), "run", "--ladder", "grid,grid", "--out", "r", "--quiet"], work)
    summary = json.loads((work / "r" / "summary.json").read_text())
    assert summary["converged"] is True
