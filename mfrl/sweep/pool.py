"""The process-pool backend: runs on local processes that die with the driver (even one killed
with SIGKILL); Ctrl-C is the driver's, and stops the pool."""

from __future__ import annotations

import os
import signal
import sys
import time
from typing import Any

from mfrl.sweep.runs import Finished, describe_failure, run_one_portably


def run_pool(payload: list[dict[str, Any]], workers: int, finished: Finished) -> None:
    """Runs on ``workers`` processes that die with this one. If this process is interrupted
    (Ctrl-C), runs that have not started never do, and the workers are stopped."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp.get_context("spawn"),
        initializer=worker_init,
        initargs=(os.getpid(),),
    )
    try:
        futures = {pool.submit(run_one_portably, p): p["id"] for p in payload}
        for fut in as_completed(futures):
            try:
                finished(futures[fut], fut.result(), None)
            except Exception as e:
                finished(futures[fut], None, describe_failure(e))
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def worker_init(driver: int) -> None:
    """A pool worker: Ctrl-C is the driver's to handle, and the worker dies with the driver
    (even one killed with SIGKILL), so no orphan goes on writing a run directory."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    if os.getppid() != driver:  # the driver died before the worker could ask
        os._exit(1)


def die_with_parent() -> None:
    """Have the kernel SIGKILL this process when its parent ends (Linux); elsewhere, a thread
    that ends it once it has been orphaned."""
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        if libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0) == 0:
            return
    import threading

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def _stop_pool(pool: Any) -> None:
    """Cancel the runs not started and end the workers (they may hold a queued run already).
    The executor has no public way to end its workers before Python 3.14, hence ``_processes``."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(timeout=10)
        if p.is_alive():
            p.kill()
            p.join(timeout=10)
