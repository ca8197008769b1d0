"""The Ray backend: one task per run on a local Ray instance or an existing cluster."""

from __future__ import annotations

from typing import Any

from mfrl.errors import MfrlError
from mfrl.sweep.runs import Finished, describe_failure, run_one_portably


def run_ray(payload: list[dict[str, Any]], address: str, workers: int, finished: Finished) -> None:
    """Ray's own API: one task per run (1 CPU each). ``local`` starts a local Ray instance with
    ``workers`` CPUs; any other address joins that cluster (``auto``, ``ray://host:10001``)."""
    try:
        import ray
    except ImportError:  # pragma: no cover - ray is a dependency
        raise MfrlError("--ray needs Ray: pip install ray") from None
    if address == "local":
        ray.init(
            num_cpus=max(1, workers),
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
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
