"""Learners compared over a sweep's runs (docs/sweeps.md, "Comparing learners"): performance
profiles with bootstrap bands, the probability of improvement between each pair of learners, and
paired per-seed ratios, over seeds x worlds.

The rows are the sweep table's (one per run). Learners are compared within a *group*: the runs
with the same values of the varied keys other than the scene (as :func:`~mfrl.evaluation.report.
iqm_table` groups them). The strata are the worlds (``scene_name``): a bootstrap replicate
resamples the seeds within each world. M2 is a sample count, lower is better, and a run that
never got within epsilon of the optimal return is ``inf``: worse than any number, never dropped.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np

from mfrl.evaluation.stats import (
    paired_ratios,
    performance_profile_ci,
    probability_of_improvement_ci,
)


@dataclass(frozen=True)
class Metric:
    """A column of the sweep table and which way is better."""

    column: str
    name: str
    lower_is_better: bool


M2 = Metric("m2_top_samples_to_optimal", "M2 top samples to optimal", lower_is_better=True)
#: The final evaluation's mean discounted return on the scale of :func:`~mfrl.evaluation.metrics.
#: final_score` (1: optimal, 0: wandering to the step limit), so worlds whose returns differ in
#: scale share one profile; within a world it orders runs as the return does.
FINAL_RETURN = Metric("final_score", "final score", lower_is_better=False)
M4 = Metric("m4_total_samples", "M4 total samples", lower_is_better=True)
#: Profiled and compared by probability of improvement.
COMPARED = (M2, FINAL_RETURN)
#: Compared by paired per-seed ratios (learner / other; below 1: fewer samples).
RATIOS = (M2, M4)
#: Most thresholds of one profile (the observed values, thinned evenly beyond this).
MAX_TAUS = 100

Runs = list[dict[str, Any]]


def groups(rows: Sequence[dict[str, Any]], varied: Sequence[str]) -> dict[tuple, dict[str, Runs]]:
    """The runs by group (the varied values other than the scene) and, in each, by label."""
    keys = [k for k in varied if k != "scene"]
    out: dict[tuple, dict[str, Runs]] = {}
    for r in rows:
        g = tuple(str(r.get(k)) for k in keys)
        out.setdefault(g, {}).setdefault(str(r.get("label")), []).append(r)
    return out


def by_world(runs: Runs, column: str) -> dict[str, dict[Any, float]]:
    """Each world's runs that have ``column``: seed -> value."""
    out: dict[str, dict[Any, float]] = {}
    for r in runs:
        v = r.get(column)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            continue
        world = str(r.get("scene_name") or r.get("scene") or "")
        out.setdefault(world, {})[r.get("seed")] = float(v)
    return out


def _group_cols(varied: Sequence[str], g: tuple) -> dict[str, str]:
    return dict(zip([k for k in varied if k != "scene"], g, strict=True))


