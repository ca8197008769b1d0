"""The results table: one row per finished run (its parameters, summary figures and the evaluation
protocol's metrics), written as ``results.parquet`` and ``results.csv`` (the columns are
docs/sweeps.md's "The results table"); ``stats.csv``, the IQM [95% CI] per label; and the
comparisons of learners (docs/sweeps.md, "Comparing learners"): ``profiles.csv``,
``improvement.csv`` and ``ratios.csv``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mfrl.evaluation.report import metric_columns
from mfrl.runlog import writes_to
from mfrl.sweep.spec import RunSpec

RESULTS = "results"  # results.parquet, results.csv
STATS_FILE = "stats.csv"  # IQM [95% CI] of the protocol's M2 and M4 per label
PROFILES_FILE = "profiles.csv"  # performance profiles of M2 and the final return, with bands
IMPROVEMENT_FILE = "improvement.csv"  # probability of improvement of each pair of labels
RATIOS_FILE = "ratios.csv"  # paired per-seed ratios of M2 and M4 of each pair of labels


def table_row(spec: RunSpec, result: dict[str, Any]) -> dict[str, Any]:
    """One row of the results table: the run's parameters and its summary figures."""
    s = result["summary"]
    ev = s.get("eval", {})
    curve = s.get("curve") or {}
    total = s.get("total_samples") or 0
    row: dict[str, Any] = {
        "run": spec.id,
        "label": spec.label,
        "agent": s.get("agent"),
        "seed": spec.seed,
        **{k: _cell(v) for k, v in spec.params.items()},
        "rungs": ",".join(s.get("rungs", [])),
        "converged": s.get("converged"),
        "total_samples": total,
        "top_rung_samples": s.get("top_rung_samples"),
        "top_share": (s.get("top_rung_samples") or 0) / total if total else None,
        "cost": s.get("cost"),
        "switches": s.get("switches"),
        "episodes": s.get("episodes"),
        "eval_success_rate": ev.get("success_rate"),
        "eval_path_ratio": ev.get("path_ratio"),
        "eval_mean_return": ev.get("mean_return"),
        "eval_mean_discounted_return": ev.get("mean_discounted_return"),
        "top_samples_to_success": curve.get("top_samples_to_success"),
        "total_samples_to_success": curve.get("total_samples_to_success"),
        "learn_s": s.get("learn_s"),
        "wall_s": s.get("wall_s"),
    }
    for i, n in enumerate(s.get("samples_per_rung", [])):
        row[f"samples_rung{i}"] = n
    row.update(metric_columns(s))  # the evaluation protocol's M2-M5
    return row


def _cell(v: Any) -> Any:
    return ",".join(map(str, v)) if isinstance(v, list) else v


def write_table(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """``results.parquet`` and ``results.csv`` (every row has every column; missing: null)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    pq.write_table(table, out / f"{RESULTS}.parquet")
    pacsv.write_csv(table, out / f"{RESULTS}.csv")
    return [out / f"{RESULTS}.parquet", out / f"{RESULTS}.csv"]


def write_stats(stats: list[dict[str, Any]], out: Path) -> Path:
    """``stats.csv``: per label (and varied values), IQM [95% CI] of M2 and M4."""
    return write_rows(stats, out / STATS_FILE)


def write_rows(rows: list[dict[str, Any]], path: Path) -> Path:
    """``rows`` as a CSV file, one column per key any row has (``inf`` written as ``inf``)."""
    import csv

    cols = list(dict.fromkeys(k for r in rows for k in r))
    with writes_to(path), open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    return path


def read_table(out: Path) -> list[dict[str, Any]]:
    """The rows of the table a sweep wrote under ``out`` (``results.parquet``)."""
    import pyarrow.parquet as pq

    return pq.read_table(out / f"{RESULTS}.parquet").to_pylist()
