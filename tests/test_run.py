"""End to end: `mfrl run` on grid rungs, its run directory, and resuming after kill -9."""

import json
import os
import signal
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path

import pytest
from click.testing import CliRunner

from mfrl.cli import main
from mfrl.runlog import read_samples

SUMMARY_KEYS = {
    "converged",
    "rungs",
    "samples_per_rung",
    "switches",
    "top_rung_samples",
    "wall_s",
    "eval",
}


@pytest.fixture(scope="module")
def grid_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "r"
    result = CliRunner().invoke(
        main, ["run", "--ladder", "grid,grid", "--seed", "0", "--out", str(out), "--quiet"]
    )
    assert result.exit_code == 0, result.output
    return out


def test_run_directory_is_complete(grid_run):
    for name in (
        "config.toml",
        "samples.jsonl",
        "summary.json",
        "switching.png",
        "variance.png",
        "policy.png",
    ):
        assert (grid_run / name).stat().st_size > 0, name


def test_summary_is_machine_readable(grid_run):
    s = json.loads((grid_run / "summary.json").read_text())
    assert set(s) >= SUMMARY_KEYS
    assert s["rungs"] == ["grid", "grid"]
    assert sum(s["samples_per_rung"]) == s["total_samples"]
    assert s["top_rung_samples"] == s["samples_per_rung"][-1]
    assert set(s["eval"]) >= {"episodes", "success_rate", "path_ratio"}
    assert s["eval"]["episodes"] >= 20
    # The log holds every learning sample and nothing else (evaluation is not logged).
    samples = list(read_samples(grid_run / "samples.jsonl"))
    assert len(samples) == s["total_samples"]
    assert [x.i for x in samples] == list(range(len(samples)))
    assert s["switches"] == sum(a.rung_index != b.rung_index for a, b in pairwise(samples))


def test_learns_a_good_policy(grid_run):
    s = json.loads((grid_run / "summary.json").read_text())
    assert s["converged"]
    assert s["eval"]["success_rate"] >= 0.95
    assert s["eval"]["path_ratio"] <= 1.25
    assert s["switches"] >= 1 and s["samples_per_rung"][0] > 0


def test_each_log_line_has_rung_state_action_next_state_reward_variance(grid_run):
    line = json.loads((grid_run / "samples.jsonl").read_text().splitlines()[0])
    assert {"rung", "state", "action", "next_state", "reward", "variance"} <= set(line)


def test_resolved_config_repeats_the_run(grid_run, tmp_path):
    out = tmp_path / "again"
    r = CliRunner().invoke(
        main, ["run", "--config", str(grid_run / "config.toml"), "--out", str(out), "--quiet"]
    )
    assert r.exit_code == 0, r.output
    a = json.loads((grid_run / "summary.json").read_text())
    b = json.loads((out / "summary.json").read_text())
    assert a["samples_per_rung"] == b["samples_per_rung"]


def test_refuses_to_overwrite_a_run(grid_run):
    r = CliRunner().invoke(main, ["run", "--ladder", "grid,grid", "--out", str(grid_run)])
    assert r.exit_code == 2
    assert "--resume" in r.output


def test_bad_config_value_exits_2_naming_the_key(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[agent]\ngamma = 2.0\n")
    r = CliRunner().invoke(main, ["run", "--config", str(cfg), "--out", str(tmp_path / "x")])
    assert r.exit_code == 2
    assert "agent.gamma" in r.output and "bad.toml" in r.output


def test_unknown_rung_exits_2():
    r = CliRunner().invoke(main, ["run", "--ladder", "grid,warp"])
    assert r.exit_code == 2
    assert "ladder[1]" in r.output and "allowed" in r.output


def test_resume_after_kill_loses_and_repeats_nothing(tmp_path):
    """kill -9 a run mid-way; --resume finishes it with every sample exactly once."""
    cfg = tmp_path / "long.toml"
    # converge = 0 never converges, so the run takes its whole budget.
    cfg.write_text('ladder = ["grid", "grid"]\nmax_samples = 500\n[agent]\nconverge = 0.0\n')
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mfrl.cli",
            "run",
            "--config",
            str(cfg),
            "--out",
            str(out),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    log = out / "samples.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if log.exists() and log.read_bytes().count(b"\n") >= 150:
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = list(read_samples(log))
    assert 150 <= len(before) < 500, "the run ended before it could be killed"
    r = CliRunner().invoke(main, ["run", "--resume", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    after = list(read_samples(log))
    assert [s.i for s in after] == list(range(500))
    assert [vars(s) for s in after[: len(before)]] == [vars(s) for s in before]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed_samples"] == len(before)
    assert summary["total_samples"] == 500


def test_scene_check_cli(tmp_path):
    ok = CliRunner().invoke(main, ["scene", "check", "scenes/four_walls.xml"])
    assert ok.exit_code == 0 and "level 1" in ok.output
    bad = tmp_path / "broken.xml"
    bad.write_text(
        Path("scenes/four_walls.xml")
        .read_text()
        .replace(
            '<site name="goal" class="marker" pos="10 10',
            '<site name="goal" class="marker" pos="0 4',
        )
    )
    r = CliRunner().invoke(main, ["scene", "check", str(bad)])
    assert r.exit_code == 2
    assert "broken.xml" in r.output and 'site name="goal"' in r.output and "wall_B" in r.output
    missing = CliRunner().invoke(main, ["scene", "check", str(tmp_path / "nope.xml")])
    assert missing.exit_code == 2 and "nope.xml" in missing.output
