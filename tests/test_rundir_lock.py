"""One writer per directory: the lock refuses a second writer, in this process or another, names
the holder, and is free again the moment its holder dies (kill -9 included)."""

import os
import signal
import socket
import subprocess
import sys
import threading

import pytest

from mfrl import rundir_lock
from mfrl.rundir_lock import DirectoryBusyError, acquire, claim, holder, park

HOLD = """
import sys
from mfrl.rundir_lock import acquire
lock = acquire(sys.argv[1])
print("ready", flush=True)
sys.stdin.readline()
"""


def hold_in_subprocess(directory) -> subprocess.Popen:
    """A process that holds ``directory`` until its stdin closes; returns once it holds it."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(directory)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline() == "ready\n"
    return proc


@pytest.mark.timeout(120)
def test_another_process_is_refused_naming_pid_and_host_until_it_dies(tmp_path):
    d = tmp_path / "run"
    proc = hold_in_subprocess(d)
    try:
        with pytest.raises(DirectoryBusyError) as e:
            acquire(d)
        assert f"pid {proc.pid} on host {socket.gethostname()}" in str(e.value)
        assert str(d) in str(e.value) and "\n" not in str(e.value)
        assert holder(d)["pid"] == proc.pid
    finally:
        proc.kill()  # SIGKILL: no clean-up runs, the kernel drops the lock
        proc.wait()
    assert holder(d) is None
    assert (d / rundir_lock.RUN_LOCK).exists()  # a lock file left behind blocks no one
    acquire(d).release()


def test_one_process_holds_a_directory_once(tmp_path):
    lock = acquire(tmp_path)
    with pytest.raises(DirectoryBusyError, match=f"pid {os.getpid()} .*this process"):
        acquire(tmp_path)
    with pytest.raises(DirectoryBusyError), claim(tmp_path):  # nor claimed while active
        pass
    lock.release()
    lock.release()  # idempotent
    assert holder(tmp_path) is None
    with claim(tmp_path):
        assert holder(tmp_path)["pid"] == os.getpid()
    assert holder(tmp_path) is None


def test_claim_takes_over_a_parked_lock_and_releases_it(tmp_path):
    lock = acquire(tmp_path)
    park(lock)
    with pytest.raises(DirectoryBusyError):  # parked still means held
        acquire(tmp_path)
    with claim(tmp_path) as claimed:
        assert claimed is lock
    assert not lock.held and holder(tmp_path) is None


def test_racing_threads_get_one_lock(tmp_path):
    n = 8
    barrier = threading.Barrier(n)
    won, refused = [], []

    def race() -> None:
        barrier.wait()
        try:
            won.append(acquire(tmp_path / "run"))
        except DirectoryBusyError as e:
            refused.append(e)

    threads = [threading.Thread(target=race) for _ in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(won) == 1 and len(refused) == n - 1
    won[0].release()


@pytest.mark.timeout(120)
def test_a_dead_holder_frees_the_directory_for_a_new_writer(tmp_path):
    proc = hold_in_subprocess(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    with claim(tmp_path):
        pass
