"""Epsilon-greedy tabular Q-learning in the top rung (model-free reference).

``Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a))``, with no bootstrap from a terminal
sample. The random draws of step ``i`` come from a generator seeded with ``(seed, i)``, so a run
resumed from its log takes the same actions as one that was never interrupted. There is no
convergence test: the run uses its whole ``max_samples`` budget.
"""

from __future__ import annotations

import numpy as np

from mfrl.agents.base import Agent
from mfrl.config import Config, RungConfig
from mfrl.ladder import Ladder
from mfrl.planning import greedy
from mfrl.runlog import Sample


class QLearning(Agent):
    """Tabular Q-learning on the top rung's grid."""

    name = "qlearning"

    def __init__(self, cfg: Config, ladder: Ladder, rung_cfgs: list[RungConfig]):
        super().__init__(cfg, ladder, rung_cfgs)
        grid = ladder.top.grid
        self.Q = np.full((grid.n_cells, ladder.top.n_actions), float(cfg.agent.q_init))

    def first_rung(self) -> int:
        return len(self.ladder) - 1

    def cell(self, position) -> int:
        return int(self.ladder.top.grid.cells_of(np.asarray(position))[0])

    def choose(self) -> tuple[int, float]:
        rng = np.random.default_rng([self.cfg.seed, self.n_samples])
        q = self.Q[self.cell(self.position)]
        if rng.random() < self.cfg.agent.epsilon:
            return int(rng.integers(len(q))), 1.0
        best = np.flatnonzero(q == q.max())
        return int(best[rng.integers(len(best))]), 0.0

    def learn(self, s: Sample, *, live: bool) -> None:
        a = self.cfg.agent
        si, sn = self.cell(s.state), self.cell(s.next_state)
        target = s.reward + (0.0 if s.done else a.gamma * float(self.Q[sn].max()))
        self.Q[si, s.action] += a.learning_rate * (target - self.Q[si, s.action])

    def policy(self) -> np.ndarray:
        return self.Q.argmax(axis=1)

    def exploitation(self) -> tuple[np.ndarray, float | None]:
        """The greedy policy of the action values (ties by the run's order) and V(start)."""
        policy = greedy(self.Q, 0.0, self.tie_priority(self.top))
        return policy, float(self.Q[self.ladder.top.start_cell].max())

    def summary(self) -> dict:
        return {"start_value": float(self.Q[self.ladder.top.start_cell].max())}
