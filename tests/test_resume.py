"""Resuming a run: the log must have been made with the same config and scene, every line must be
the next sample, a half-written last line is cut with a warning, replay shows progress, and a run
directory that cannot be written is one line."""

import json
import os
import shutil
import stat
import uuid
from pathlib import Path

import pytest
from click.testing import CliRunner

from mfrl.cli import main
from mfrl.config import load_config
from mfrl.run import execute, load_run_config, prepare
from mfrl.runlog import read_samples
from scenes import scene_xml

BUDGET = 60
CONFIG = f"""
scene = "tiny.xml"
ladder = ["grid", "grid"]
max_samples = {BUDGET}
max_episode_steps = 50
[agent]
name = "rmax"
[eval]
episodes = 2
"""


def make_run(root: Path) -> Path:
    """A finished run of the tiny scene, with its own scene file in ``root``."""
    (root / "tiny.xml").write_text(scene_xml("", half=2.5, model="tiny"))
    (root / "run.toml").write_text(CONFIG.replace("tiny.xml", str(root / "tiny.xml")))
    cfg, run_dir = prepare(load_config(root / "run.toml"), root / "run")
    execute(cfg, run_dir, plots=False)
    return run_dir


@pytest.fixture(scope="module")
def base_run(tmp_path_factory) -> Path:
    return make_run(tmp_path_factory.mktemp("base")).parent


@pytest.fixture
def run_dir(base_run, tmp_path) -> Path:
    """A fresh copy of the finished run (its scene file shared), summary removed."""
    shutil.copytree(base_run / "run", tmp_path / "run")
    (tmp_path / "run" / "summary.json").unlink()
    return tmp_path / "run"


def resume(run_dir: Path, *args: str):
    return CliRunner().invoke(main, ["run", "--resume", str(run_dir), *args])


def edit_config(run_dir: Path, old: str, new: str, count: int = 1) -> None:
    path = run_dir / "config.toml"
    text = path.read_text()
    assert text.count(old) == count
    path.write_text(text.replace(old, new))


def test_an_untouched_run_resumes(run_dir):
    r = resume(run_dir, "--quiet")
    assert r.exit_code == 0, r.output
    assert json.loads((run_dir / "summary.json").read_text())["resumed_samples"] == BUDGET


@pytest.mark.parametrize(
    ("old", "new", "says"),
    [
        ("seed = 0\n", "seed = 7\n", "seed 0 -> 7"),
        ('ladder = [\n    "grid",\n    "grid",\n]', 'ladder = ["grid", "grid", "grid"]', "ladder"),
        ("\nnoise = 0.1\n", "\nnoise = 0.2\n", "rungs[1].noise 0.1 -> 0.2"),
        ('name = "rmax"', 'name = "qlearning"', "agent.name 'rmax' -> 'qlearning'"),
    ],
)
def test_resume_refuses_a_config_changed_on_disk(run_dir, old, new, says):
    """Samples of two configs must never mix in one log: the refusal names what differs."""
    edit_config(run_dir, old, new)
    log = (run_dir / "samples.jsonl").read_bytes()
    r = resume(run_dir, "--quiet")
    assert r.exit_code == 2, r.output
    (error,) = [x for x in r.output.splitlines() if x.startswith("error:")]
    assert says in error and "samples.jsonl was made with another config" in error
    assert (run_dir / "samples.jsonl").read_bytes() == log
    assert not (run_dir / "summary.json").exists()


def test_resume_refuses_a_changed_scene_file(tmp_path):
    run_dir = make_run(tmp_path)
    scene = Path(load_run_config(run_dir).scene)
    scene.write_text(scene.read_text().replace('model="tiny"', 'model="tinier"'))
    r = resume(run_dir, "--quiet")
    assert r.exit_code == 2
    assert "another version of the scene file" in r.output and str(scene) in r.output


def test_how_to_reach_a_vehicle_may_change_on_resume(run_dir):
    edit_config(run_dir, '"udpin:0.0.0.0:14550"', '"tcp:127.0.0.1:5760"', count=2)
    r = resume(run_dir, "--quiet")
    assert r.exit_code == 0, r.output


def cut_log(run_dir: Path, keep: int, tail: bytes = b"") -> None:
    """Keep the first ``keep`` lines of the log, then ``tail``."""
    lines = (run_dir / "samples.jsonl").read_bytes().splitlines(keepends=True)
    (run_dir / "samples.jsonl").write_bytes(b"".join(lines[:keep]) + tail)


