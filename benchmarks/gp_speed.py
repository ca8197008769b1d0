"""GP update speed: one incremental sample versus a scikit-learn refit, over a rung's query set.

    python benchmarks/gp_speed.py [--json] [--ns 100,1000,5000]

Inputs are 4-D ``(x, y, ax, ay)``: a position in [-10, 10]^2 and one of the unit moves N, S, E, W.
The query set is every cell centre of a 21 x 21 grid times the 4 actions (1764 points). For each
training-set size n, times (a) ours: ``gp.add`` of one sample plus ``PosteriorCache.sync()``
(median over repeats), against (b) scikit-learn: ``GaussianProcessRegressor(optimizer=None)``
fitted on the n + 1 points plus ``predict(Q, return_std=True)``, same kernel and hyperparameters.
Both are measured in the same run. ``--json`` prints one JSON object to stdout (the table goes to
stderr).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np
import scipy
import sklearn
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as sk_kernels

from mfrl.gp import RBF, ExactGP, PosteriorCache

#: Unit moves N, S, E, W (the rung action order).
ACTIONS = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])
LENGTH_SCALES = [2.0, 2.0, 1.0, 1.0]
SIGNAL_VAR = 1.0
NOISE_VAR = 1e-2
GRID = 21
HALF_WIDTH = 10.0
OURS_REPEATS = 25
WARMUP = 5
SKLEARN_REPEATS = {100: 20, 1000: 5, 5000: 3}


def query_set() -> np.ndarray:
    """All 21 x 21 cell centres of [-10, 10]^2 times the 4 actions: (1764, 4)."""
    cell = 2 * HALF_WIDTH / GRID
    c = -HALF_WIDTH + (np.arange(GRID) + 0.5) * cell
    xy = np.stack(np.meshgrid(c, c, indexing="ij"), axis=-1).reshape(-1, 2)
    xy = np.repeat(xy, len(ACTIONS), axis=0)
    act = np.tile(ACTIONS, (GRID * GRID, 1))
    return np.hstack([xy, act])


def samples(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n random state-actions with a smooth Q-like target plus noise."""
    xy = rng.uniform(-HALF_WIDTH, HALF_WIDTH, (n, 2))
    act = ACTIONS[rng.integers(0, len(ACTIONS), n)]
    X = np.hstack([xy, act])
    heading = np.arctan2(-xy[:, 1], -xy[:, 0])
    y = np.sin(xy[:, 0] / 4) + np.cos(xy[:, 1] / 5)
    y += 0.5 * (act[:, 0] * np.cos(heading) + act[:, 1] * np.sin(heading))
    return X, y + 0.1 * rng.standard_normal(n)


def bench_ours(X, y, Q, n: int, repeats: int):
    """Median times (s) of add+sync, add, sync; once-off fit and cache build (s); posterior."""
    gp = ExactGP(RBF(LENGTH_SCALES, SIGNAL_VAR), noise_var=NOISE_VAR, optimize=False, refit="never")
    t0 = time.perf_counter()
    gp.fit(X[:n], y[:n])
    t1 = time.perf_counter()
    cache = PosteriorCache(gp, Q)
    once = (t1 - t0, time.perf_counter() - t1)
    gp.add(X[n], y[n])  # the n + 1 points scikit-learn is fitted on; compared below
    cache.sync()
    first = (cache.mean[:, 0].copy(), cache.var.copy())
    for i in range(n + 1, n + 1 + WARMUP):  # untimed: let BLAS threads of the rebuild settle
        gp.add(X[i], y[i])
        cache.sync()
    t_add, t_sync = [], []
    for i in range(n + 1 + WARMUP, n + 1 + WARMUP + repeats):
        t0 = time.perf_counter()
        gp.add(X[i], y[i])
        t1 = time.perf_counter()
        cache.sync()
        t2 = time.perf_counter()
        t_add.append(t1 - t0)
        t_sync.append(t2 - t1)
    total = np.add(t_add, t_sync)
    medians = (float(np.median(total)), float(np.median(t_add)), float(np.median(t_sync)))
    return medians, once, first


