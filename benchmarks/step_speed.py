"""One whole GP-MFRL step on four_walls at n = 1000 samples (target: under 20 ms).

    python benchmarks/step_speed.py [--json] [--no-baseline]

A step = choose (the switching test and the greedy action), execute it in the grid rung, add the
sample to the GP, update the posterior over the rung's 21 x 21 x 4 state-actions, rebuild the
transition probabilities and replan warm-started from the last values. The baseline, measured in
the same run, is the thesis's original structure for one model update: two scikit-learn GP refits
(one per output) with 9 optimiser restarts, one predict call per state-action, and one scipy
normal density integral per neighbouring cell.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mfrl.agents import make_agent
from mfrl.config import load_config
from mfrl.dynamics import features
from mfrl.ladder import Ladder, resolve_rungs
from mfrl.planning import value_iteration
from mfrl.world.scene import load_scene


def build_agent(n: int, seed: int = 0):
    """A GP-MFRL agent on grid,grid whose GP holds ``n`` samples from random cells and actions."""
    cfg = load_config(ladder=["grid", "grid"], seed=seed)
    scene = load_scene(cfg.scene_path())
    rcs = resolve_rungs(cfg, scene)
    ladder = Ladder.build(cfg, scene, rcs)
    agent = make_agent(cfg, ladder, rcs)
    rng = np.random.default_rng(seed)
    top = ladder.top
    free = np.flatnonzero(~top.grid.blocked.ravel())
    for _ in range(n):
        top.reset(position=top.grid.centres()[rng.choice(free)])
        tr = top.step(int(rng.integers(4)))
        agent.model.add(tr.state, tr.action, tr.next_state, top.dt, agent.speeds[-1])
    agent.switch(agent.top, "benchmark")
    agent.plan(agent.top, fresh=True)
    top.reset()
    return agent


def time_steps(agent, steps: int) -> dict[str, float]:
    """Median wall time of whole steps, and of each part measured separately."""
    whole = []
    for _ in range(steps):
        t = time.perf_counter()
        agent.step()
        whole.append(time.perf_counter() - t)
    view = agent.views[agent.top]
    rung = agent.ladder.top
    parts: dict[str, list[float]] = {"add": [], "sync": [], "tabular": [], "replan": []}
    for _ in range(steps):
        s = rung.position
        tr = rung.step(int(agent.greedy(agent.top, s)))
        t0 = time.perf_counter()
        agent.model.add(tr.state, tr.action, tr.next_state, rung.dt, agent.speeds[-1])
        t1 = time.perf_counter()
        view.sync()
        t2 = time.perf_counter()
        tab = view.tabular(rung.scene.rewards, rung.goal_cell)
        t3 = time.perf_counter()
        value_iteration(tab, 0.99, 1e-3, V0=agent.plans[agent.top].V)
        t4 = time.perf_counter()
        for k, v in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            parts[k].append(v)
        if tr.done:
            rung.reset()
    out = {"step_ms": 1000 * float(np.median(whole))}
    out.update({f"{k}_ms": 1000 * float(np.median(v)) for k, v in parts.items()})
    return out


def original_update(agent) -> float:
    """Seconds for one model update in the thesis's original structure (see module docstring)."""
    import warnings

    from scipy.stats import norm
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    gp = agent.model.gp
    X, Y = gp.X_, gp.Y_
    rung = agent.ladder.top
    grid = rung.grid
    warnings.filterwarnings("ignore", module="sklearn")
    t = time.perf_counter()
    models = []
    for j in range(2):
        kernel = ConstantKernel(1.0) * RBF(np.ones(4)) + WhiteKernel(0.01)
        models.append(
            GaussianProcessRegressor(kernel, n_restarts_optimizer=9, random_state=0).fit(X, Y[:, j])
        )
    c = grid.cell_size
    for s, centre in enumerate(grid.centres()):
        for a in range(4):
            x = features(centre, [a])
            mx, sx = models[0].predict(x, return_std=True)
            my, sy = models[1].predict(x, return_std=True)
            for ox in (-1, 0, 1):
                for oy in (-1, 0, 1):
                    lo = centre + np.array([ox, oy]) * c - c / 2
                    (norm.cdf(lo[0] + c, mx[0], sx[0]) - norm.cdf(lo[0], mx[0], sx[0])) * (
                        norm.cdf(lo[1] + c, my[0], sy[0]) - norm.cdf(lo[1], my[0], sy[0])
                    )
        del s
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1030, help="samples in the GP (past the 1024 refit)")
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--no-baseline", action="store_true", help="skip the original-code run (minutes)"
    )
    args = ap.parse_args()
    agent = build_agent(args.n)
    out: dict[str, float | int] = {"n": agent.model.gp.n_}
    out.update(time_steps(agent, args.steps))
    if not args.no_baseline:
        out["original_update_s"] = original_update(agent)
        out["speedup_vs_original"] = 1000 * out["original_update_s"] / out["step_ms"]
    if args.json:
        print(json.dumps(out))
        return
    print(f"GP-MFRL step on four_walls at n = {out['n']}: {out['step_ms']:.2f} ms (median)")
    print(
        "  parts: add {add_ms:.2f} ms, posterior sync {sync_ms:.2f} ms, transitions "
        "{tabular_ms:.2f} ms, warm replan {replan_ms:.2f} ms".format(**out)
    )
    if "original_update_s" in out:
        print(
            f"  original structure, one model update: {out['original_update_s']:.2f} s "
            f"({out['speedup_vs_original']:.0f}x slower than a whole step here)"
        )


if __name__ == "__main__":
    main()
