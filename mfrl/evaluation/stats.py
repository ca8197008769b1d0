"""Aggregate statistics over runs, after Agarwal et al. (2021), "Deep reinforcement learning at
the edge of the statistical precipice": the interquartile mean (IQM) with stratified bootstrap
confidence intervals, probability of improvement, performance profiles, and paired per-seed
ratios with intervals.

Scores come grouped by stratum (a world, or a world and variant): a list of 1-D arrays, one per
stratum, each holding one value per seed. A bootstrap replicate resamples the seeds of every
stratum with replacement and keeps the strata, so a world with more runs weighs more but none
is dropped. ``inf`` is a legal score (a run that never reached the target: "never"); an IQM
whose middle half reaches it is ``inf``. The reference implementation is the ``rliable`` package
(the ``stats`` extra); this module is numpy only so that the sweep table needs nothing more, and
the tests check it against ``rliable``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

Strata = Sequence[Sequence[float]]


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """The interquartile mean: the mean of the middle 50 % of the sorted values (a quarter cut
    from each end, as ``scipy.stats.trim_mean(x, 0.25)``)."""
    x = np.sort(np.asarray(values, dtype=float).ravel())
    n = x.size
    if n == 0:
        return float("nan")
    cut = int(0.25 * n)
    mid = x[cut : n - cut]
    if np.isposinf(mid).any():
        return float("inf")
    return float(mid.mean())


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval."""

    estimate: float
    low: float
    high: float
    n: int

    def __str__(self) -> str:
        return f"{_num(self.estimate)} [{_num(self.low)}, {_num(self.high)}]"