def thresholds(values: Sequence[float], metric: Metric) -> np.ndarray:
    """A profile's thresholds: every finite value observed (and 0 for a sample count), at most
    :data:`MAX_TAUS` of them, evenly thinned."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if metric.lower_is_better:
        v = np.append(v, 0.0)
    taus = np.unique(v)
    if taus.size > MAX_TAUS:
        taus = taus[np.unique(np.linspace(0, taus.size - 1, MAX_TAUS).round().astype(int))]
    return taus


def profile_rows(
    rows: Sequence[dict[str, Any]], varied: Sequence[str], *, reps: int = 2000
) -> list[dict[str, Any]]:
    """Performance profiles: per metric, group and label, at each threshold tau the fraction of
    runs with M2 at most tau (the share that got there within tau top-rung samples) or a final
    return at least tau, with its 95 % stratified bootstrap band."""
    out = []
    for metric in COMPARED:
        for g, labels in groups(rows, varied).items():
            worlds = {lab: by_world(runs, metric.column) for lab, runs in labels.items()}
            values = [v for w in worlds.values() for s in w.values() for v in s.values()]
            if not values:
                continue
            taus = thresholds(values, metric)
            for label, w in worlds.items():
                strata = [list(s.values()) for s in w.values()]
                if not strata:
                    continue
                est, low, high = performance_profile_ci(
                    strata, taus, at_least=not metric.lower_is_better, reps=reps
                )
                runs = sum(len(s) for s in strata)
                for tau, e, lo, hi in zip(taus, est, low, high, strict=True):
                    out.append(
                        {
                            "metric": metric.name,
                            "label": label,
                            **_group_cols(varied, g),
                            "tau": float(tau),
                            "fraction": float(e),
                            "low": float(lo),
                            "high": float(hi),
                            "runs": runs,
                            "worlds": len(strata),
                        }
                    )
    return out


def improvement_rows(
    rows: Sequence[dict[str, Any]], varied: Sequence[str], *, reps: int = 2000
) -> list[dict[str, Any]]:
    """Probability of improvement of each pair of labels of a group, ``P(x better than y)`` (a
    run of x better than a run of y of the same world; ties count half; averaged over the worlds
    both ran), with its 95 % stratified bootstrap interval. ``P(y better than x)`` is one minus
    it."""
    out = []
    for metric in COMPARED:
        sign = -1.0 if metric.lower_is_better else 1.0
        for g, labels in groups(rows, varied).items():
            worlds = {lab: by_world(runs, metric.column) for lab, runs in labels.items()}
            for x, y in combinations(labels, 2):
                common = sorted(set(worlds[x]) & set(worlds[y]))
                if not common:
                    continue
                sx = [sign * np.array(list(worlds[x][w].values())) for w in common]
                sy = [sign * np.array(list(worlds[y][w].values())) for w in common]
                ci = probability_of_improvement_ci(sx, sy, reps=reps)
                out.append(
                    {
                        "metric": metric.name,
                        **_group_cols(varied, g),
                        "x": x,
                        "y": y,
                        "p_x_better": ci.estimate,
                        "low": ci.low,
                        "high": ci.high,
                        "worlds": len(common),
                        "runs_x": sum(len(worlds[x][w]) for w in common),
                        "runs_y": sum(len(worlds[y][w]) for w in common),
                    }
                )
    return out


def ratio_rows(
    rows: Sequence[dict[str, Any]], varied: Sequence[str], *, reps: int = 2000
) -> list[dict[str, Any]]:
    """Paired per-seed ratios ``x / y`` of each pair of labels of a group, runs paired by world
    and seed: their IQM with a 95 % stratified bootstrap interval (below 1: x needed fewer
    samples). A pair where neither got there is left out (``pairs`` counts the rest)."""
    out = []
    for metric in RATIOS:
        for g, labels in groups(rows, varied).items():
            worlds = {lab: by_world(runs, metric.column) for lab, runs in labels.items()}
            for x, y in combinations(labels, 2):
                ax, ay = [], []
                for w in sorted(set(worlds[x]) & set(worlds[y])):
                    seeds = sorted(set(worlds[x][w]) & set(worlds[y][w]), key=str)
                    if seeds:
                        ax.append(np.array([worlds[x][w][s] for s in seeds]))
                        ay.append(np.array([worlds[y][w][s] for s in seeds]))
                ci = paired_ratios(ax, ay, reps=reps) if ax else None
                if ci is None or ci.n == 0:
                    continue
                neither = [np.isinf(a) & np.isinf(b) for a, b in zip(ax, ay, strict=True)]
                out.append(
                    {
                        "metric": metric.name,
                        **_group_cols(varied, g),
                        "x": x,
                        "y": y,
                        "iqm_ratio": ci.estimate,
                        "low": ci.low,
                        "high": ci.high,
                        "pairs": ci.n,
                        "worlds": sum(not n.all() for n in neither),
                    }
                )
    return out


def improvement_table(improvement: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The probabilities of improvement as printed rows: ``P [low, high]`` in one column."""
    out = []
    for r in improvement:
        shown = {k: v for k, v in r.items() if k not in ("p_x_better", "low", "high")}
        p = f"{r['p_x_better']:.2f} [{r['low']:.2f}, {r['high']:.2f}]"
        out.append({**shown, "P(x better than y)": p})
    return out
