"""The protocol's metrics of one run (summary.json's ``metrics``, docs/run-directory.md).

- M1: the learning curves (``curve.jsonl``): discounted return from the start, success rate,
  the learner's own V(start).
- M2: top-rung samples until the evaluated discounted return is within ``epsilon`` of the optimal
  return and stays there to the end of the curve; a run that never gets there is ``None`` (never).
- M3: what learning cost in the top rung: the regret of its samples and the collisions.
- M4: total samples and the cost-weighted sum over rungs at cost ratios 1:10:100 and 1:100:10^4.
- M5: the learner's own stopping count, labelled as such, with a false-convergence flag.

The optimal return is computed on the top rung's grid by value iteration on its true occupancy
(a free move enters the neighbouring cell, a blocked one stays with the collision reward, the
goal is absorbing), with the scene's rewards and the learner's discount.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mfrl.core import ACTIONS
from mfrl.evaluation.curve import SUCCESS_RATE as SUCCESS_THRESHOLD
from mfrl.planning import TabularModel, value_iteration
from mfrl.rungs.base import Rung
from mfrl.runlog import Sample, read_samples

#: Cost ratios between neighbouring rungs that M4 reports (rung i costs ratio ** i).
COST_RATIOS = (10, 100)
#: What M5 counts, as the summary labels it.
OWN_STOP_LABEL = "the learner's own stopping rule (not the protocol's M2)"


def true_model(rung: Rung) -> TabularModel:
    """The top rung's deterministic MDP on its true occupancy (never shown to a learner)."""
    grid, rewards = rung.grid, rung.scene.rewards
    S, A = grid.n_cells, len(ACTIONS)
    c = grid.centres()
    nx, ny = grid.shape
    x0, y0 = grid.origin
    goal = rung.goal_cell
    succ = np.zeros((S, A, 1), dtype=np.int64)
    reward = np.zeros((S, A, 1))
    free = ~grid.blocked.ravel()
    for a, move in enumerate(ACTIONS):
        target = c + np.asarray(move, dtype=float) * grid.cell_size
        inside = (
            (target[:, 0] >= x0)
            & (target[:, 0] < x0 + nx * grid.cell_size)
            & (target[:, 1] >= y0)
            & (target[:, 1] < y0 + ny * grid.cell_size)
        )
        t = grid.cells_of(target)
        ok = inside & free[t]
        succ[:, a, 0] = np.where(ok, t, np.arange(S))
        reward[:, a, 0] = np.where(
            ok, np.where(t == goal, rewards.goal, rewards.step), rewards.collision
        )
    terminal = np.zeros(S, dtype=bool)
    terminal[goal] = True
    return TabularModel(succ=succ, prob=np.ones((S, A, 1)), reward=reward, terminal=terminal)


def optimal_values(rung: Rung, gamma: float) -> np.ndarray:
    """V* of every cell of ``rung``'s grid on its true occupancy."""
    return value_iteration(true_model(rung), gamma, tol=1e-9, max_sweeps=100_000).V


def never_return(step: float, gamma: float, steps: int) -> float:
    """The discounted return of a roll-out that takes ``steps`` free moves and never reaches the
    goal: ``step (1 - gamma^steps) / (1 - gamma)`` (what a policy that wanders scores)."""
    return float(step * (1.0 - gamma**steps) / (1.0 - gamma))


def final_score(ret: float, optimal: float, never: float) -> float | None:
    """A return on a common scale across worlds: ``(ret - never) / (optimal - never)``, 1 for
    the optimal return, 0 for wandering to the step limit, below 0 for worse (collisions);
    None where the two references coincide."""
    span = optimal - never
    return float((ret - never) / span) if span > 0 else None


def cost_at(samples_per_rung: Sequence[int], ratio: float) -> float:
    """Samples weighted by rung cost ``ratio ** i`` (rung 0 costs 1)."""
    return float(sum(n * ratio**i for i, n in enumerate(samples_per_rung)))


def costs(samples_per_rung: Sequence[int]) -> dict[str, float]:
    return {f"cost_ratio_{r}": cost_at(samples_per_rung, r) for r in COST_RATIOS}


def to_optimal(
    points: Sequence[dict[str, Any]], optimal: float, epsilon: float
) -> dict[str, Any] | None:
    """M2: the first curve point from which every later point (the final one included) has a
    mean discounted return of at least ``optimal - epsilon``: its top-rung and total samples and
    its costs. ``None`` when the last point misses (never)."""
    good = [p["mean_discounted_return"] >= optimal - epsilon for p in points]
    if not good or not good[-1]:
        return None
    i = len(good)
    while i > 0 and good[i - 1]:
        i -= 1
    p = points[i]
    per_rung = p.get("samples_per_rung") or []
    return {
        "top_samples": p["top_samples"],
        "total_samples": p["total_samples"],
        **costs(per_rung),
    }


def top_rung_learning(
    samples: Iterable[Sample], top: int, rung: Rung, V: np.ndarray, gamma: float
) -> dict[str, Any]:
    """M3: over the learning samples taken in the top rung, the regret (the sum of each sample's
    Bellman gap under the true model, ``V*(s) - r - gamma V*(s')``, 0 for an optimal move) and the
    collisions (blocked moves and crashes)."""
    n, regret, collisions = 0, 0.0, 0
    collision = rung.scene.rewards.collision
    for s in samples:
        if s.rung_index != top:
            continue
        n += 1
        cs, cn = rung.grid.cells_of(np.array([s.state, s.next_state]))
        future = 0.0 if s.done else gamma * float(V[cn])
        regret += float(V[cs]) - s.reward - future
        info = s.info or {}
        collisions += bool(info.get("blocked") or info.get("crashed") or s.reward == collision)
    return {"samples": n, "regret": regret, "collisions": collisions}


def run_metrics(
    *,
    rung: Rung,
    gamma: float,
    epsilon: float,
    log: Path,
    top: int,
    samples_per_rung: Sequence[int],
    cost: float,
    converged: bool,
    final_success: float,
    points: Sequence[dict[str, Any]] | None,
    schedule: str | None,
    steps: int | None = None,
) -> dict[str, Any]:
    """M1-M5 of a finished run (``points``: its learning curve, final point last, or None;
    ``steps``: the final evaluation's step limit, for ``never_return``)."""
    V = optimal_values(rung, gamma)
    optimal = float(V[rung.start_cell])
    m2 = to_optimal(points, optimal, epsilon) if points else None
    n_top = samples_per_rung[top]
    never = never_return(rung.scene.rewards.step, gamma, steps) if steps else None
    return {
        "optimal_return": optimal,
        "never_return": never,
        "epsilon": epsilon,
        "curve": {"schedule": schedule, "points": len(points) if points else 0},
        "to_optimal": m2,
        "reached_optimal": None if not points else m2 is not None,
        "top_rung_learning": top_rung_learning(read_samples(log), top, rung, V, gamma),
        "samples": {"total": int(sum(samples_per_rung)), "cost": cost, **costs(samples_per_rung)},
        "own_stop": {
            "label": OWN_STOP_LABEL,
            "converged": converged,
            "top_samples": n_top if converged else None,
            "total_samples": int(sum(samples_per_rung)) if converged else None,
            "false_convergence": bool(converged and final_success < SUCCESS_THRESHOLD),
            "success_threshold": SUCCESS_THRESHOLD,
        },
    }
