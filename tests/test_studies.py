"""The study files of benchmarks/studies/: every one loads (every run's config and scene checked);
the suite studies run the whole scene suite with the evaluation protocol, their run ids do not
depend on the checkout, and ``mfrl sweep FILE --ray ADDRESS`` runs a slice of one on an existing
Ray cluster (a local one started here)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from mfrl.config import SCENES_DIR
from mfrl.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "benchmarks" / "studies"
SUITE = sorted(f"suite/{p.stem}" for p in (SCENES_DIR / "suite").glob("*.xml"))
LEARNERS = ["ar-mfrl", "gp-mfrl", "gp-single", "rmax-mfrl"]


@pytest.mark.parametrize("path", sorted(STUDIES.glob("*.toml")), ids=lambda p: p.name)
def test_every_study_file_loads(path):
    sweep = load_sweep(path)
    assert sweep.n_runs == len(sweep.runs()) > 0


@pytest.mark.parametrize(
    ("name", "ladder", "seeds"),
    [
        ("suite_grid.toml", ["grid", "grid"], 20),
        ("suite_mujoco.toml", ["grid", "mujoco", "mujoco-wind"], 5),
    ],
)
def test_the_suite_studies_run_the_suite_with_the_protocol(name, ladder, seeds):
    sweep = load_sweep(STUDIES / name)
    assert [label for label, _ in sweep.agents] == LEARNERS
    assert len(sweep.seeds) >= seeds
    assert sweep.base["ladder"] == ladder and sweep.base["eval"]["curve"] == "protocol"
    if ladder == ["grid", "grid"]:
        assert sweep.vary["scene"] == SUITE  # every world of the suite
    else:
        assert set(sweep.vary["scene"]) < set(SUITE)
    for run in sweep.runs()[:3]:
        assert str(ROOT) not in run.id and run.config["scene"].startswith("suite/")


@pytest.mark.timeout(900)
def test_a_slice_of_the_suite_study_runs_on_a_ray_cluster(tmp_path):
    """A Ray cluster (started here, its head on a free port) and ``mfrl sweep --ray ADDRESS``
    joining it from another process, as on a real cluster."""
    ray = pytest.importorskip("ray")
    from mfrl.sweep.ray_backend import LOCAL_START_WAITS

    with pytest.MonkeyPatch.context() as mp:
        for key, seconds in LOCAL_START_WAITS.items():  # generous: this machine is loaded
            mp.setenv(key, seconds)
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        address = ray.get_runtime_context().gcs_address
        run = "gp-single__scene=suite%2Fmaze_11x11_shortcuts_s1__s0"
        out = tmp_path / "sweep"
        args = ["sweep", str(STUDIES / "suite_grid.toml"), "--ray", address, "--only", run]
        done = subprocess.run(
            [sys.executable, "-m", "mfrl.cli", *args, "--out", str(out), "--quiet", "--no-plots"],
            capture_output=True,
            text=True,
            timeout=800,
            cwd=tmp_path,
        )
    finally:
        ray.shutdown()
    assert done.returncode == 0, done.stdout + done.stderr
    assert "--only: 1 of them" in done.stdout and "ran 1, skipped 0" in done.stdout
    (row,) = pq.read_table(out / "results.parquet").to_pylist()
    assert row["run"] == run and row["scene_name"] == "maze_11x11_shortcuts_s1"
    assert row["optimal_return"] is not None and row["m2_top_samples_to_optimal"] is not None
