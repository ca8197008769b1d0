"""Multi-fidelity R-max (Cutler, Walsh & How, "Real-world reinforcement learning via
multifidelity simulators", IEEE T-RO 2015), on the tabular planner of :mod:`mfrl.planning`.

Each rung keeps KWIK counts (:class:`~mfrl.agents.tabular.KnownCounts`): a state-action is
*known* in a rung after ``m`` samples there. The planner of rung ``d`` models every pair with the
data of the highest rung that knows it: its own or a higher rung's (more accurate: what the top
rung has learned is passed down), else a lower rung's, whose rewards get the fidelity bonus
``beta`` per rung between (the paper's optimistic ``R_{d-1} + beta_{d-1}``); a pair no rung knows
gets the optimistic value ``vmax`` (R-max's ``R_max / (1 - gamma)``; here the goal reward, the
largest return any policy can earn, since every other reward is negative).

Switching (the paper's Algorithm 1):

- *down*: in rung ``d > 0``, once rung ``d`` has learned a pair whose model differs from what the
  rungs below believed (unknown below, or a different most frequent move: ``change_d``), the agent
  returns to ``d - 1`` when the greedy action's pair is unknown in ``d - 1`` and above (cheaper to
  explore it there);
- *up*: after ``m_known`` consecutive samples of pairs already known at the rung, the policy has
  settled there and the agent moves up (``change`` of the new rung is cleared).

Learning ends at a goal in the top rung reached by an episode that sampled only pairs already
known there (R-max exploits: its model, so its plan, did not change on the way). The ``variance``
of a logged sample is 1 for a pair unknown at the rung, 0 for a known one.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from mfrl.agents.base import Agent
from mfrl.agents.tabular import KnownCounts, cell_map, transfer_successors
from mfrl.config import Config, RungConfig, m_per_rung
from mfrl.ladder import Ladder
from mfrl.planning import Plan, TabularModel, value_iteration
from mfrl.runlog import Sample


class RMaxMFRL(Agent):
    """Multi-fidelity R-max; see the module docstring."""

    name = "rmax-mfrl"
    multi_fidelity: ClassVar[bool] = True

    def __init__(self, cfg: Config, ladder: Ladder, rung_cfgs: list[RungConfig]):
        super().__init__(cfg, ladder, rung_cfgs)
        a = cfg.agent
        A = ladder[0].n_actions
        self.m = m_per_rung(cfg)
        self.counts = [KnownCounts(r.grid, A, m) for r, m in zip(ladder, self.m, strict=True)]
        #: maps[d][j]: cell of rung j holding each cell of rung d
        self.maps = [[cell_map(rd.grid, rj.grid) for rj in ladder] for rd in ladder]
        self.vmax = float(ladder.top.scene.rewards.goal if a.vmax == "auto" else a.vmax)
        self.plans: list[Plan | None] = [None] * len(ladder)
        self.m_k = 0  # consecutive samples of known pairs in this rung
        self.change = [False] * len(ladder)
        self.V0: tuple[int, np.ndarray] | None = None
        self.value_change: float | None = None
        self.known_events = [0] * len(ladder)

    # --- the model -------------------------------------------------------------------------
    def cell(self, d: int, position: np.ndarray) -> int:
        return int(self.ladder[d].grid.cells_of(np.asarray(position))[0])

    def known_at(self, d: int, s: int, a: int) -> bool:
        """Whether rung ``d`` plans pair ``(s, a)`` from data (known in ``d`` or a higher rung)."""
        return any(self.counts[j].known[self.maps[d][j][s], a] for j in range(d, len(self.ladder)))

    def tabular(self, d: int, *, exploit: bool = False) -> TabularModel:
        """Rung ``d``'s planning model: each pair from the highest rung that knows it.

        A pair no rung knows is optimistic (``vmax``, then the absorbing goal); with ``exploit``
        it is pessimistic instead (a blocked move: the vehicle stays, with the collision reward)
        and no fidelity bonus is added: the exploitation model the evaluation protocol scores."""
        L, grid = len(self.ladder), self.ladder[d].grid
        S, A, W = grid.n_cells, self.ladder[d].n_actions, max(self.m)
        goal = self.ladder[d].goal_cell
        succ = np.full((S, A, W), goal, dtype=np.int64)
        reward = np.full((S, A, W), self.vmax)  # unknown: vmax at once, then the absorbing goal
        if exploit:
            succ[:] = np.arange(S)[:, None, None]
            reward[:] = self.ladder[d].scene.rewards.collision
        prob = np.zeros((S, A, W))
        prob[..., 0] = 1.0
        source = np.full((S, A), -1)
        for j in range(L - 1, -1, -1):
            known = self.counts[j].known[self.maps[d][j]]  # (S, A) in rung d's cells
            sel = (source < 0) & known
            if not sel.any():
                continue
            source[sel] = j
            cells, acts = np.nonzero(sel)
            src = self.maps[d][j][cells]
            mj = self.counts[j].m
            succ[cells, acts, :mj] = transfer_successors(self.counts[j], grid, cells, src, acts)
            bonus = 0.0 if exploit else self.cfg.agent.beta * max(0, d - j)
            reward[cells, acts, :mj] = self.counts[j].reward[src, acts] + bonus
            prob[cells, acts] = 0.0
            prob[cells, acts, :mj] = 1.0 / mj
        terminal = np.zeros(S, dtype=bool)
        terminal[goal] = True
        return TabularModel(succ=succ, prob=prob, reward=reward, terminal=terminal)

    def exploitation(self) -> tuple[np.ndarray, float | None]:
        """The top rung's plan on what is known: each pair from the highest rung that knows it
        (the top rung's own data, else the lower rung's model, without bonus), and a pair no rung
        knows planned as blocked (pessimistic); with its value of the start."""
        a, d = self.cfg.agent, self.top
        plan = value_iteration(
            self.tabular(d, exploit=True), a.gamma, a.vi_tol, priority=self.tie_priority(d)
        )
        return plan.policy.copy(), float(plan.V[self.ladder.top.start_cell])

    def plan(self, d: int, *, fresh: bool = False) -> Plan:
        """The greedy plan of rung ``d`` (rebuilt when knowledge changed since the last one)."""
        if fresh or self.plans[d] is None:
            prev = self.plans[d]
            self.plans[d] = value_iteration(
                self.tabular(d),
                self.cfg.agent.gamma,
                self.cfg.agent.vi_tol,
                V0=None if prev is None else prev.V,
                priority=self.tie_priority(d),
            )
        return self.plans[d]  # type: ignore[return-value]

    def greedy(self, d: int, position: np.ndarray) -> int:
        return int(self.plan(d).policy[self.cell(d, position)])

    def policy(self) -> np.ndarray:
        return self.plan(self.top).policy

    # --- Algorithm 1 -----------------------------------------------------------------------
    def choose(self) -> tuple[int, float]:
        a = self.cfg.agent
        if self.multi_fidelity:
            action = self.greedy(self.d, self.position)
            lower = self.d - 1
            if (
                self.d > 0
                and self.change[self.d]
                and not self.known_at(lower, self.cell(lower, self.position), action)
            ):
                self.switch(lower, "down")
            elif self.d < self.top and self.m_k >= a.m_known:
                self.switch(self.d + 1, "up")
        s = self.cell(self.d, self.position)
        action = int(self.plan(self.d).policy[s])
        return action, 0.0 if self.known_at(self.d, s, action) else 1.0

    def on_switched(self, event: dict[str, Any]) -> None:
        self.m_k = 0
        if event["to"] > event["from"]:
            self.change[self.d] = False

    def learn(self, s: Sample, *, live: bool) -> None:
        d = self.d
        si, sn = self.cell(d, s.state), self.cell(d, s.next_state)
        if self.known_at(d, si, s.action):
            self.m_k += 1
        else:
            self.m_k = 0
        if self.counts[d].add(si, s.action, sn, s.reward):
            self.known_events[d] += 1
            if d > 0 and self._differs_below(d, si, s.action):
                self.change[d] = True
            self.plans = [None] * len(self.ladder)  # every rung's model may use this pair

    def _differs_below(self, d: int, s: int, a: int) -> bool:
        """Whether rung ``d``'s new model of ``(s, a)`` differs from what the rungs below knew."""
        move = self.counts[d].modal_move(s, a)
        for j in range(d - 1, -1, -1):
            sj = self.maps[d][j][s]
            if self.counts[j].known[sj, a]:
                scale = self.ladder[j].grid.cell_size / self.ladder[d].grid.cell_size
                below = np.rint(self.counts[j].modal_move(sj, a) * scale)
                return bool(np.any(below != move))
        return True

    def on_goal(self) -> None:
        """Converged at a goal in the top rung reached by an episode that sampled only pairs
        already known there: the agent exploited, and its model (so its plan) did not change."""
        V_f = self.plan(self.d).V
        if self.V0 is not None and self.V0[0] == self.d:
            scale = float(np.max(np.abs(self.V0[1]))) or 1.0
            self.value_change = float(np.max(np.abs(V_f - self.V0[1]))) / scale
        self.V0 = (self.d, V_f.copy())
        if self.d == self.top and self.m_k >= self.episode_steps:
            self.converged = True

    def summary(self) -> dict[str, Any]:
        top = self.plan(self.top)
        return {
            "value_change": self.value_change,
            "start_value": float(top.V[self.ladder.top.start_cell]),
            "rmax": {
                "m": self.cfg.agent.m,
                "m_per_rung": list(self.m),
                "m_known": self.cfg.agent.m_known,
                "vmax": self.vmax,
                "known_pairs": [c.n_known for c in self.counts],
            },
        }
