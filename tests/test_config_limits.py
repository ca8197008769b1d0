"""Config limits: every number finite and in its documented range, sizes capped, all checked when
the file is read (or, for what needs the scene, when the run is prepared) before a run directory
exists; one line naming the file, the key and the range; exit status 2."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from mfrl.cli import main
from mfrl.config import (
    MAX_RUNG_CELLS,
    RANGES,
    Range,
    gp_memory,
    load_config,
)
from mfrl.errors import ConfigError
from mfrl.gpq.config import RANGES as GPQ_RANGES
from mfrl.gpq.config import load_gpq_config
from mfrl.ladder import resolve_rungs
from mfrl.world.scene import load_scene
from scenes import scene_xml

ROOT = Path(__file__).resolve().parents[1]
NAN, INF = float("nan"), float("inf")
GRID2 = 'ladder = ["grid", "grid"]\n'


def run_cli(tmp_path: Path, text: str, *extra: str) -> tuple[int, str, Path]:
    """``mfrl run --config FILE`` on ``text``: exit status, output, the run directory asked for."""
    path = tmp_path / "c.toml"
    path.write_text(text)
    out = tmp_path / "run"
    args = ["run", "--config", str(path), "--out", str(out), "--quiet", *extra]
    result = CliRunner().invoke(main, args)
    return result.exit_code, result.output, out


@pytest.mark.parametrize(
    ("text", "key", "says"),
    [
        ("[agent]\nvi_tol = nan\n", "agent.vi_tol", "[1e-09, 1000]"),
        ("[agent]\nvi_tol = 0.0\n", "agent.vi_tol", "[1e-09, 1000]"),
        ("[agent]\nPsi = nan\n", "agent.Psi", "[0, 1e+06]"),
        ("[agent]\npsi = nan\n", "agent.psi", "[0, 1e+06]"),
        ("[agent]\nconverge = inf\n", "agent.converge", "[0, 1e+06]"),
        ("[agent]\ngamma = nan\n", "agent.gamma", "[0, 1)"),
        ("[agent]\nhistory = 1000000000\n", "agent.history", "1..1000000"),
        ("[agent]\nhistory = 30000\n", "agent.history", "exceeds max_samples"),
        ("[agent]\nvmax = -inf\n", "agent.vmax", '"auto"'),
        (GRID2 + "[[rungs]]\nnoise = nan\n", "rungs[0].noise", '[0, 1e+06] or "auto"'),
        (GRID2 + "[[rungs]]\nnoise = inf\n", "rungs[0].noise", "[0, 1e+06]"),
        (GRID2 + "[[rungs]]\ncost = nan\n", "rungs[0].cost", "(0, 1e+18]"),
        (GRID2 + "[[rungs]]\ncell_size = inf\n", "rungs[0].cell_size", "[0.001, 1e+06]"),
        (GRID2 + "[[rungs]]\ndt = nan\n", "rungs[0].dt", "(0, 600]"),
        (GRID2 + "[[rungs]]\nspeed = 0.0\n", "rungs[0].speed", "(0, 1000]"),
        (GRID2 + "[[rungs]]\nlevel = 99\n", "rungs[0].level", "0..15"),
        (GRID2 + "[[rungs]]\nwind_speed = inf\n", "rungs[0].wind_speed", "[0, 1000]"),
        ("[gp]\nlength_scales = [1.0, nan, 0.5, 0.5]\n", "gp.length_scales[1]", "[1e-09, 1e+06]"),
        ("[gp]\nsignal_var = nan\n", "gp.signal_var", "[1e-09, 1e+06]"),
        ("[gp]\nnoise_var = -1.0\n", "gp.noise_var", "[1e-09, 1e+06]"),
        ("[gp]\nrestarts = -1\n", "gp.restarts", "0..20"),
        ("[gp]\nmax_fit_points = 100000\n", "gp.max_fit_points", "1..2000"),
        ("[gp]\nsignal_var_bounds = [0.1, nan]\n", "gp.signal_var_bounds", "low <= high"),
        ("seed = -1\n", "seed", "0..4294967295"),
        ("[eval]\nseed = -1\n", "eval.seed", "0..4294967295"),
        ("[eval]\nepisodes = 100000000\n", "eval.episodes", "1..10000"),
        ("max_samples = 1000000000000\n", "max_samples", "1..1000000"),
        ("max_samples = 40000\n", "max_samples", "at most 32768 samples"),
        (
            'ladder = ["grid", "grid", "grid", "grid", "grid", "grid", "grid", "grid", "grid", '
            '"grid", "grid", "grid", "grid", "grid", "grid", "grid", "grid"]\n',
            "ladder",
            "at most 16",
        ),
        (
            'ladder = ["mavlink"]\n[[rungs]]\nfence = [-inf, -inf, inf, inf]\n',
            "rungs[0].fence",
            "min < max",
        ),
        (
            'ladder = ["mavlink"]\n[[rungs]]\nmove_timeout = inf\n',
            "rungs[0].move_timeout",
            "[0, 1e+06]",
        ),
        (
            'ladder = ["mavlink"]\n[[rungs]]\nsetpoint_rate = 1e9\n',
            "rungs[0].setpoint_rate",
            "1000 Hz",
        ),
    ],
)
def test_bad_numbers_stop_before_a_run_directory_exists(tmp_path, text, key, says):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(path)
    assert e.value.key == key and says in str(e.value), str(e.value)
    assert str(e.value).startswith(f"{path}: config key '{key}': ")
    code, output, out = run_cli(tmp_path, text)
    assert code == 2 and not out.exists()
    assert output.strip().count("\n") == 0 and output.startswith("error: ") and key in output


@pytest.mark.parametrize(
    ("text", "key", "says"),
    [
        # four_walls is 21 x 21 m: 0.001 m cells would be 441 million (3.3 GiB of float64)
        (GRID2 + "[[rungs]]\ncell_size = 0.001\n", "rungs[0].cell_size", "441,000,000 cells"),
        (GRID2 + "[[rungs]]\ncell_size = 0.05\n", "rungs[0].cell_size", "176,400 cells"),
        # MuJoCo's auto dt is 2 s per metre of cell: 400 m cells need 800 s per action
        ('ladder = ["mujoco"]\n[[rungs]]\ncell_size = 400.0\n', "rungs[0].dt", "800 s"),
    ],
)
def test_limits_that_need_the_scene_stop_before_a_run_directory_exists(tmp_path, text, key, says):
    code, output, out = run_cli(tmp_path, text)
    assert code == 2 and not out.exists(), output
    assert f"c.toml: config key '{key}'" in output and says in output


def test_a_gp_learner_needs_memory_for_its_whole_budget(tmp_path):
    assert load_config(max_samples=32768).max_samples == 32768  # the factor's 32,768 rows: 4 GiB
    with pytest.raises(ConfigError, match="at most 32768 samples"):
        load_config(max_samples=32769)  # the next doubling: 65,536 rows, 16 GiB
    qlearning = load_config(max_samples=1_000_000, agent={"name": "qlearning"})
    assert qlearning.max_samples == 1_000_000  # a table: no GP
    # On a 300 x 300 m arena (90,000 cells a rung), the posterior caches decide.
    path = tmp_path / "wide.xml"
    path.write_text(scene_xml("", half=150.0))
    scene = load_scene(path)
    with pytest.raises(ConfigError, match=r"posterior caches over 180,000 cells .*at most 1024"):
        resolve_rungs(load_config(ladder="grid,grid"), scene)
    assert resolve_rungs(load_config(ladder="grid,grid", max_samples=1024), scene)
    factor, caches = gp_memory(load_config(), [441, 441, 441])  # the default run
    assert factor == 8 * 32768 * 32769 // 2 and caches == 32 * 32768 * 1323


def test_cells_per_rung_are_capped(tmp_path):
    path = tmp_path / "wide.xml"
    path.write_text(scene_xml("", half=200.0))  # 400 x 400 cells of 1 m
    scene = load_scene(path)
    cfg = load_config(ladder="grid,grid", max_samples=100)
    with pytest.raises(ConfigError) as e:
        resolve_rungs(cfg, scene)
    assert e.value.key == "rungs[0].cell_size" and f"at most {MAX_RUNG_CELLS:,}" in str(e.value)
    assert "(auto: the scene's)" in str(e.value)
    coarse = load_config(ladder="grid", max_samples=100, rungs=[{"cell_size": 2.0}])
    assert resolve_rungs(coarse, scene)[0].cell_size == 2.0


@pytest.mark.parametrize(
    ("make", "says"),
    [
        (lambda p: p.mkdir(), "is a directory"),
        (lambda p: p.write_bytes(b"seed = 1\n\xff\xfe\n"), "not UTF-8"),
        (lambda p: p.write_bytes(b"# " + b"x" * 1_000_001), "larger than 1,000,000 bytes"),
        (lambda p: p.write_text("[agent\n"), "not valid TOML"),
        (lambda p: p.write_text("a = " + "[" * 100_000), "nests too deeply"),
        (lambda p: None, "no such file"),
    ],
)
def test_an_unreadable_config_file_is_one_line(tmp_path, make, says):
    path = tmp_path / "c.toml"
    make(path)
    with pytest.raises(ConfigError, match=says) as e:
        load_config(path)
    assert e.value.key == "--config" and str(path) in str(e.value)
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["run", "--config", str(path), "--out", str(out)])
    assert result.exit_code == 2 and says in result.output and not out.exists()
    assert "Traceback" not in result.output


@pytest.mark.parametrize(
    ("ladder", "key"),
    [
        ("grid,", "ladder[1]"),
        (",grid", "ladder[0]"),
        ("", "ladder[0]"),
        ("grid,,grid", "ladder[1]"),
    ],
)
def test_an_empty_rung_name_is_refused(ladder, key):
    with pytest.raises(ConfigError) as e:
        load_config(ladder=ladder)
    assert e.value.key == key and "empty name" in str(e.value)
    result = CliRunner().invoke(main, ["run", "--ladder", ladder, "--quiet"])
    assert result.exit_code == 2 and key in result.output


def test_a_scene_name_with_a_nul_is_refused():
    with pytest.raises(ConfigError, match="scene"):
        load_config(scene="four\0walls")


def test_ranges_reject_nan_and_infinities_and_wrong_kinds():
    r = Range(0, 1)
    assert 0 in r and 1 in r and 0.5 in r
    for bad in (NAN, INF, -INF, -1e-300, 1.0000001, True, "0.5", None):
        assert bad not in r
    assert 3 in Range(0, 10, integer=True) and 3.0 not in Range(0, 10, integer=True)
    assert 0 not in Range(0, 1, low_open=True) and 1 not in Range(0, 1, high_open=True)
    assert str(Range(0, 1, high_open=True)) == "[0, 1)" and str(Range(1, 5, integer=True)) == "1..5"


def test_every_range_is_documented():
    doc = (ROOT / "docs" / "config.md").read_text()
    section = doc.split("## Ranges and caps", 1)[1]
    for key, allowed in RANGES.items():
        name = re.escape(key.split(".")[-1])
        rows = [line for line in section.splitlines() if re.search(rf"[`.]{name}`", line)]
        assert any(str(allowed) in line for line in rows), (key, str(allowed))
    gpq_doc = (ROOT / "docs" / "gpq.md").read_text()
    for key, allowed in GPQ_RANGES.items():
        assert re.search(rf"`{re.escape(key)}`[^\n]*{re.escape(str(allowed))}", gpq_doc), key


def test_resolved_configs_read_back(tmp_path):
    """What a run writes to config.toml (every auto resolved) passes the same checks."""
    scene = load_scene(ROOT / "scenes" / "four_walls.xml")
    for ladder in ("grid,grid", "grid,mujoco,mujoco-wind"):
        cfg = load_config(ladder=ladder)
        resolved = replace(cfg, rungs=resolve_rungs(cfg, scene))
        path = tmp_path / "config.toml"
        path.write_text(resolved.to_toml())
        assert load_config(path).to_dict() == resolved.to_dict()


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        ({"task": {"sensor": {"angles_deg": [NAN, 0.0, 45.0]}}}, "task.sensor.angles_deg[0]"),
        ({"gpq": {"tol": NAN}}, "gpq.tol"),
        ({"gpq": {"n_inducing": 10**9}}, "gpq.n_inducing"),
        ({"world": {"half_size": INF}}, "world.half_size"),
        ({"world": {"static_radius": [0.4, NAN]}}, "world.static_radius[1]"),
        ({"task": {"speed": NAN}}, "task.speed"),
        ({"mfrl": {"psi": NAN}}, "mfrl.psi"),
        ({"mfrl": {"max_samples": 10**9}}, "mfrl.max_samples"),
        ({"qlearning": {"bins": 10**6}}, "qlearning.bins"),
        ({"mujoco": {"level": 10**9}}, "mujoco.level"),
        ({"seed": -1}, "seed"),
        ({"epochs_2d": 1000, "epoch_actions_2d": 1000}, "epochs_2d"),
    ],
)
def test_gpq_config_numbers_are_finite_and_bounded(overrides, key):
    with pytest.raises(ConfigError) as e:
        load_gpq_config(**overrides)
    assert e.value.key == key, str(e.value)


def test_the_config_caps_agree_with_the_scene_caps():
    import mfrl.config as config
    import mfrl.world.grid as grid
    import mfrl.world.scene as scene

    assert config.MAX_LEVEL == scene.MAX_LEVEL and config.MAX_RUNGS == scene.MAX_LEVEL + 1
    assert config.MAX_LENGTH == scene.MAX_COORD and config.MIN_CELL == scene.MIN_CELL
    assert config.MAX_RUNG_CELLS <= grid.MAX_CELLS
