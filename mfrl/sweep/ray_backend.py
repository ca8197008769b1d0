"""The Ray backend: one task per run on a local Ray instance or an existing cluster."""

from __future__ import annotations

import os
from typing import Any

from mfrl.errors import MfrlError
from mfrl.sweep.runs import Finished, describe_failure, run_one_portably

#: Waits of a local Ray instance's start, seconds (Ray's environment variables, read as the
#: instance starts; one already set wins). Ray's defaults, 30 s for the GCS server's port and its
#: connection and 60 s for a worker to register, are short for a loaded 2-core machine, where a
#: local start once timed out. (Ray's 30 s for the raylet to register is not configurable: a
#: start that runs out of it is tried again, up to ``LOCAL_START_ATTEMPTS`` times in all.)
LOCAL_START_WAITS = {
    "RAY_gcs_server_port_wait_time_s": "300",
    "RAY_worker_register_timeout_seconds": "300",
}
LOCAL_START_ATTEMPTS = 3
#: What Ray's exception says when the raylet did not register in its 30 s.
_RAYLET_TIMEOUT = "timed out during startup"


def run_ray(payload: list[dict[str, Any]], address: str, workers: int, finished: Finished) -> None:
    """Ray's own API: one task per run (1 CPU each). ``local`` starts a local Ray instance with
    ``workers`` CPUs; any other address joins that cluster (``auto``, ``ray://host:10001``)."""
    try:
        import ray
    except ImportError:  # pragma: no cover - ray is a dependency
        raise MfrlError("--ray needs Ray: pip install ray") from None
    if address == "local":
        added = [k for k in LOCAL_START_WAITS if k not in os.environ]
        os.environ.update({k: LOCAL_START_WAITS[k] for k in added})
        try:
            init_local(ray, workers)
        finally:
            for k in added:  # the instance's processes have read them
                os.environ.pop(k, None)
    else:
        ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(run_one_portably)
        pending = {task.remote(p): p["id"] for p in payload}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    run = pending.pop(ref)
                    try:
                        finished(run, ray.get(ref), None)
                    except Exception as e:  # Ray wraps the task's error
                        cause = getattr(e, "cause", None)
                        finished(run, None, describe_failure(cause if cause is not None else e))
        except BaseException:  # Ctrl-C: queued tasks never start, running ones stop
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        ray.shutdown()


def init_local(ray: Any, workers: int, attempts: int = LOCAL_START_ATTEMPTS) -> None:
    """Start a local Ray instance with ``workers`` CPUs; a start whose raylet missed Ray's fixed
    30 s to register (a loaded machine) is shut down and tried again."""
    for attempt in range(1, attempts + 1):
        try:
            ray.init(
                num_cpus=max(1, workers),
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
            )
            return
        except Exception as e:
            if _RAYLET_TIMEOUT not in str(e) or attempt == attempts:
                raise
            ray.shutdown()
