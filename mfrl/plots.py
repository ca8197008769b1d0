"""The figures people look at after a run: rung switching, variance heatmaps, the policy."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from mfrl.core import ACTIONS
from mfrl.runlog import read_samples
from mfrl.world.grid import OccupancyGrid


def plot_run(run_dir: Path, agent, policy: np.ndarray, route=None) -> list[str]:
    """Write the run's PNGs into ``run_dir``; return their file names. ``route``: positions the
    final evaluation flew (its first episode), drawn over the policy."""
    top = agent.ladder.top
    rungs = [s.rung_index for s in read_samples(run_dir / "samples.jsonl")]
    names = [f"{i}: {r.name} (level {r.level})" for i, r in enumerate(agent.ladder)]
    values = agent.plan(agent.top).V if hasattr(agent, "plan") else None
    start, goal = top.scene.start, top.scene.goal
    files = {
        "switching.png": lambda: switching_trace(rungs, names),
        "policy.png": lambda: policy_map(top.grid, policy, values, start, goal, route),
    }
    if hasattr(agent, "variance_maps"):
        files["variance.png"] = lambda: variance_heatmaps(
            top.grid,
            agent.variance_maps(),
            policy,
            ["after initialisation", "at the end of learning"],
            start,
            goal,
        )
    for name, make in files.items():
        fig = make()
        fig.savefig(run_dir / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
    return list(files)


def switching_trace(rungs: list[int], names: list[str]):
    """Rung of every sample against the sample index (thesis Fig. 4.4)."""
    fig, ax = plt.subplots(figsize=(8, 2.6))
    if rungs:
        ax.step(np.arange(len(rungs)), rungs, where="post", lw=1.2)
    ax.set_yticks(range(len(names)), names)
    ax.set_ylim(-0.5, len(names) - 0.5)
    ax.set_xlabel("sample")
    ax.set_title("rung of each sample")
    ax.grid(alpha=0.3)
    return fig


def variance_heatmaps(grid: OccupancyGrid, variances, policy: np.ndarray, titles, start, goal):
    """Predictive standard deviation of the greedy action at every cell (thesis Fig. 4.5), one
    panel each, on one colour scale."""
    fig, axes = plt.subplots(
        1, len(variances), figsize=(4.6 * len(variances) + 1.2, 4.4), layout="constrained"
    )
    axes = np.atleast_1d(axes)
    S = grid.n_cells
    vmax = max(float(np.sqrt(2.0 * np.max(v))) for v in variances) or 1.0
    for ax, var, title in zip(axes, variances, titles, strict=True):
        # sqrt(sigma_x^2 + sigma_y^2): both outputs share one variance.
        std = np.sqrt(2.0 * var[np.arange(S), policy]).reshape(grid.shape)
        im = _imshow(ax, grid, std, cmap="viridis", vmin=0.0, vmax=vmax)
        _mark_start_goal(ax, start, goal)
        ax.set_title(f"predictive std, {title}")
    axes[0].legend(loc="upper left", fontsize=7, framealpha=0.8)
    fig.colorbar(im, ax=list(axes), shrink=0.85, label="std of predicted velocity (moves)")
    return fig


def policy_map(grid: OccupancyGrid, policy: np.ndarray, values, start, goal, route=None):
    """The greedy policy as arrows over the rung's obstacles, coloured by value if known, with
    the route the final evaluation flew."""
    fig, ax = plt.subplots(figsize=(5.8, 5), layout="constrained")
    shade = np.zeros(grid.shape) if values is None else np.asarray(values).reshape(grid.shape)
    im = _imshow(ax, grid, shade, cmap="magma")
    if values is not None:
        fig.colorbar(im, ax=ax, shrink=0.8, label="V(s): planned discounted return")
    c = grid.centres()
    free = ~grid.blocked.ravel()
    d = ACTIONS[policy] * grid.cell_size * 0.35
    ax.quiver(
        c[free, 0],
        c[free, 1],
        d[free, 0],
        d[free, 1],
        angles="xy",
        scale_units="xy",
        scale=1,
        color="white",
        width=0.004,
    )
    if route is not None and len(route) > 1:
        xy = np.asarray(route, dtype=float)
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:cyan", lw=2.2, label="flown (final evaluation)")
    _mark_start_goal(ax, start, goal)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    ax.set_title("greedy policy in the top rung")
    return fig


def _mark_start_goal(ax, start, goal) -> None:
    ax.plot(*start, "o", color="tab:green", mec="k", ms=10, label="start")
    ax.plot(*goal, "*", color="gold", mec="k", ms=15, label="goal")


def _imshow(ax, grid: OccupancyGrid, values: np.ndarray, **kw):
    nx, ny = grid.shape
    x0, y0 = grid.origin
    extent = (x0, x0 + nx * grid.cell_size, y0, y0 + ny * grid.cell_size)
    masked = np.ma.masked_where(grid.blocked, values)
    im = ax.imshow(masked.T, origin="lower", extent=extent, **kw)
    walls = np.ma.masked_where(~grid.blocked, np.ones(grid.shape))
    ax.imshow(walls.T, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.2)
    ax.add_patch(Rectangle((0, 0), 0, 0, color="0.17", label="wall (this rung)"))  # legend key
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    return im
