"""The protocol's figures in a sweep's results table, and their statistics over runs.

:func:`metric_columns` turns a run's ``summary.json`` into table columns (``m2_...`` to
``m5_...``); :func:`iqm_table` aggregates the rows per label (and per combination of varied
values): the interquartile mean of M2 and M4 with a 95 % stratified bootstrap interval, the
strata being the worlds (scenes), the seeds resampled within each.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mfrl.evaluation.metrics import COST_RATIOS, final_score
from mfrl.evaluation.stats import Interval, stratified_bootstrap

#: The table's columns aggregated by :func:`iqm_table`: (column, heading).
AGGREGATED = (
    ("m2_top_samples_to_optimal", "M2 top samples to optimal"),
    ("m4_total_samples", "M4 total samples"),
    *((f"m4_cost_ratio_{r}", f"M4 cost 1:{r}:{r * r}") for r in COST_RATIOS),
)


def metric_columns(summary: dict[str, Any]) -> dict[str, Any]:
    """The protocol's columns of one run (``inf``: a curve was recorded and never got within
    epsilon of the optimal return; empty: no metrics, or no curve)."""
    m = summary.get("metrics")
    if not m:
        return {}
    cols: dict[str, Any] = {"scene_name": Path(str(summary.get("scene", ""))).stem}
    opt = m.get("to_optimal")
    recorded = m.get("reached_optimal") is not None
    for key in ("top_samples", "total_samples", *(f"cost_ratio_{r}" for r in COST_RATIOS)):
        value = (opt or {}).get(key)
        cols[f"m2_{key}_to_optimal"] = (
            float(value) if value is not None else (math.inf if recorded else None)
        )
    learning = m.get("top_rung_learning") or {}
    cols["m3_top_regret"] = learning.get("regret")
    cols["m3_top_collisions"] = learning.get("collisions")
    samples = m.get("samples") or {}
    cols["m4_total_samples"] = samples.get("total")
    for r in COST_RATIOS:
        cols[f"m4_cost_ratio_{r}"] = samples.get(f"cost_ratio_{r}")
    own = m.get("own_stop") or {}
    cols["m5_own_stop_top_samples"] = own.get("top_samples")
    cols["m5_false_convergence"] = own.get("false_convergence")
    cols["optimal_return"] = m.get("optimal_return")
    cols["never_return"] = m.get("never_return")
    ret = (summary.get("eval") or {}).get("mean_discounted_return")
    known = None not in (ret, cols["optimal_return"], cols["never_return"])
    cols["final_score"] = (
        final_score(ret, cols["optimal_return"], cols["never_return"]) if known else None
    )
    cols["start_value"] = summary.get("start_value")
    return cols


def iqm_table(
    rows: Sequence[dict[str, Any]], varied: Sequence[str], *, reps: int = 2000
) -> list[dict[str, Any]]:
    """One row per label and combination of varied values: runs, worlds, how many never reached
    the optimum, and ``IQM [low, high]`` of every :data:`AGGREGATED` column."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        key = (r.get("label"), *(str(r.get(k)) for k in varied if k != "scene"))
        groups.setdefault(key, []).append(r)
    out = []
    for key, runs in groups.items():
        row: dict[str, Any] = {"label": key[0]}
        keys = [k for k in varied if k != "scene"]
        row.update(dict(zip(keys, key[1:], strict=True)))
        row["runs"] = len(runs)
        row["worlds"] = len({r.get("scene_name") for r in runs})
        m2 = [r.get("m2_top_samples_to_optimal") for r in runs]
        row["m2_never"] = sum(1 for v in m2 if v is not None and math.isinf(v))
        for col, heading in AGGREGATED:
            row[heading] = str(_interval(runs, col, reps)) if _has(runs, col) else ""
        out.append(row)
    return out


def _has(runs: Sequence[dict[str, Any]], col: str) -> bool:
    return any(r.get(col) is not None for r in runs)


def _interval(runs: Sequence[dict[str, Any]], col: str, reps: int) -> Interval:
    strata: dict[Any, list[float]] = {}
    for r in runs:
        v = r.get(col)
        if v is not None:
            strata.setdefault(r.get("scene_name"), []).append(float(v))
    return stratified_bootstrap(list(strata.values()), reps=reps)


def format_table(table: Sequence[dict[str, Any]]) -> str:
    """The aggregated table as aligned text (one line per row)."""
    if not table:
        return ""
    cols = list(dict.fromkeys(k for r in table for k in r))
    cells = [[str(c) for c in cols]] + [[str(r.get(c, "")) for c in cols] for r in table]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cols))]
    return "\n".join(
        "  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in cells
    )
