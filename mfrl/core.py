"""What every part of mfrl shares: the actions, a transition, and a move's reward and outcome.

States are continuous positions ``(x, y)`` in metres in the scene's world frame (x east, y north);
an action is an index into :data:`MOVES`, a move of one cell of a rung's grid. This module imports
nothing of mfrl: simulators, models, logs and learners all build on it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "ACTIONS",
    "ACTION_NAMES",
    "MOVES",
    "N_ACTIONS",
    "Rewards",
    "Transition",
    "outcome",
]

#: Action names, in index order.
ACTION_NAMES: tuple[str, ...] = ("N", "S", "E", "W")
#: Cell offset ``(dx, dy)`` of each action, in cell units (the one definition of the actions).
MOVES: tuple[tuple[int, int], ...] = ((0, 1), (0, -1), (1, 0), (-1, 0))
#: Unit direction of each action in the world frame: :data:`MOVES` as floats, read-only.
ACTIONS: np.ndarray = np.array(MOVES, dtype=float)
ACTIONS.setflags(write=False)
N_ACTIONS = len(MOVES)


@dataclass(frozen=True)
class Transition:
    """One observed transition ``(s, a, s', r, done)`` and what the rung saw on the way."""

    state: np.ndarray
    action: int
    next_state: np.ndarray
    reward: float
    done: bool
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Rewards:
    """Reward dynamics of a scene: reaching the goal, each step, running into an obstacle."""

    goal: float = 50.0
    step: float = -1.0
    collision: float = -20.0


def outcome(
    rewards: Rewards, *, at_goal: bool, blocked: bool = False, crashed: bool = False
) -> tuple[float, bool]:
    """Reward and ``done`` of a move, the same on every rung.

    A crash earns the collision reward and ends the episode; a blocked move (the vehicle stayed
    in its cell) earns the collision reward and the episode goes on; a move ending in the goal
    cell earns the goal reward and ends it; any other move earns the step reward.
    """
    if crashed:
        return rewards.collision, True
    if blocked:
        return rewards.collision, False
    if at_goal:
        return rewards.goal, True
    return rewards.step, False
