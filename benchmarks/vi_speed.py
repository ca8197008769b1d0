"""Value iteration speed on an N x N grid with 4 actions (target: 81 x 81 under 0.2 s).

    python benchmarks/vi_speed.py [--n 81] [--json]

Prints the cold-start time, the warm-start time (from the converged values), and the time of one
dense numpy sweep as the in-run baseline the sparse sweep is compared against.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mfrl.core import MOVES
from mfrl.planning import TabularModel, value_iteration


def grid_model(n: int, slip: float = 0.1) -> TabularModel:
    """An n x n grid, goal in the far corner, moves slip to the 8 cells around the target."""
    S = n * n
    ix, iy = np.divmod(np.arange(S), n)
    offsets = [(ox, oy) for ox in (-1, 0, 1) for oy in (-1, 0, 1)]
    succ = np.empty((S, 4, 9), dtype=np.int64)
    prob = np.empty((S, 4, 9))
    for a, (dx, dy) in enumerate(MOVES):
        for w, (ox, oy) in enumerate(offsets):
            tx = np.clip(ix + dx + ox, 0, n - 1)
            ty = np.clip(iy + dy + oy, 0, n - 1)
            succ[:, a, w] = tx * n + ty
            prob[:, a, w] = 1.0 - slip if (ox, oy) == (0, 0) else slip / 8
    goal = S - 1
    reward = np.full(succ.shape, -1.0)
    reward[succ == np.arange(S)[:, None, None]] = -20.0
    reward[succ == goal] = 50.0
    terminal = np.zeros(S, dtype=bool)
    terminal[goal] = True
    return TabularModel(succ, prob, reward, terminal)


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=81)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    model = grid_model(args.n)
    cold_plan = value_iteration(model, gamma=0.99, tol=1e-3)
    cold = _best(lambda: value_iteration(model, gamma=0.99, tol=1e-3), 5)
    warm = _best(lambda: value_iteration(model, gamma=0.99, tol=1e-3, V0=cold_plan.V), 5)
    V = cold_plan.V

    def dense_sweep():
        np.max(np.einsum("saw,saw->sa", model.prob, model.reward + 0.99 * V[model.succ]), axis=1)

    dense = _best(dense_sweep, 20)
    out = {
        "n": args.n,
        "sweeps": cold_plan.sweeps,
        "cold_s": cold,
        "warm_s": warm,
        "sweep_ms": 1000 * cold / cold_plan.sweeps,
        "dense_sweep_ms": 1000 * dense,
        "sparse_vs_dense_sweep": dense / (cold / cold_plan.sweeps),
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"value iteration {args.n}x{args.n}x4, gamma 0.99, tol 1e-3: {cold_plan.sweeps} sweeps,"
            f" cold {cold * 1000:.1f} ms, warm {warm * 1000:.1f} ms;"
            f" sparse sweep {out['sweep_ms']:.2f} ms vs dense numpy sweep {dense * 1000:.2f} ms"
            f" ({out['sparse_vs_dense_sweep']:.1f}x)"
        )


if __name__ == "__main__":
    main()
