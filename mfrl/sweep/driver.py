"""The sweep driver: skip the finished runs, hand the rest to a backend (in this process, a
process pool or Ray), count them on a progress bar, then write the table and plots."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from mfrl.evaluation.compare import improvement_rows, improvement_table, profile_rows, ratio_rows
from mfrl.evaluation.report import format_table, iqm_table
from mfrl.progress import ProgressBar
from mfrl.rundir_lock import SWEEP_LOCK, acquire
from mfrl.runlog import writes_to
from mfrl.sweep.plots import plot_profiles, plot_sweep
from mfrl.sweep.pool import run_pool
from mfrl.sweep.ray_backend import run_ray
from mfrl.sweep.runs import check_spec, read_result, run_one
from mfrl.sweep.spec import Sweep
from mfrl.sweep.table import (
    IMPROVEMENT_FILE,
    PROFILES_FILE,
    RATIOS_FILE,
    table_row,
    write_rows,
    write_stats,
    write_table,
)

RUNS_DIR = "runs"
PLOTS_DIR = "plots"


@dataclass
class SweepResult:
    """What a sweep did: its table rows, runs ran, skipped and failed, seconds, files written."""

    out: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: dict[str, str]
    seconds: float
    files: list[Path]
    stats: str = ""  # the IQM [95% CI] table of M2 and M4 per label (stats.csv)
    improvement: str = ""  # the probability of improvement of each pair (improvement.csv)


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    progress: bool = True,
    plots: bool = True,
    run: bool = True,
    only: Sequence[str] = (),
) -> SweepResult:
    """Run every run of ``sweep`` not finished yet under ``out``; write the table and plots
    (with ``run`` false: only the table and plots of the runs finished so far). ``only``: run
    just the runs whose id matches one of these shell patterns (a slice); the table holds every
    finished run. A running sweep holds ``out`` (``sweep.lock``): a second one on the same
    directory is refused. Ctrl-C stops it: queued runs never start, and running ones stop
    (starting the sweep again resumes them)."""
    if not run:
        with writes_to(out):
            out.mkdir(parents=True, exist_ok=True)
        return _sweep(sweep, out, workers, ray_address, progress, plots, run, only)
    lock = acquire(out, SWEEP_LOCK)
    try:
        return _sweep(sweep, out, workers, ray_address, progress, plots, run, only)
    finally:
        lock.release()


def selected(run_id: str, only: Sequence[str]) -> bool:
    """Whether a run is in the slice ``only`` (shell patterns of run ids; empty: every run)."""
    return not only or any(fnmatchcase(run_id, pattern) for pattern in only)


def _sweep(
    sweep: Sweep,
    out: Path,
    workers: int,
    ray_address: str | None,
    progress: bool,
    plots: bool,
    run: bool,
    only: Sequence[str],
) -> SweepResult:
    """``run_sweep`` once ``out`` is held (or, with ``run`` false, needs no holding)."""
    from mfrl.run import SUMMARY_FILE

    t0 = time.perf_counter()
    specs = sweep.runs()
    dirs = {s.id: out / RUNS_DIR / s.id for s in specs}
    done = {}
    for s in specs:
        if (dirs[s.id] / SUMMARY_FILE).exists():
            check_spec(dirs[s.id], s.config)
            done[s.id] = read_result(dirs[s.id])
    todo = [s for s in specs if s.id not in done and selected(s.id, only)] if run else []
    payload = [{"id": s.id, "dir": str(dirs[s.id]), "config": s.config} for s in todo]
    failed: dict[str, str] = {}
    in_slice = [s for s in specs if selected(s.id, only)]
    finished_in_slice = sum(s.id in done for s in in_slice)
    bar = ProgressBar(
        f"runs ({finished_in_slice} already done)",
        len(in_slice),
        completed=finished_in_slice,
        enabled=progress,
        remaining=True,
    )

    def finished(run: str, result: dict[str, Any] | None, error: str | None) -> None:
        if result is not None:
            _persist(dirs[run], result)
            done[run] = result
        else:
            failed[run] = error or "failed"
        bar.update(advance=1, status=f"[red]failed {run}[/red]" if error else run)

    with bar:
        if ray_address is not None:
            run_ray(payload, ray_address, workers, finished)
        elif workers <= 1:
            for p in payload:
                try:
                    finished(p["id"], run_one(p), None)
                except Exception as e:  # a failed run must not stop the sweep
                    finished(p["id"], None, f"{type(e).__name__}: {e}")
        else:
            run_pool(payload, workers, finished)
    rows = [table_row(s, done[s.id]) for s in specs if s.id in done]
    files = write_table(rows, out)
    varied = list(sweep.vary)
    stats = iqm_table(rows, varied)
    if stats:
        files.append(write_stats(stats, out))
    profiles = profile_rows(rows, varied)
    improvement = improvement_rows(rows, varied)
    for name, table in (
        (PROFILES_FILE, profiles),
        (IMPROVEMENT_FILE, improvement),
        (RATIOS_FILE, ratio_rows(rows, varied)),
    ):
        if table:
            files.append(write_rows(table, out / name))
    if plots and rows:
        curves = {s.id: done[s.id]["curve"] for s in specs if s.id in done}
        files += plot_sweep(rows, curves, out / PLOTS_DIR, varied)
        drawn = plot_profiles(profiles, out / PLOTS_DIR, varied)
        files += [drawn] if drawn else []
    return SweepResult(
        out=out,
        rows=rows,
        ran=len(todo) - len(failed),
        skipped=len(done) - (len(todo) - len(failed)),
        failed=failed,
        seconds=time.perf_counter() - t0,
        files=files,
        stats=format_table(stats),
        improvement=format_table(improvement_table(improvement)),
    )


def _persist(run_dir: Path, result: dict[str, Any]) -> None:
    """Keep a copy of a run's results where the driver runs (a Ray node may have written its
    run directory on another machine)."""
    from mfrl.run import CURVE_FILE, SUMMARY_FILE

    if (run_dir / SUMMARY_FILE).exists():
        return
    with writes_to(run_dir):
        run_dir.mkdir(parents=True, exist_ok=True)
        if result["curve"] and not (run_dir / CURVE_FILE).exists():
            lines = "".join(json.dumps(p) + "\n" for p in result["curve"])
            (run_dir / CURVE_FILE).write_text(lines)
        (run_dir / SUMMARY_FILE).write_text(json.dumps(result["summary"], indent=2) + "\n")