def _num(v: float) -> str:
    if np.isnan(v):
        return "nan"
    if np.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def stratified_bootstrap(
    strata: Strata,
    statistic: Callable[[np.ndarray], float] = iqm,
    *,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Interval:
    """``statistic`` of all scores pooled, with a percentile interval from ``reps`` stratified
    bootstrap replicates (seeds resampled within each stratum)."""
    groups = [np.asarray(g, dtype=float).ravel() for g in strata if len(g)]
    n = sum(g.size for g in groups)
    if n == 0:
        return Interval(float("nan"), float("nan"), float("nan"), 0)
    estimate = statistic(np.concatenate(groups))
    rng = np.random.default_rng(seed)
    boot = np.empty(reps)
    for r in range(reps):
        boot[r] = statistic(np.concatenate([g[rng.integers(0, g.size, g.size)] for g in groups]))
    alpha = 100 * (1 - confidence) / 2
    finite = boot[~np.isnan(boot)]
    if finite.size == 0:
        return Interval(estimate, float("nan"), float("nan"), n)
    low, high = _percentiles(finite, alpha)
    return Interval(float(estimate), low, high, n)


def _percentiles(x: np.ndarray, alpha: float) -> tuple[float, float]:
    """The ``alpha`` and ``100 - alpha`` percentiles, nearest rank (``inf`` stays ``inf``)."""
    s = np.sort(x)
    lo = int(np.floor(alpha / 100 * (s.size - 1)))
    hi = int(np.ceil((1 - alpha / 100) * (s.size - 1)))
    return float(s[lo]), float(s[hi])


def probability_of_improvement(x: Strata, y: Strata) -> float:
    """P(X > Y): per stratum, the chance that a run of X scores higher than a run of Y (ties
    count half: the Mann-Whitney U over ``n m``), averaged over the strata. For a quantity where
    lower is better (samples), pass the negated values."""
    out = []
    for gx, gy in zip(x, y, strict=True):
        a, b = np.asarray(gx, dtype=float), np.asarray(gy, dtype=float)
        if a.size == 0 or b.size == 0:
            continue
        gt = (a[:, None] > b[None, :]).mean()
        eq = (a[:, None] == b[None, :]).mean()
        out.append(gt + 0.5 * eq)
    return float(np.mean(out)) if out else float("nan")


def probability_of_improvement_ci(
    x: Strata, y: Strata, *, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> Interval:
    """:func:`probability_of_improvement` with a stratified bootstrap interval (each side's seeds
    resampled within each stratum, independently)."""
    gx = [np.asarray(g, dtype=float).ravel() for g in x]
    gy = [np.asarray(g, dtype=float).ravel() for g in y]
    estimate = probability_of_improvement(gx, gy)
    rng = np.random.default_rng(seed)
    per_stratum = []
    for a, b in zip(gx, gy, strict=True):
        if a.size == 0 or b.size == 0:
            continue
        ra = a[rng.integers(0, a.size, (reps, a.size))][:, :, None]  # (reps, n, 1)
        rb = b[rng.integers(0, b.size, (reps, b.size))][:, None, :]  # (reps, 1, m)
        per_stratum.append((ra > rb).mean(axis=(1, 2)) + 0.5 * (ra == rb).mean(axis=(1, 2)))
    if not per_stratum:
        return Interval(estimate, float("nan"), float("nan"), 0)
    boot = np.mean(per_stratum, axis=0)
    low, high = _percentiles(boot, 100 * (1 - confidence) / 2)
    return Interval(estimate, low, high, sum(g.size for g in gx))


def paired_ratios(
    x: Strata, y: Strata, *, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> Interval:
    """Per-seed ratios ``x_i / y_i`` of runs paired by stratum and seed (same world, same seed),
    summarised by their IQM with a stratified bootstrap interval. A pair where both are ``inf``
    (neither got there) is left out; one ``inf`` makes the ratio ``inf`` or 0; both 0 (both got
    there at once) is a ratio of 1, one 0 a ratio of 0 or ``inf``."""
    ratios = []
    for gx, gy in zip(x, y, strict=True):
        a, b = np.asarray(gx, dtype=float), np.asarray(gy, dtype=float)
        if a.shape != b.shape:
            raise ValueError(
                f"paired ratios need one value per seed each side: {a.shape}, {b.shape}"
            )
        keep = ~(np.isinf(a) & np.isinf(b))
        a, b = a[keep], b[keep]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios.append(np.where((a == 0) & (b == 0), 1.0, a / b))
    return stratified_bootstrap(ratios, iqm, reps=reps, confidence=confidence, seed=seed)


def performance_profile(
    strata: Strata, taus: Sequence[float], *, at_least: bool = False
) -> np.ndarray:
    """The fraction of runs (each stratum weighted equally) whose score is at most each ``tau``
    (for sample counts: the share of runs that got there within ``tau`` samples; ``inf``, never,
    is within none) or, with ``at_least``, at least each ``tau`` (for returns)."""
    groups = [np.asarray(g, dtype=float).ravel() for g in strata if len(g)]
    t = np.asarray(taus, dtype=float)
    if not groups:
        return np.full(t.shape, np.nan)
    return np.mean([_shares(g[None, :], t, at_least)[0] for g in groups], axis=0)


def performance_profile_ci(
    strata: Strata,
    taus: Sequence[float],
    *,
    at_least: bool = False,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`performance_profile` at each ``tau`` with its pointwise percentile band from
    ``reps`` stratified bootstrap replicates (seeds resampled within each stratum): the
    estimate, the low and the high ends, one value per ``tau``."""
    groups = [np.asarray(g, dtype=float).ravel() for g in strata if len(g)]
    t = np.asarray(taus, dtype=float)
    estimate = performance_profile(groups, t, at_least=at_least)
    if not groups:
        return estimate, estimate.copy(), estimate.copy()
    rng = np.random.default_rng(seed)
    boot = np.mean(
        [_shares(g[rng.integers(0, g.size, (reps, g.size))], t, at_least) for g in groups], axis=0
    )
    alpha = 100 * (1 - confidence) / 2
    low, high = np.percentile(boot, [alpha, 100 - alpha], axis=0, method="nearest")
    return estimate, low, high


def _shares(values: np.ndarray, taus: np.ndarray, at_least: bool) -> np.ndarray:
    """Per row of ``values`` (replicates x runs), the share of runs at most (or at least) each
    tau: sorted once, counted with a binary search."""
    s = np.sort(values, axis=1)
    n = s.shape[1]
    side = "left" if at_least else "right"
    counts = np.stack([np.searchsorted(row, taus, side=side) for row in s])
    return (n - counts) / n if at_least else counts / n
