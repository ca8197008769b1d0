"""The rung interface every simulator of the fidelity ladder implements.

A rung is one level of the ladder: the kinematic grid, the MuJoCo quadrotor, MuJoCo with wind,
the real vehicle over MAVLink. Agents see a rung only through this interface. States are
continuous positions ``(x, y)`` in metres in the scene's world frame; actions are indices into
:data:`mfrl.core.ACTIONS`, each a move of one cell of the rung's grid. Rungs know nothing of GPs
or agents.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from mfrl.core import ACTION_NAMES, ACTIONS, N_ACTIONS, Transition, outcome
from mfrl.world.scene import OccupancyGrid, Scene

# The actions and the transition are defined in mfrl.core; the rung interface speaks them.
__all__ = ["ACTIONS", "ACTION_NAMES", "Rung", "Transition"]


class Rung(ABC):
    """One simulator (or the real vehicle) of the ladder.

    Attributes set by every implementation:
        name: registry name (``grid``, ``mujoco``, ...).
        level: ladder level; decides which of the scene's obstacles exist in this rung.
        scene: the scene this rung flies.
        grid: the rung's state space, a grid of cells over the scene's arena. Its occupancy is the
            rung's ground truth and is never shown to a learner.
        dt: time scaling Delta_i in seconds: the time one action (one cell move) takes.
        cost: cost of one sample, in units of the cheapest rung.
    """

    name: str
    level: int
    scene: Scene
    grid: OccupancyGrid
    dt: float
    cost: float
    #: Whether :meth:`reset` may place the vehicle anywhere (simulators) or not (real vehicle).
    can_teleport: bool = True

    @property
    def cell_size(self) -> float:
        return self.grid.cell_size

    @property
    def n_actions(self) -> int:
        return N_ACTIONS

    @property
    def goal_cell(self) -> int:
        return self.grid.flat_index(self.grid.cell_of(self.scene.goal))

    @property
    def start_cell(self) -> int:
        return self.grid.flat_index(self.grid.cell_of(self.scene.start))

    def at_goal(self, xy) -> bool:
        """Whether position ``xy`` lies in the goal cell of this rung's grid."""
        grid = self.grid
        return grid.cell_of(xy) == grid.cell_of(self.scene.goal)

    def transition(
        self,
        state: np.ndarray,
        action: int,
        next_state: np.ndarray,
        info: dict[str, Any],
        *,
        blocked: bool = False,
        crashed: bool = False,
    ) -> Transition:
        """The transition of a move that ended at ``next_state``, with the reward and ``done``
        of :func:`mfrl.core.outcome` (the goal is this rung's goal cell)."""
        reward, done = outcome(
            self.scene.rewards, at_goal=self.at_goal(next_state), blocked=blocked, crashed=crashed
        )
        return Transition(state, action, next_state, reward, done, info)

    @abstractmethod
    def reset(self, *, seed: int | None = None, position: np.ndarray | None = None) -> np.ndarray:
        """Start an episode at ``position`` (default: the scene's start); return the state."""

    @abstractmethod
    def step(self, action: int) -> Transition:
        """Execute one action and return the observed transition."""

    @property
    @abstractmethod
    def position(self) -> np.ndarray:
        """The vehicle's current position ``(x, y)``."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release what the rung holds (a physics model, a link, a renderer)."""

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(name={self.name!r}, level={self.level}, "
            f"cell_size={self.cell_size}, dt={self.dt}, cost={self.cost})"
        )
