"""Naive tabular Q-learning on discretised readings (thesis Algorithm 1), epsilon-greedy.

The table's state is the tuple of every beam's normalised reading cut into ``bins`` equal levels
(``bins = 20`` with 20-level readings is the readings themselves, the thesis's state); unseen
states hold ``q_init``. After each transition,
``Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))``, without the bootstrap term after
a crash (the episode ended; the robot was respawned). Exploration decays linearly from
``epsilon_start`` to ``epsilon_end`` over ``epsilon_decay`` samples. Greedy ties are broken at
random, so an unseen state gets a random action rather than always the first one.
"""

from __future__ import annotations

import numpy as np

from mfrl.core import Transition
from mfrl.gpq.config import QLearningConfig, SensorConfig
from mfrl.gpq.skill import N_ACTIONS, SkillRung, normalise

__all__ = ["QLearner"]


class QLearner:
    """A tabular Q-function over discretised readings, learned online."""

    def __init__(self, cfg: QLearningConfig, sensor: SensorConfig, *, seed: int | None = 0):
        self.cfg = cfg
        self.sensor = sensor
        self.table: dict[tuple[int, ...], np.ndarray] = {}
        self.samples = 0
        self._rng = np.random.default_rng(seed)

    def key(self, readings) -> tuple[int, ...]:
        """The table's state of ``readings``."""
        b = self.cfg.bins
        idx = np.minimum(np.floor(normalise(readings, self.sensor) * b), b - 1)
        return tuple(int(v) for v in idx)

    def values(self, readings) -> np.ndarray:
        """``Q(s, .)`` (``q_init`` for an unseen state); a copy."""
        row = self.table.get(self.key(readings))
        return np.full(N_ACTIONS, self.cfg.q_init) if row is None else row.copy()

    def _row(self, key: tuple[int, ...]) -> np.ndarray:
        row = self.table.get(key)
        if row is None:
            row = self.table[key] = np.full(N_ACTIONS, self.cfg.q_init)
        return row

    @property
    def epsilon(self) -> float:
        c = self.cfg
        frac = min(1.0, self.samples / c.epsilon_decay)
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    def greedy(self, readings) -> int:
        q = self.values(readings)
        best = np.flatnonzero(q == q.max())
        return int(best[0] if len(best) == 1 else self._rng.choice(best))

    def act(self, readings) -> int:
        """Epsilon-greedy action."""
        if self._rng.random() < self.epsilon:
            return int(self._rng.integers(N_ACTIONS))
        return self.greedy(readings)

    def update(self, t: Transition) -> None:
        """One Q-learning update from transition ``t``."""
        c = self.cfg
        row = self._row(self.key(t.state))
        target = t.reward
        if not t.done:
            target += c.gamma * float(self.values(t.next_state).max())
        row[t.action] += c.alpha * (target - row[t.action])
        self.samples += 1

    def learn(self, rung: SkillRung, n: int) -> list[Transition]:
        """``n`` epsilon-greedy steps in ``rung``, each followed by its update."""
        out = []
        s = rung.readings
        for _ in range(n):
            t = rung.step(self.act(s))
            self.update(t)
            out.append(t)
            s = t.next_state
        return out
