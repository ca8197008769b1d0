"""One writer per directory: an exclusive OS lock held for the writer's whole life.

A run directory holds ``run.lock`` (a sweep directory ``sweep.lock``). Its writer keeps the file
locked with ``flock`` and records its pid, host and start time in it; a second writer of any
kind (``mfrl run``, ``--resume``, the Python API, a sweep worker, a Ray task), in this process
or another, is refused with :class:`DirectoryBusyError` naming the holder. The kernel releases
the lock when the holder's process ends, however it ends (``kill -9`` included), so a lock file
left behind never blocks the next writer.

:func:`mfrl.run.prepare` takes the lock and *parks* it; :func:`mfrl.run.execute` claims the
parked lock (or takes a fresh one, when resuming) and releases it when it returns.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from mfrl.errors import MfrlError
from mfrl.runlog import writes_to

RUN_LOCK = "run.lock"
SWEEP_LOCK = "sweep.lock"
#: How long a refused writer waits for the holder's record to appear (it is written just after
#: the lock is taken, so a reader can come in between).
_RECORD_WAIT_S = 0.5


class DirectoryBusyError(MfrlError):
    """Another writer holds the directory; the message names its pid and host."""

    def __init__(self, directory: str | Path, holder: dict[str, Any] | None):
        self.directory = Path(directory)
        self.holder = holder
        super().__init__(f"{directory} is in use by {describe(holder)}; wait for it to finish")


def describe(holder: dict[str, Any] | None) -> str:
    """``pid 123 on host h since 2025-01-01 12:00:00`` (or that the holder is unknown)."""
    if not holder:
        return "another process (pid unknown)"
    own = holder.get("pid") == os.getpid() and holder.get("host") == socket.gethostname()
    since = f" since {holder['since']}" if holder.get("since") else ""
    return f"pid {holder.get('pid')} on host {holder.get('host')}{since}" + (
        " (this process)" if own else ""
    )


class DirLock:
    """An exclusive ``flock`` on ``directory/name``, held until :meth:`release`."""

    def __init__(self, directory: Path, name: str, fd: int):
        self.directory = directory
        self.name = name
        self._fd: int | None = fd
        self.parked = False

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Give the lock up (idempotent); the record is cleared so no one reads a stale pid."""
        with _registry_lock:
            if self._fd is None:
                return
            _registry.pop(_key(self.directory, self.name), None)
            fd, self._fd = self._fd, None
        with suppress(OSError):
            os.ftruncate(fd, 0)
        os.close(fd)  # closing the last descriptor releases the flock


_registry_lock = threading.Lock()
#: Locks this process holds, by directory and lock-file name.
_registry: dict[str, DirLock] = {}


def _key(directory: Path, name: str) -> str:
    return os.path.join(os.path.realpath(directory), name)


def acquire(directory: str | Path, name: str = RUN_LOCK) -> DirLock:
    """Create ``directory`` if needed and lock it, or raise :class:`DirectoryBusyError`
    (:class:`~mfrl.runlog.WriteError` if the directory cannot be created or written)."""
    directory = Path(directory)
    path = directory / name
    with writes_to(directory):
        directory.mkdir(parents=True, exist_ok=True)
    with _registry_lock:
        if _key(directory, name) in _registry:
            raise DirectoryBusyError(directory, read_holder(path))
        with writes_to(path):
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            locked = _try_lock(fd)
            if locked:
                with writes_to(path):
                    _write_record(fd)
        except BaseException:
            os.close(fd)
            raise
        if locked:
            lock = DirLock(directory, name, fd)
            _registry[_key(directory, name)] = lock
            return lock
    os.close(fd)
    raise DirectoryBusyError(directory, _wait_for_record(path))


def _try_lock(fd: int) -> bool:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def park(lock: DirLock) -> None:
    """Keep ``lock`` for the next :func:`claim` of its directory in this process."""
    lock.parked = True


@contextmanager
def claim(directory: str | Path, name: str = RUN_LOCK) -> Iterator[DirLock]:
    """Hold the directory for the block: the lock this process parked on it, else a fresh one.
    It is released when the block ends."""
    directory = Path(directory)
    with _registry_lock:
        lock = _registry.get(_key(directory, name))
        if lock is not None and lock.parked:
            lock.parked = False
        else:
            lock = None
    if lock is None:
        lock = acquire(directory, name)
    try:
        yield lock
    finally:
        lock.release()


def release(directory: str | Path, name: str = RUN_LOCK) -> None:
    """Release the lock this process holds on ``directory`` (e.g. prepared, never executed)."""
    with _registry_lock:
        lock = _registry.get(_key(Path(directory), name))
    if lock is not None:
        lock.release()


def holder(directory: str | Path, name: str = RUN_LOCK) -> dict[str, Any] | None:
    """Who holds ``directory`` now (``{}`` if the record is unreadable), or None if no one."""
    path = Path(directory) / name
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except FileNotFoundError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _wait_for_record(path) or {}
    finally:
        os.close(fd)  # drops the shared lock too, if it was taken
    return None


def read_holder(path: Path) -> dict[str, Any] | None:
    """The record in a lock file: pid, host, since (None if empty or unreadable)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and "pid" in record else None


def _wait_for_record(path: Path) -> dict[str, Any] | None:
    deadline = time.monotonic() + _RECORD_WAIT_S
    while True:
        record = read_holder(path)
        if record is not None or time.monotonic() > deadline:
            return record
        time.sleep(0.01)


def _write_record(fd: int) -> None:
    record = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "since": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    data = (json.dumps(record) + "\n").encode()
    os.ftruncate(fd, 0)
    os.pwrite(fd, data, 0)
