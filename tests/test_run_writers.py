"""One writer per run directory: while one holds it (a prepared run, a learning `mfrl run`),
every other writer (`mfrl run`, `--resume`, `prepare()`, `execute()`, a sweep run) is refused
with one line naming the holder's pid and host."""

import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from mfrl.cli import main
from mfrl.config import load_config
from mfrl.run import execute, load_run_config, prepare
from mfrl.rundir_lock import DirectoryBusyError, holder, release
from mfrl.runlog import count_lines, read_samples
from mfrl.sweep import run_one
from scenes import scene_xml

PREPARE_AND_HOLD = """
import sys
from pathlib import Path
from mfrl.config import load_config
from mfrl.run import prepare
prepare(load_config(sys.argv[1]), Path(sys.argv[2]))
print("ready", flush=True)
sys.stdin.readline()
"""


@pytest.fixture
def config(tmp_path) -> Path:
    (tmp_path / "tiny.xml").write_text(scene_xml("", half=2.5, model="tiny"))
    path = tmp_path / "run.toml"
    path.write_text(
        f'scene = "{tmp_path / "tiny.xml"}"\nladder = ["grid", "grid"]\nmax_samples = 40\n'
        'max_episode_steps = 50\n[agent]\nname = "rmax"\n[eval]\nepisodes = 2\n'
    )
    return path


@pytest.fixture
def prepared_elsewhere(config, tmp_path):
    """A run directory another process has prepared (and so holds), and that process."""
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-c", PREPARE_AND_HOLD, str(config), str(out)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline() == "ready\n"
    yield out, proc
    proc.kill()
    proc.wait()


def names_the_holder(message: str, pid: int) -> bool:
    return f"pid {pid} on host {socket.gethostname()}" in message


@pytest.mark.timeout(300)
def test_every_other_writer_is_refused_while_a_prepared_run_holds_the_directory(
    config, prepared_elsewhere
):
    out, proc = prepared_elsewhere
    with pytest.raises(DirectoryBusyError) as e:  # both would pass "already holds a run"
        prepare(load_config(config), out)
    assert names_the_holder(str(e.value), proc.pid)
    with pytest.raises(DirectoryBusyError):
        execute(load_run_config(out), out, plots=False)
    with pytest.raises(DirectoryBusyError):
        run_one({"id": "run", "dir": str(out), "config": load_config(config).to_dict()})
    for args in (["--config", str(config), "--out", str(out)], ["--resume", str(out)]):
        r = CliRunner().invoke(main, ["run", *args, "--quiet"])
        assert r.exit_code == 2, r.output
        (line,) = r.output.splitlines()  # the refusal alone
        assert line.startswith(f"error: {out} is in use by ") and names_the_holder(line, proc.pid)
    assert not (out / "samples.jsonl").exists()
    proc.stdin.close()  # the holder ends; its run can now be continued
    proc.wait()
    r = CliRunner().invoke(main, ["run", "--resume", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    assert [s.i for s in read_samples(out / "samples.jsonl", strict=True)] == list(range(40))


def test_a_second_prepare_in_one_process_is_refused(config, tmp_path):
    cfg, out = prepare(load_config(config), tmp_path / "run")
    with pytest.raises(DirectoryBusyError, match="this process"):
        prepare(load_config(config), out)
    execute(cfg, out, plots=False)  # the prepared lock is taken over, and released at the end
    assert holder(out) is None
    with pytest.raises(Exception, match="already holds a run"):
        prepare(load_config(config), out)
    assert holder(out) is None  # a refused prepare does not keep the directory


def test_prepared_runs_race_for_the_directory_and_one_wins(config, tmp_path):
    n = 4
    barrier = threading.Barrier(n)
    won, refused = [], []

    def race() -> None:
        cfg = load_config(config)
        barrier.wait()
        try:
            won.append(prepare(cfg, tmp_path / "run"))
        except DirectoryBusyError as e:
            refused.append(e)

    threads = [threading.Thread(target=race) for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(won) == 1 and len(refused) == n - 1
    release(tmp_path / "run")


@pytest.mark.timeout(300)
def test_resume_is_refused_while_the_run_is_learning(config, tmp_path):
    config.write_text(config.read_text().replace("max_samples = 40", "max_samples = 100000"))
    out = tmp_path / "run"
    command = ["run", "--quiet", "--config", str(config), "--out", str(out)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "mfrl.cli", *command],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(lambda: count_lines(out / "samples.jsonl") >= 20, proc)
        r = CliRunner().invoke(main, ["run", "--resume", str(out), "--quiet"])
        assert r.exit_code == 2, r.output
        assert names_the_holder(r.output, proc.pid)
        assert proc.poll() is None  # the learning run goes on, untouched
    finally:
        proc.kill()
        proc.wait()
    n = count_lines(out / "samples.jsonl")
    assert [s.i for s in read_samples(out / "samples.jsonl")] == list(range(n))


def wait_for(condition, proc: subprocess.Popen, bound_s: float = 120.0) -> None:
    """Poll ``condition`` until it holds; fail if ``proc`` ends first or the bound passes."""
    deadline = time.monotonic() + bound_s
    while not condition():
        assert proc.poll() is None, "the process ended first"
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def test_readme_api_still_runs(config, tmp_path):
    cfg, run_dir = prepare(load_config(config), tmp_path / "r")
    summary = execute(cfg, run_dir, plots=False)
    assert summary["total_samples"] == 40 and isinstance(run_dir, Path)
    assert holder(run_dir) is None
