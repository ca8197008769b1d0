"""Roll-outs: a policy flown from the start in a rung, apart from learning (never logged)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mfrl.rungs.base import Rung
from mfrl.world.grid import OccupancyGrid


@dataclass(frozen=True)
class EvalResult:
    episodes: int
    success_rate: float
    path_ratio: float | None  # mean steps to the goal over the shortest-path steps
    mean_steps: float | None
    shortest_steps: int | None
    mean_return: float
    mean_discounted_return: float
    route: tuple[tuple[float, float], ...] = field(default=(), repr=False)  # episode 1's positions
    timeouts: int = 0  # moves that ended by time, not arrival (rungs that report it)

    def to_dict(self) -> dict:
        """The figures (``summary.json``'s ``eval``), without the route."""
        return {k: v for k, v in self.__dict__.items() if k != "route"}


def episode_seeds(eval_seed: int, run_seed: int, n: int, stream: int = 0) -> list[int]:
    """``n`` roll-out seeds drawn for one run: from ``(eval_seed, run_seed, stream)``, so two
    runs (two seeds) are evaluated on different noise, and streams (curve, final) differ."""
    ss = np.random.SeedSequence([int(eval_seed), int(run_seed), int(stream)])
    return [int(v) for v in ss.generate_state(n, dtype=np.uint32)]


def rollout(
    rung: Rung,
    policy: np.ndarray,
    episodes: int,
    max_steps: int,
    gamma: float,
    seed: int,
    seeds: Sequence[int] | None = None,
    policy_grid: OccupancyGrid | None = None,
) -> EvalResult:
    """Run ``policy`` (an action per cell of ``policy_grid``, default ``rung.grid``) from the
    start, ``episodes`` times; episode ``k`` resets the rung with ``seeds[k]`` if given, else
    ``seed + k``."""
    grid = rung.grid
    pgrid = policy_grid or grid
    start, goal = grid.cell_of(rung.scene.start), grid.cell_of(rung.scene.goal)
    shortest = grid.shortest_path_steps(start, goal)
    steps_to_goal, returns, disc = [], [], []
    route: list[tuple[float, float]] = []
    timeouts = 0
    for ep in range(episodes):
        pos = rung.reset(seed=seed + ep if seeds is None else int(seeds[ep]))
        if ep == 0:
            route.append((float(pos[0]), float(pos[1])))
        total, discounted = 0.0, 0.0
        for t in range(max_steps):
            tr = rung.step(int(policy[pgrid.flat_index(pgrid.cell_of(pos))]))
            timeouts += bool(tr.info.get("timeout"))
            total += tr.reward
            discounted += gamma**t * tr.reward
            pos = tr.next_state
            if ep == 0:
                route.append((float(pos[0]), float(pos[1])))
            if rung.at_goal(pos):
                steps_to_goal.append(t + 1)
                break
            if tr.done:
                break
        returns.append(total)
        disc.append(discounted)
    successes = len(steps_to_goal)
    mean_steps = float(np.mean(steps_to_goal)) if successes else None
    ratio = mean_steps / shortest if (mean_steps is not None and shortest) else None
    return EvalResult(
        episodes=episodes,
        success_rate=successes / episodes,
        path_ratio=ratio,
        mean_steps=mean_steps,
        shortest_steps=shortest,
        mean_return=float(np.mean(returns)),
        mean_discounted_return=float(np.mean(disc)),
        route=tuple(route),
        timeouts=timeouts,
    )
