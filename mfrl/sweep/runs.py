"""One run of a sweep in its run directory: run or resume it, the config it was asked for, its
results; and the same across process boundaries, as the backends run it."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mfrl.config import Config, from_dict
from mfrl.errors import MfrlError
from mfrl.rundir_lock import acquire, park
from mfrl.runlog import writes_to

SPEC_FILE = "sweep_spec.json"  # the config a sweep asked of a run directory


def run_one(spec: dict[str, Any]) -> dict[str, Any]:
    """Run (or resume) one run in its directory, holding it throughout (a directory another
    writer holds is refused); return its summary and learning curve."""
    from mfrl.run import (
        SAMPLES_FILE,
        SUMMARY_FILE,
        execute,
        load_run_config,
        resolve_config,
        start_run_dir,
    )

    run_dir = Path(spec["dir"])
    lock = acquire(run_dir)
    try:
        check_spec(run_dir, spec["config"])
        if (run_dir / SUMMARY_FILE).exists():
            lock.release()
            return read_result(run_dir)
        if (run_dir / SAMPLES_FILE).exists():  # interrupted: continue its log
            cfg = load_run_config(run_dir)
        else:
            cfg = resolve_config(from_dict(Config, spec["config"], ""))
            start_run_dir(cfg, run_dir)
    except BaseException:
        lock.release()
        raise
    park(lock)  # execute takes it over and releases it
    execute(cfg, run_dir, plots=False)
    return read_result(run_dir)


def check_spec(run_dir: Path, config: dict[str, Any]) -> None:
    """Record the config a run was asked for (``sweep_spec.json``); refuse a run directory that
    was made for another one, so a changed sweep never passes old results off as new."""
    path = run_dir / SPEC_FILE
    if path.exists():
        if json.loads(path.read_text()) != json.loads(json.dumps(config)):
            raise MfrlError(
                f"{run_dir} was made by a sweep with another config for this run; "
                "use another --out (or remove the directory)"
            )
        return
    with writes_to(path):
        run_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(config, indent=1, sort_keys=True) + "\n")


def read_result(run_dir: Path) -> dict[str, Any]:
    """A finished run's summary and learning-curve points."""
    from mfrl.run import CURVE_FILE, SUMMARY_FILE, read_curve

    curve = read_curve(run_dir / CURVE_FILE)
    return {"summary": json.loads((run_dir / SUMMARY_FILE).read_text()), "curve": curve}


# --- across processes -------------------------------------------------------------------------

# What a backend reports for each run: its id, and its result or its error.
Finished = Callable[[str, "dict[str, Any] | None", "str | None"], None]


class RunFailedError(Exception):
    """A run's error as one message: it crosses process boundaries where the original may not
    (an exception whose ``__init__`` takes other arguments than its message cannot be unpickled,
    and a pool that cannot unpickle a result breaks for every run still in it)."""


def run_one_portably(spec: dict[str, Any]) -> dict[str, Any]:
    """``run_one`` in a worker: any error comes back as a ``RunFailedError``."""
    try:
        return run_one(spec)
    except Exception as e:
        raise RunFailedError(describe_failure(e)) from None


def describe_failure(e: BaseException) -> str:
    """A failed run's error as the one line the sweep prints."""
    return str(e) if isinstance(e, RunFailedError) else f"{type(e).__name__}: {e}"