@pytest.mark.parametrize("tail", [b'{"i": 40, "rung": "gr', b'{"i": 40, "rung": "gr\n'])
def test_resume_cuts_a_half_written_last_line_with_a_warning(run_dir, tail):
    cut_log(run_dir, 40, tail)
    r = resume(run_dir, "--quiet")
    assert r.exit_code == 0, r.output
    assert f"warning: {run_dir / 'samples.jsonl'}:41: dropped a half-written last line" in r.output
    assert [s.i for s in read_samples(run_dir / "samples.jsonl", strict=True)] == list(
        range(BUDGET)
    )
    assert json.loads((run_dir / "summary.json").read_text())["resumed_samples"] == 40


@pytest.mark.parametrize(
    ("edit", "line", "says"),
    [
        (lambda ls: [*ls[:20], b'{"i": 20, "ru\n', *ls[21:]], 21, "not a sample"),
        (lambda ls: [*ls[:30], ls[29], *ls[30:]], 31, "i=29 where i=30 was expected: repeats"),
        (lambda ls: ls[:30] + ls[31:], 31, "i=31 where i=30 was expected: skips"),
    ],
)
def test_resume_refuses_a_log_whose_lines_are_not_its_samples(run_dir, edit, line, says):
    path = run_dir / "samples.jsonl"
    path.write_bytes(b"".join(edit(path.read_bytes().splitlines(keepends=True))))
    before = path.read_bytes()
    r = resume(run_dir, "--quiet")
    assert r.exit_code == 2, r.output
    assert f"error: {path}:{line}: " in r.output and says in r.output
    assert "Traceback" not in r.output and path.read_bytes() == before


def test_replay_reports_progress(run_dir):
    calls = []
    cfg = load_run_config(run_dir)
    execute(cfg, run_dir, plots=False, replay_progress=lambda n, total: calls.append((n, total)))
    assert calls and calls[-1] == (BUDGET, BUDGET)
    assert [n for n, _ in calls] == sorted({n for n, _ in calls})
    (run_dir / "summary.json").unlink()
    r = resume(run_dir)  # the CLI's progress bar says what it is doing
    assert r.exit_code == 0, r.output
    assert f"replaying {BUDGET} samples" in r.output and f"{BUDGET}/{BUDGET}" in r.output


@pytest.fixture
def unwritable_dir(tmp_path) -> Path:
    """A directory this process cannot create files in: read-only for a normal user; for root
    (who may write anywhere the file system allows) a sysfs directory, if there is one."""
    candidates = [tmp_path / "ro"]
    candidates[0].mkdir()
    candidates[0].chmod(stat.S_IRUSR | stat.S_IXUSR)
    candidates.append(Path("/sys/fs"))
    for d in candidates:
        probe = d / f"probe-{uuid.uuid4().hex}"
        try:
            probe.mkdir()
        except OSError:
            yield d
            break
        probe.rmdir()
    else:
        pytest.skip("no directory here is unwritable for this user")
    candidates[0].chmod(stat.S_IRWXU)


def test_a_new_run_in_an_unwritable_directory_is_one_line(base_run, unwritable_dir):
    out = unwritable_dir / "run"
    r = CliRunner().invoke(
        main, ["run", "--config", str(base_run / "run.toml"), "--out", str(out), "--quiet"]
    )
    assert r.exit_code == 2, r.output
    assert r.output.startswith(f"error: cannot write {out}") and r.output.count("\n") == 1


def test_an_output_path_through_a_file_is_one_line(base_run, tmp_path):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "run"
    r = CliRunner().invoke(
        main, ["run", "--config", str(base_run / "run.toml"), "--out", str(out), "--quiet"]
    )
    assert r.exit_code == 2, r.output
    assert r.output == f"error: cannot write {out}: Not a directory\n"


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_full_disk_is_one_line(run_dir):
    (run_dir / "summary.json").symlink_to("/dev/full")  # every write: no space left
    r = resume(run_dir, "--quiet")
    assert r.exit_code == 2, r.output
    assert f"error: cannot write {run_dir / 'summary.json'}: No space left on device" in r.output
    assert "Traceback" not in r.output


def test_a_torn_last_learning_curve_point_is_dropped(tmp_path):
    (tmp_path / "tiny.xml").write_text(scene_xml("", half=2.5, model="tiny"))
    (tmp_path / "run.toml").write_text(
        CONFIG.replace("tiny.xml", str(tmp_path / "tiny.xml"))
        + "curve_every = 10\ncurve_episodes = 1\n"
    )
    cfg, run_dir = prepare(load_config(tmp_path / "run.toml"), tmp_path / "run")
    execute(cfg, run_dir, plots=False)
    curve = run_dir / "curve.jsonl"
    lines = curve.read_text().splitlines(keepends=True)
    curve.write_text("".join(lines[:3]) + lines[3][:15])  # killed while writing a point
    r = resume(run_dir, "--quiet")
    assert r.exit_code == 0, r.output
    points = [json.loads(x) for x in curve.read_text().splitlines()]
    assert [p["top_samples"] for p in points][:3] == [10, 20, 30] and points[-1]["final"]
