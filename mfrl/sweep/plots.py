"""The sweep's plots: each varied number against top-rung samples and share, and the learning
curves (median and interquartile range over seeds); the summary statistics they use."""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np


def quartiles(values: Iterable[float | None]) -> tuple[float, float, float, int]:
    """Median, 25th and 75th percentile of the finite values, and how many there were."""
    xs = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if xs.size == 0:
        return (math.nan, math.nan, math.nan, 0)
    q25, q50, q75 = np.percentile(xs, [25, 50, 75])
    return float(q50), float(q25), float(q75), int(xs.size)


def curve_values(points: list[dict[str, Any]], xs: np.ndarray, key: str) -> np.ndarray:
    """A run's learning curve at top-rung sample counts ``xs``: the last point at or before each
    x (a finished run keeps its final value); NaN before the first point."""
    out = np.full(len(xs), np.nan)
    if not points:
        return out
    px = np.array([p["top_samples"] for p in points])
    py = np.array([p[key] for p in points], dtype=float)
    idx = np.searchsorted(px, xs, side="right") - 1
    ok = idx >= 0
    out[ok] = py[idx[ok]]
    return out


def plot_sweep(
    rows: list[dict[str, Any]], curves: dict[str, list], out: Path, varied: list[str]
) -> list[Path]:
    """Generic plots: each varied number against top-rung samples and share (median, IQR, one
    line per label), and the learning curves if the runs recorded them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files = []
    labels = list(dict.fromkeys(r["label"] for r in rows))
    for key in varied:
        xs = sorted({r[key] for r in rows if isinstance(r.get(key), int | float)})
        if not xs:
            continue
        others = [k for k in varied if k != key]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for label in labels:
            groups = sorted({tuple(r.get(k) for k in others) for r in rows if r["label"] == label})
            for g in groups:
                sel = [
                    r for r in rows if r["label"] == label and tuple(r.get(k) for k in others) == g
                ]
                name = label + "".join(f", {k}={v}" for k, v in zip(others, g, strict=True))
                for ax, col in zip(axes, ("top_rung_samples", "top_share"), strict=True):
                    q = [quartiles(r[col] for r in sel if r.get(key) == x) for x in xs]
                    med, lo, hi = (np.array([t[i] for t in q]) for i in range(3))
                    ax.plot(xs, med, marker="o", label=name)
                    ax.fill_between(xs, lo, hi, alpha=0.2)
        for ax, col in zip(axes, ("top-rung samples", "top-rung share of samples"), strict=True):
            ax.set_xlabel(key)
            ax.set_ylabel(col)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"median and interquartile range over seeds: {key}")
        path = out / f"vary_{re.sub(r'[^A-Za-z0-9]+', '_', key)}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.append(path)
    if any(curves.values()):
        fig, ax = plt.subplots(figsize=(7, 4.2))
        xmax = max((p["top_samples"] for c in curves.values() for p in c), default=1)
        grid = np.linspace(0, xmax, 200)
        for label in labels:
            ids = [r["run"] for r in rows if r["label"] == label and curves.get(r["run"])]
            if not ids:
                continue
            m = np.array([curve_values(curves[i], grid, "mean_discounted_return") for i in ids])
            with warnings.catch_warnings():  # columns before a run's first point are NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                lo, med, hi = np.nanpercentile(m, [25, 50, 75], axis=0)
            ax.plot(grid, med, label=f"{label} (n={len(ids)})")
            ax.fill_between(grid, lo, hi, alpha=0.2)
        ax.set_xlabel("top-rung samples")
        ax.set_ylabel("discounted return from the start")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        path = out / "learning_curves.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.append(path)
    return files


def plot_profiles(profiles: list[dict[str, Any]], out: Path, varied: list[str]) -> Path | None:
    """``profiles.png``: one panel per metric of ``profiles`` (mfrl.evaluation.compare's rows),
    the fraction of runs against the threshold tau with its 95 % bootstrap band, one line per
    label (and combination of varied values). None when there is nothing to draw."""
    if not profiles:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in varied if k != "scene"]
    metrics = list(dict.fromkeys(r["metric"] for r in profiles))
    fig, axes = plt.subplots(1, len(metrics), figsize=(6.2 * len(metrics), 4.2), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        rows = [r for r in profiles if r["metric"] == metric]
        lines = list(dict.fromkeys((r["label"], *(r.get(k) for k in keys)) for r in rows))
        samples = metric.startswith("M2")
        for line in lines:
            sel = [r for r in rows if (r["label"], *(r.get(k) for k in keys)) == line]
            tau = np.array([r["tau"] for r in sel])
            est, lo, hi = (np.array([r[c] for r in sel]) for c in ("fraction", "low", "high"))
            step = "post" if samples else "pre"
            name = line[0] + "".join(f", {k}={v}" for k, v in zip(keys, line[1:], strict=True))
            ax.step(tau, est, where=step, label=f"{name} (n={sel[0]['runs']})")
            ax.fill_between(tau, lo, hi, step=step, alpha=0.2)
        if samples:
            ax.set_xscale("symlog", linthresh=10)
            ax.set_xlabel("tau: top-rung samples")
            ax.set_ylabel("fraction of runs with M2 <= tau")
        else:
            ax.set_xlabel("tau: final score (1: optimal return, 0: never the goal)")
            ax.set_ylabel("fraction of runs with score >= tau")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(metric)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("performance profiles over seeds x worlds, 95 % stratified bootstrap bands")
    out.mkdir(parents=True, exist_ok=True)
    path = out / "profiles.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
