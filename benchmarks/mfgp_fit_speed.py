"""Fitting speed of the autoregressive GP's rung likelihood: numpy (analytic) against JAX (jit).

    python benchmarks/mfgp_fit_speed.py [--json] [--ns 64,256,1024,2048] [--maxiter 20]

Data: a two-rung ladder with ``n`` samples per rung at the same inputs ``(x, y, a_x, a_y)``
(positions in [-10, 10]^2, unit moves), 2 outputs; the top rung's targets are ``0.8`` times the
lower rung's smooth field plus a small discrepancy and noise. For each ``n`` and each backend,
in the same run: (a) one LML + gradient evaluation of rung 1 (median of repeats; JAX after its
compile, padded to the capacity of ``n``), (b) the JAX compile time for that capacity (first call
minus a warm call), (c) one fit of rung 1 (L-BFGS-B from the same start, no restarts,
``maxiter`` iterations at most, on all ``n`` points). ``--json`` prints one JSON object to
stdout (the table goes to stderr).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import jax
import numpy as np
import scipy

from mfrl.gp import RBF, AutoregressiveGP
from mfrl.gp.ar_lml import rung_lml
from mfrl.gp.ar_lml_jax import _compiled, capacity, pad, rung_lml_jax

ACTIONS = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]])
BOUNDS = np.log([[0.3, 20.0], [0.3, 20.0], [0.2, 2.0], [0.2, 2.0], [1e-4, 4.0], [1e-4, 1.0]])
P0 = np.array([1.0, np.log(3.0), np.log(3.0), np.log(0.5), np.log(0.5), 0.0, np.log(1e-2)])
REPEATS = {64: 50, 256: 20, 1024: 5, 2048: 3}


def ladder_data(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = np.hstack([rng.uniform(-10, 10, (n, 2)), ACTIONS[rng.integers(4, size=n)]])
    field = np.stack([np.sin(0.3 * X[:, 0]) * X[:, 2], np.cos(0.2 * X[:, 1]) * X[:, 3]], axis=1)
    y0 = field + rng.normal(0, 0.05, (n, 2))
    y1 = 0.8 * field + 0.1 * np.sin(0.5 * X[:, :1]) + rng.normal(0, 0.05, (n, 2))
    return X, y0, y1


def model(X, y0, y1, backend: str, maxiter: int) -> AutoregressiveGP:
    kern = RBF(np.exp(P0[1:5]), 1.0)
    gp = AutoregressiveGP(
        [kern, kern],
        [1e-2, 1e-2],
        [BOUNDS, BOUNDS],
        d=4,
        m=2,
        optimize=False,
        max_fit_points=len(X),
        restarts=0,
        maxiter=maxiter,
        backend=backend,
    )
    gp.add(0, X, y0)
    gp.add(1, X, y1)
    gp.optimize = True
    return gp


def median_time(f, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def bench(n: int, maxiter: int) -> dict:
    X, y0, y1 = ladder_data(n)
    gp = model(X, y0, y1, "numpy", maxiter)
    M = gp.mean(0, X)
    reps = REPEATS.get(n, 3)
    row: dict = {"n": n, "capacity": capacity(n)}
    row["numpy_eval_s"] = median_time(lambda: rung_lml(P0, X, y1, M), reps)
    padded = pad(X, y1, M)
    _compiled.cache_clear()
    t = time.perf_counter()
    rung_lml_jax(P0, *padded)
    first = time.perf_counter() - t
    row["jax_eval_s"] = median_time(lambda: rung_lml_jax(P0, *padded), reps)
    row["jax_compile_s"] = first - row["jax_eval_s"]
    a, b = rung_lml(P0, X, y1, M), rung_lml_jax(P0, *padded)
    row["max_rel_diff"] = float(
        max(abs(a[0] - b[0]) / abs(a[0]), np.max(np.abs(a[1] - b[1])) / np.max(np.abs(a[1])))
    )
    for backend in ("numpy", "jax"):
        g = model(X, y0, y1, backend, maxiter)
        t = time.perf_counter()
        g.fit_rung(1)
        row[f"{backend}_fit_s"] = time.perf_counter() - t
        row[f"{backend}_fit_nit"] = g.fit_info[1]["nit"]
        row[f"{backend}_rho"] = g.rho(1)
    row["eval_ratio_jax_numpy"] = row["jax_eval_s"] / row["numpy_eval_s"]
    row["fit_ratio_jax_numpy"] = row["jax_fit_s"] / row["numpy_fit_s"]
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--ns", default="64,256,1024,2048")
    ap.add_argument("--maxiter", type=int, default=20)
    args = ap.parse_args(argv)
    rows = []
    head = (
        f"{'n':>5} {'np eval':>9} {'jax eval':>9} {'ratio':>6} {'compile':>8} "
        f"{'np fit':>8} {'jax fit':>8} {'ratio':>6} {'nit np/jax':>10}"
    )
    print(head, file=sys.stderr)
    for n in (int(s) for s in args.ns.split(",")):
        r = bench(n, args.maxiter)
        rows.append(r)
        print(
            f"{n:>5} {r['numpy_eval_s'] * 1e3:>7.2f}ms {r['jax_eval_s'] * 1e3:>7.2f}ms "
            f"{r['eval_ratio_jax_numpy']:>6.2f} {r['jax_compile_s']:>7.2f}s "
            f"{r['numpy_fit_s']:>7.2f}s {r['jax_fit_s']:>7.2f}s {r['fit_ratio_jax_numpy']:>6.2f} "
            f"{r['numpy_fit_nit']:>5}/{r['jax_fit_nit']}",
            file=sys.stderr,
        )
    if args.json:
        info = {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "jax": jax.__version__,
            "cpus": os.cpu_count(),
            "loadavg": os.getloadavg(),
            "maxiter": args.maxiter,
        }
        json.dump({"info": info, "rows": rows}, sys.stdout, indent=1)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
