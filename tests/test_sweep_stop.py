"""Stopping a pool sweep: workers die with a driver killed by SIGKILL (no orphan goes on writing),
a restarted sweep resumes every run with each sample exactly once, Ctrl-C cancels the runs that
have not started, and a second writer (sweep or run) is refused."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from mfrl.cli import main
from mfrl.runlog import count_lines
from mfrl.sweep import load_sweep, run_sweep
from scenes import scene_xml

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/stat").exists(), reason="finds the sweep's workers in /proc"
)

SWEEP = """
agents = ["qlearning"]  # never converges: a run takes its whole budget
seeds = {seeds}
[config]
scene = "tiny.xml"
ladder = ["grid", "grid"]
max_samples = {budget}
max_episode_steps = 50
eval.episodes = 2
"""


def sweep_file(tmp_path: Path, seeds: int, budget: int) -> Path:
    (tmp_path / "tiny.xml").write_text(scene_xml("", half=2.5, model="tiny"))
    path = tmp_path / "s.toml"
    path.write_text(SWEEP.format(seeds=seeds, budget=budget))
    return path


#: The driver as a terminal starts it: Ctrl-C at its default, whatever this process inherited
#: (a test runner started in the background, or a library here, can leave SIGINT ignored, and
#: an ignored signal stays ignored across exec).
DRIVER = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "sys.argv[0] = 'mfrl'; runpy.run_module('mfrl.cli', run_name='__main__')"
)


def start_sweep(path: Path, out: Path) -> subprocess.Popen:
    """The sweep driver in a session of its own (a terminal's Ctrl-C reaches its group)."""
    command = ["sweep", str(path), "--out", str(out), "--workers", "2", "--quiet", "--no-plots"]
    return subprocess.Popen(
        [sys.executable, "-c", DRIVER, *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def sig_ignored(pid: int) -> bool | None:
    """Whether process ``pid`` ignores SIGINT (its /proc status ``SigIgn`` mask)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    mask = next(int(x.split()[1], 16) for x in text.splitlines() if x.startswith("SigIgn:"))
    return bool(mask & (1 << (signal.SIGINT - 1)))


def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()  # state, ppid, pgrp, ...


def children(pid: int) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (st := _stat(int(d.name))) and int(st[1]) == pid:
            kids.append(int(d.name))
    return kids


def running(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")  # a zombie has let its files go


def wait_until(condition, what: str, bound_s: float = 180.0) -> None:
    deadline = time.monotonic() + bound_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def logs(out: Path) -> dict[str, Path]:
    return {p.parent.name: p for p in (out / "runs").glob("*/samples.jsonl")}


def started(out: Path, n: int, lines: int) -> bool:
    return sum(count_lines(p) >= lines for p in logs(out).values()) >= n


def end_session(proc: subprocess.Popen) -> None:
    """Clean up after a failed test: kill whatever is left of the driver's session."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def snapshot(out: Path) -> dict[str, tuple[int, bool]]:
    """Each started run: its complete log lines, and whether it has finished (summary.json)."""
    return {r: (count_lines(p), (p.parent / "summary.json").exists()) for r, p in logs(out).items()}


@pytest.mark.timeout(900)
def test_sigkill_of_the_driver_kills_its_workers_and_a_restart_loses_and_repeats_nothing(
    tmp_path,
):
    budget = 1500
    path, out = sweep_file(tmp_path, seeds=4, budget=budget), tmp_path / "out"
    driver = start_sweep(path, out)
    try:
        wait_until(lambda: started(out, 2, 30), "two runs under way")
        workers = children(driver.pid)
        assert workers
        driver.kill()  # SIGKILL: the driver runs no clean-up at all
        driver.wait()
        at_kill = snapshot(out)
        wait_until(lambda: not any(map(running, workers)), "the workers to die", 60)
    finally:
        end_session(driver)
    # Nothing went on after the driver died: no queued run started, no run went on or finished
    # (a worker may have had one line in flight).
    after = snapshot(out)
    assert after.keys() == at_kill.keys()
    for run, (lines, done) in after.items():
        assert lines - at_kill[run][0] <= 1 and done == at_kill[run][1], run
    unfinished = {run: lines for run, (lines, done) in after.items() if not done}
    assert unfinished, "every started run had finished: the driver was not killed mid-run"
    restarted = start_sweep(path, out)
    try:
        stdout, stderr = restarted.communicate(timeout=800)
    finally:
        end_session(restarted)
    assert restarted.returncode == 0, stderr
    assert f"ran {4 - (len(after) - len(unfinished))}, " in stdout and "failed 0" in stdout
    assert len(logs(out)) == 4
    for run, log in logs(out).items():
        ids = [json.loads(line)["i"] for line in log.read_text().splitlines()]
        assert ids == list(range(budget)), run  # continuous and unique
        summary = json.loads((log.parent / "summary.json").read_text())
        assert summary["total_samples"] == len(ids) == sum(summary["samples_per_rung"])
        assert summary["resumed_samples"] == unfinished.get(run, 0), run


@pytest.mark.timeout(600)
def test_ctrl_c_cancels_queued_runs_and_stops_the_workers(tmp_path):
    path, out = sweep_file(tmp_path, seeds=6, budget=1_000_000), tmp_path / "out"
    driver = start_sweep(path, out)
    try:
        wait_until(lambda: started(out, 2, 20) or driver.poll() is not None, "two runs under way")
        assert driver.poll() is None, driver.communicate()[1]
        workers = children(driver.pid)
        ignored = sig_ignored(driver.pid)
        os.killpg(driver.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends
        try:
            _, stderr = driver.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the driver did not stop on SIGINT (SIGINT ignored: {ignored})")
        wait_until(lambda: not any(map(running, workers)), "the workers to stop", 60)
    finally:
        end_session(driver)
    assert driver.returncode == 130 and "interrupted" in stderr
    assert len(logs(out)) == 2  # the four queued runs never started
    assert not list(out.glob("runs/*/summary.json"))


@pytest.mark.timeout(300)
def test_a_second_sweep_on_one_directory_is_refused(tmp_path):
    path, out = sweep_file(tmp_path, seeds=1, budget=10_000), tmp_path / "out"
    first = threading.Thread(
        target=run_sweep, args=(load_sweep(path), out), kwargs={"progress": False, "plots": False}
    )
    first.start()
    try:
        wait_until(lambda: started(out, 1, 20) or not first.is_alive(), "the first sweep's run")
        again = CliRunner().invoke(main, ["sweep", str(path), "--out", str(out), "--quiet"])
    finally:
        first.join()
    assert again.exit_code == 2, again.output
    assert again.output.splitlines()[-1].startswith(f"error: {out} is in use by pid {os.getpid()}")
    assert count_lines(out / "runs" / "qlearning__s0" / "samples.jsonl") == 10_000


HOLD = """
import sys
from mfrl.rundir_lock import acquire
lock = acquire(sys.argv[1])
print("ready", flush=True)
sys.stdin.readline()
"""


@pytest.mark.timeout(300)
def test_a_run_another_writer_holds_fails_alone(tmp_path):
    path, out = sweep_file(tmp_path, seeds=2, budget=40), tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out / "runs" / "qlearning__s1")],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline() == "ready\n"
        result = run_sweep(load_sweep(path), out, workers=1, progress=False, plots=False)
    finally:
        holder.kill()
        holder.wait()
    assert result.ran == 1 and list(result.failed) == ["qlearning__s1"]
    assert f"is in use by pid {holder.pid}" in result.failed["qlearning__s1"]
    again = run_sweep(load_sweep(path), out, workers=1, progress=False, plots=False)
    assert (again.ran, again.skipped, again.failed) == (1, 1, {})
