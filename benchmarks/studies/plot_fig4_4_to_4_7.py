"""Thesis Figs. 4.4-4.7 from single GP-MFRL runs: the rung of every sample and the samples per rung
over time (Fig. 4.4), and the predictive-std heatmaps of the greedy action after initialisation
and at the end (Figs. 4.5-4.7).

    python benchmarks/studies/plot_fig4_4_to_4_7.py [--ladder grid,grid] [--seed 0] [--tag grid]

Runs (not from a sweep: these figures are of one run each): ``four_walls`` (start (-10, -10),
goal (10, 10): Figs. 4.4 and 4.5); the same walls with the goal moved to (-10, 10), straight
north of the start, where the grid rung's short way (up the west edge) is closed in the top rung
by wall D (Fig. 4.6). Fig. 4.7 is about walls that only some rungs have: here A and B are in
both rungs and C, D in the top rung only, which both runs' heatmaps show.
"""

from __future__ import annotations

import argparse
import re
import tempfile
from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from common import RESULTS

from mfrl.agents import make_agent
from mfrl.config import SCENES_DIR, Config, from_dict
from mfrl.ladder import Ladder, resolve_rungs
from mfrl.plots import _imshow
from mfrl.world.scene import load_scene


def learn(scene_path: Path, ladder: list[str], seed: int):
    cfg = from_dict(Config, {"scene": str(scene_path), "ladder": ladder, "seed": seed}, "")
    scene = load_scene(scene_path)
    cfg = replace(cfg, rungs=resolve_rungs(cfg, scene))
    lad = Ladder.build(cfg, scene, cfg.rungs)
    agent = make_agent(cfg, lad, cfg.rungs)
    rungs = []
    while not agent.done():
        agent.step()
        rungs.append(agent.d)
    return agent, rungs


def heat(ax, agent, var, title):
    grid = agent.ladder.top.grid
    policy = agent.policy()
    std = np.sqrt(2.0 * var[np.arange(grid.n_cells), policy]).reshape(grid.shape)
    im = _imshow(ax, grid, std, cmap="viridis", vmin=0.0, vmax=float(np.sqrt(2.0 * var.max())))
    sc = agent.ladder.top.scene
    ax.plot(*sc.start[:2], "o", color="lime", ms=8)
    ax.plot(*sc.goal[:2], "*", color="gold", ms=12)
    ax.set_title(title, fontsize=9)
    return im


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ladder", default="grid,grid")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tag", default="grid")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    ladder = args.ladder.split(",")
    args.out.mkdir(parents=True, exist_ok=True)
    base = SCENES_DIR / "four_walls.xml"
    with tempfile.TemporaryDirectory() as d:
        north = Path(d) / "four_walls_goal_north.xml"
        text = base.read_text()
        north.write_text(re.sub(r'(<site name="goal"[^>]*pos=")10 10', r"\g<1>-10 10", text))
        runs = {
            "four_walls": learn(base, ladder, args.seed),
            "goal north": learn(north, ladder, args.seed),
        }

    agent, rungs = runs["four_walls"]
    names = [f"{i}: {r.name} (level {r.level})" for i, r in enumerate(agent.ladder)]
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    axes[0].step(np.arange(len(rungs)), rungs, where="post")
    axes[0].set_yticks(range(len(names)), names)
    axes[0].set_title(
        f"Fig. 4.4: rung of each sample, one run (seed {args.seed}, "
        f"psi {agent.cfg.agent.psi:g}, Psi {agent.cfg.agent.Psi:g})"
    )
    counts = np.zeros((len(rungs), len(names)))
    for t, r in enumerate(rungs):
        counts[t:, r] += 1
    for i, n in enumerate(names):
        axes[1].plot(counts[:, i], label=n)
    axes[1].set_xlabel("sample")
    axes[1].set_ylabel("samples so far")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.savefig(args.out / f"fig4_4_{args.tag}.png", dpi=110, bbox_inches="tight")
    plt.close(fig)

    fig, axes = plt.subplots(2, 2, figsize=(11, 9.5))
    fig.subplots_adjust(wspace=0.35, hspace=0.3)
    for row, (name, (ag, _)) in zip(axes, runs.items(), strict=True):
        init, final = ag.variance_maps()
        heat(row[0], ag, init, f"{name}: after initialisation")
        im = heat(row[1], ag, final, f"{name}: at the end ({ag.samples_per_rung} samples)")
        fig.colorbar(im, ax=row, shrink=0.8, label="std of predicted velocity, greedy action")
    fig.suptitle(
        "Figs. 4.5-4.7: walls A, B exist in both rungs, C, D (west) in the top rung only; "
        f"ladder {args.ladder}, seed {args.seed}",
        fontsize=10,
    )
    fig.savefig(args.out / f"fig4_5_7_{args.tag}.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    for name, (ag, _) in runs.items():
        print(name, "samples per rung", ag.samples_per_rung, "switches", len(ag.switches))


if __name__ == "__main__":
    main()