def bench_sklearn(X, y, Q, n: int, repeats: int):
    """Median time (s) of fit on n + 1 points + predict with std; and that prediction."""
    kernel = sk_kernels.ConstantKernel(SIGNAL_VAR, "fixed") * sk_kernels.RBF(LENGTH_SCALES, "fixed")
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        model = GaussianProcessRegressor(kernel, alpha=NOISE_VAR, optimizer=None)
        model.fit(X[: n + 1], y[: n + 1])
        mean, std = model.predict(Q, return_std=True)
        times.append(time.perf_counter() - t0)
        out = (mean, std**2)
    return float(np.median(times)), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print one JSON object to stdout")
    ap.add_argument("--ns", default="100,1000,5000", help="comma-separated training-set sizes")
    ap.add_argument("--repeats", type=int, default=OURS_REPEATS, help="repeats of ours per n")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    load_start = os.getloadavg()
    ns = [int(s) for s in args.ns.split(",")]
    rng = np.random.default_rng(args.seed)
    Q = query_set()
    X, y = samples(max(ns) + WARMUP + args.repeats + 1, rng)

    keys = ("ours_ms", "ours_add_ms", "ours_sync_ms", "sklearn_ms", "speedup", "fit_ms", "build_ms")
    res: dict[str, dict] = {k: {} for k in keys}
    err: dict[str, dict[str, float]] = {}
    log = sys.stderr if args.json else sys.stdout
    header = (
        f"{'n':>6} {'ours add+sync':>14} {'(add':>8} {'sync)':>8} {'sklearn':>10} {'ratio':>8}"
        f" {'fit':>9} {'cache build':>12}"
    )
    print(f"GP update over Q={len(Q)} queries, d=4, kernel RBF{LENGTH_SCALES}", file=log)
    print(header, file=log)
    for n in ns:
        (ours, t_add, t_sync), (t_fit, t_build), (m_ours, v_ours) = bench_ours(
            X, y, Q, n, args.repeats
        )
        sk, (m_sk, v_sk) = bench_sklearn(X, y, Q, n, SKLEARN_REPEATS.get(n, 3))
        key = str(n)
        res["ours_ms"][key] = 1e3 * ours
        res["ours_add_ms"][key] = 1e3 * t_add
        res["ours_sync_ms"][key] = 1e3 * t_sync
        res["sklearn_ms"][key] = 1e3 * sk
        res["speedup"][key] = sk / ours
        res["fit_ms"][key] = 1e3 * t_fit
        res["build_ms"][key] = 1e3 * t_build
        err[key] = {
            "mean": float(np.abs(m_ours - m_sk).max()),
            "var": float(np.abs(v_ours - v_sk).max()),
        }
        print(
            f"{n:>6} {1e3 * ours:>11.2f} ms {1e3 * t_add:>8.2f} {1e3 * t_sync:>8.2f}"
            f" {1e3 * sk:>7.1f} ms {sk / ours:>7.1f}x"
            f" {1e3 * t_fit:>6.0f} ms {1e3 * t_build:>9.0f} ms",
            file=log,
        )
    out = {
        "benchmark": "gp_speed",
        "d": 4,
        "n_query": len(Q),
        "kernel": {"length_scales": LENGTH_SCALES, "signal_var": SIGNAL_VAR},
        "noise_var": NOISE_VAR,
        "ns": ns,
        "speedup_vs_sklearn": res["speedup"],
        "ours_ms": res["ours_ms"],
        "ours_add_ms": res["ours_add_ms"],
        "ours_sync_ms": res["ours_sync_ms"],
        "sklearn_ms": res["sklearn_ms"],
        "ours_fit_ms": res["fit_ms"],
        "ours_cache_build_ms": res["build_ms"],
        "max_abs_diff_vs_sklearn": err,
        "repeats": {
            "ours": args.repeats,
            "sklearn": {str(n): SKLEARN_REPEATS.get(n, 3) for n in ns},
        },
        "env": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "sklearn": sklearn.__version__,
            "cpus": os.cpu_count(),
            "loadavg_1min_start_end": [load_start[0], os.getloadavg()[0]],
        },
    }
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
