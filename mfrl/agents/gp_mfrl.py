"""GP-MFRL (thesis Algorithm 3): a GP dynamics model, value iteration, and a controller that moves
up and down the fidelity ladder by the GP's predictive variance.

Before each action in rung ``d > 0`` the agent returns to rung ``d - 1`` when the GP's variance at
the lower rung's copy of the chosen state-action is at least ``psi``; after at least ``L`` samples
in an epoch it moves up when the variances of the last ``L`` state-actions sum to at most ``Psi``.
The GP takes every sample; every ``n_U`` samples the current rung's posterior is brought up to
date and the policy replanned, warm-started. At each goal the values are compared with those at
the previous goal in the same rung; in the top rung a change of at most ``converge`` (relative to
the largest value) ends learning, at a goal reached in an episode that began at the start.

With ``verified_path`` (off by default, as in the thesis) the top rung's greedy policy prefers,
among actions whose values are within half a step's cost of the best (equally short routes), one
already flown there; and learning ends only when that policy's route from the start, along each
action's most likely successor, has been flown state-action by state-action. Without it, a GP
that generalises "north works" across a wall it never touched can replan at the last goal onto a
shortcut it has never flown, stop, and return a policy that flies into the wall for ever.

With ``explore > 0`` (off by default, as in the thesis): where the mean model's value of the
current state is no better than ``step / (1 - gamma)``, that of wandering for ever without
reaching the goal, the agent takes its next ``history`` actions on ``r + explore * sigma(s, a)``
(the samples' ``info["exploring"]``). One wrong, confident sample (a noisy rung's blocked move
into the goal, say) can otherwise leave the greedy policy looping for ever, since nothing in
Algorithm 3 sends it back there.

Options beyond the thesis (``[agent]``, docs/config.md): ``model = "per-rung"`` keeps one GP per
rung and plans each state-action of rung ``i`` with the highest rung whose variance there is
below ``psi`` (GP-VI-MFRL), adding the fidelity bonus ``beta`` per rung a borrowed lower model lies
below; ``model = "mf-gp"`` is an autoregressive multi-fidelity GP (the rung below supplies the
prior mean of the rung above, a discrepancy GP per rung learns the difference); ``optimism =
kappa`` plans on ``r + kappa * sigma(s, a)``, an upper confidence bound.
"""

from __future__ import annotations

from collections import deque
from typing import Any, ClassVar

import numpy as np

from mfrl.agents.base import Agent
from mfrl.config import Config, RungConfig
from mfrl.dynamics import (
    DiscrepancyModels,
    DiscrepancyRungModel,
    RungModel,
    SelectedRungModel,
    VelocityModel,
)
from mfrl.ladder import Ladder
from mfrl.planning import Plan, TabularModel, value_iteration
from mfrl.runlog import Sample


class GPMFRL(Agent):
    """The GP-MFRL learner on a ladder; see the module docstring."""

    name = "gp-mfrl"
    #: False for the single-rung learner that reuses this one (gp-single): no switching.
    multi_fidelity: ClassVar[bool] = True

    def __init__(self, cfg: Config, ladder: Ladder, rung_cfgs: list[RungConfig]):
        super().__init__(cfg, ladder, rung_cfgs)
        self.speeds = [rc.cell_size / rc.dt for rc in rung_cfgs]
        rungs = list(zip(ladder, self.speeds, strict=True))
        self.mf: DiscrepancyModels | None = None
        if cfg.agent.model == "pooled":  # the thesis: one GP takes every rung's samples
            self.model = self._new_model(cfg.seed)
            self.models = [self.model] * len(ladder)
            self.views: list[RungModel | SelectedRungModel | DiscrepancyRungModel] = [
                RungModel(self.model, r.grid, r.dt, s) for r, s in rungs
            ]
        else:
            self.models = [self._new_model(cfg.seed * 1000 + i) for i in range(len(ladder))]
            self.model = self.models[-1]
        if cfg.agent.model == "per-rung":  # one GP per rung, the model chosen by psi
            self.views = [
                SelectedRungModel(
                    [RungModel(m, r.grid, r.dt, s) for m in self.models], i, cfg.agent.psi
                )
                for i, (r, s) in enumerate(rungs)
            ]
        elif cfg.agent.model == "mf-gp":  # the rung below is the prior mean of the one above
            self.mf = DiscrepancyModels(self.models)
            self.views = [
                DiscrepancyRungModel(self.mf, i, r.grid, r.dt, s) for i, (r, s) in enumerate(rungs)
            ]
        self.plans: list[Plan | None] = [None] * len(ladder)
        self.explore_plans: list[Plan | None] = [None] * len(ladder)
        self.exploring_left = 0  # actions still to take on the exploring plan
        self.exploring_steps = 0
        self.epoch = 0
        self.history: deque[float] = deque(maxlen=cfg.agent.history)
        self.V0: tuple[int, np.ndarray] | None = None
        self.value_change: float | None = None
        self.initial_variance = self.views[-1].variance().copy()
        #: (cell, action) pairs sampled in the top rung
        self.top_sampled = np.zeros_like(self.initial_variance, dtype=bool)

    def _new_model(self, seed: int) -> VelocityModel:
        return VelocityModel(self.cfg.gp, prior_mean=self.cfg.agent.prior_mean, seed=seed)

    # --- planning ----------------------------------------------------------------------------
    def _tabular(self, d: int, optimism: float | None = None) -> TabularModel:
        """Rung ``d``'s MDP from its view, with the optional reward bonuses: optimism
        ``kappa * sigma(s, a)`` and, per rung, ``beta`` per rung a borrowed model lies below."""
        view, rung, a = self.views[d], self.ladder[d], self.cfg.agent
        kappa = a.optimism if optimism is None else optimism
        tab = view.tabular(rung.scene.rewards, rung.goal_cell)
        bonus = np.zeros(tab.succ.shape[:2])
        if kappa > 0:
            bonus += kappa * np.sqrt(view.variance())
        if a.beta > 0 and isinstance(view, SelectedRungModel):
            bonus += a.beta * np.maximum(0, d - view.source())
        if not bonus.any():
            return tab
        return TabularModel(tab.succ, tab.prob, tab.reward + bonus[..., None], tab.terminal)

    def plan(self, d: int, *, fresh: bool = False) -> Plan:
        """The greedy plan of rung ``d``, rebuilt from the current model when stale or ``fresh``."""
        if fresh or self.plans[d] is None:
            view = self.views[d]
            view.sync()
            prev = self.plans[d]
            self.plans[d] = value_iteration(
                self._tabular(d),
                self.cfg.agent.gamma,
                self.cfg.agent.vi_tol,
                V0=None if prev is None else prev.V,
                priority=self.tie_priority(d),
            )
            self.explore_plans[d] = None
        return self.plans[d]  # type: ignore[return-value]

    def greedy(self, d: int, position: np.ndarray) -> int:
        cell = self.ladder[d].grid.cells_of(position)[0]
        return int(self._greedy_policy(d)[cell])

    def _greedy_policy(self, d: int, plan: Plan | None = None) -> np.ndarray:
        """Rung ``d``'s plan's policy; in the top rung with ``verified_path``, among actions within
        half a step's cost of the best, the best one already sampled there."""
        plan = self.plan(d) if plan is None else plan
        if d != self.top or not self.cfg.agent.verified_path:
            return plan.policy
        tol = 0.5 * abs(self.ladder[d].scene.rewards.step)
        flown = self.top_sampled & (plan.V[:, None] - plan.Q <= tol)
        preferred = np.where(flown, plan.Q, -np.inf).argmax(axis=1)
        return np.where(flown.any(axis=1), preferred, plan.policy)

    def out_of_reach(self, d: int, position: np.ndarray) -> bool:
        """The mean model's value at ``position`` is no better than wandering for ever without
        reaching the goal, ``step / (1 - gamma)``, within value iteration's error bound."""
        a = self.cfg.agent
        never = self.ladder[d].scene.rewards.step / (1.0 - a.gamma)
        cell = self.ladder[d].grid.cells_of(position)[0]
        return bool(self.plan(d).V[cell] <= never + a.vi_tol / (1.0 - a.gamma))

    def act(self, d: int, position: np.ndarray) -> int:
        """The greedy action of rung ``d``; for ``history`` actions from where the goal was out
        of reach, the exploring plan's (the sample's ``info["exploring"]`` counts them down)."""
        a = self.cfg.agent
        if self.exploring_left == 0 and a.explore > 0 and self.out_of_reach(d, position):
            self.exploring_left = a.history
        if self.exploring_left == 0:
            return self.greedy(d, position)
        self.plan(d)
        if self.explore_plans[d] is None:
            self.explore_plans[d] = value_iteration(
                self._tabular(d, optimism=a.optimism + a.explore),
                a.gamma,
                a.vi_tol,
                priority=self.tie_priority(d),
            )
        self.note["exploring"] = self.exploring_left
        cell = self.ladder[d].grid.cells_of(position)[0]
        return int(self.explore_plans[d].policy[cell])  # type: ignore[union-attr]

    def policy(self) -> np.ndarray:
        self.plan(self.top, fresh=True)
        return self._greedy_policy(self.top)

    def exploitation(self) -> tuple[np.ndarray, float | None]:
        """The mean model's greedy plan of the top rung (no optimism or fidelity bonus), and its
        value of the start; the cached plans are left alone."""
        a, d, rung = self.cfg.agent, self.top, self.ladder.top
        view = self.views[d]
        view.sync()
        prev = self.plans[d]
        plan = value_iteration(
            view.tabular(rung.scene.rewards, rung.goal_cell),
            a.gamma,
            a.vi_tol,
            V0=None if prev is None else prev.V,
            priority=self.tie_priority(d),
        )
        return self._greedy_policy(d, plan).copy(), float(plan.V[rung.start_cell])

    # --- Algorithm 3 -------------------------------------------------------------------------
    def choose(self) -> tuple[int, float]:
        """Steps 3-12: move down or up the ladder, then the greedy action of the rung."""
        a = self.cfg.agent
        if self.multi_fidelity and self.d > 0:
            action = self.act(self.d, self.position)
            below = self.ladder[self.d - 1]
            lower = self.ladder.rho(self.position, self.d, self.d - 1)
            # The lower rung's goal cell is terminal there: it has nothing to teach about acting.
            at_goal = below.at_goal(lower)
            if not at_goal and self._variance(self.d - 1, lower, action) >= a.psi:
                # As the thesis says: switch down and execute *this* action there, where it is
                # cheaper (the lower rung's own policy might never try it, and the agent would
                # come straight back down here).
                self.switch(self.d - 1, "down")
                cell = self.ladder[self.d].grid.cells_of(self.position)[0]
                return action, float(self.views[self.d].variance()[cell, action])
        if (
            self.multi_fidelity
            and self.d < self.top
            and self.epoch >= a.history
            and len(self.history) == a.history
            and sum(self.history) <= a.Psi
        ):
            self.switch(self.d + 1, "up")
        state = self.position
        action = self.act(self.d, state)
        cell = self.ladder[self.d].grid.cells_of(state)[0]
        return action, float(self.views[self.d].variance()[cell, action])

    def _variance(self, d: int, position: np.ndarray, action: int) -> float:
        """The variance rung ``d``'s planner sees at ``(position, action)``."""
        view = self.views[d]
        if isinstance(view, RungModel):
            return self.model.variance(position, action)
        view.sync()
        return float(view.variance()[self.ladder[d].grid.cells_of(position)[0], action])

    def on_switched(self, event: dict[str, Any]) -> None:
        self.epoch = 0
        self.history.clear()
        self.plans[self.d] = None  # stale: the model learned elsewhere since
        self.exploring_left = 0  # a new rung: its own plan decides
        self.note.pop("exploring", None)

    def learn(self, s: Sample, *, live: bool) -> None:
        """Steps 13-19: add the sample to the GP; every n_U samples, update and replan."""
        rung = self.ladder[self.d]
        if self.mf is not None:
            self.mf.add(self.d, s.state, s.action, s.next_state, rung.dt, self.speeds[self.d])
        else:
            self.models[self.d].add(s.state, s.action, s.next_state, rung.dt, self.speeds[self.d])
        if self.d == self.top:
            self.top_sampled[rung.grid.cells_of(np.asarray(s.state))[0], s.action] = True
        self.epoch += 1
        self.history.append(s.variance)
        left = int(s.info.get("exploring", 0))
        self.exploring_left = max(0, left - 1)
        self.exploring_steps += left > 0
        if not live:
            self.plans[self.d] = None  # replanned lazily once the replay is over
        elif self.epoch % self.cfg.agent.update_every == 0:
            self.plan(self.d, fresh=True)

    def on_goal(self) -> None:
        """Steps 20-25: a new plan at the goal; converged when the top rung's values settle."""
        V_f = self.plan(self.d, fresh=True).V
        if self.V0 is not None and self.V0[0] == self.d:
            change = float(np.max(np.abs(V_f - self.V0[1])))
            scale = float(np.max(np.abs(self.V0[1]))) or 1.0
            self.value_change = change / scale
            settled = change <= self.cfg.agent.converge * scale
            if self.d == self.top and self.from_start and settled:
                self.converged = not self.cfg.agent.verified_path or self.path_is_verified()
        self.V0 = (self.d, V_f.copy())

    def path_is_verified(self) -> bool:
        """The top rung's greedy policy, followed from the start along each action's most likely
        successor, reaches the goal using only state-actions sampled in the top rung."""
        rung, view = self.ladder.top, self.views[self.top]
        policy = self._greedy_policy(self.top)
        tab = view.tabular(rung.scene.rewards, rung.goal_cell)
        cell, seen = rung.start_cell, set()
        while cell != rung.goal_cell and not tab.terminal[cell]:
            a = int(policy[cell])
            if cell in seen or not self.top_sampled[cell, a]:
                return False
            seen.add(cell)
            cell = int(tab.succ[cell, a, int(np.argmax(tab.prob[cell, a]))])
        return cell == rung.goal_cell

    # --- reporting ---------------------------------------------------------------------------
    def variance_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """Top-rung variance of every state-action after initialisation and now."""
        self.views[-1].sync()
        return self.initial_variance, self.views[-1].variance()

    def summary(self) -> dict[str, Any]:
        gp = self.model.gp
        top = self.plan(self.top)
        return {
            "model": self.cfg.agent.model,
            "gp_points_per_rung": [m.n for m in dict.fromkeys(self.models)],
            "value_change": self.value_change,
            "exploring_steps": self.exploring_steps,
            "verified_path": self.cfg.agent.verified_path,
            "start_value": float(top.V[self.ladder.top.start_cell]),
            "gp": {
                "n": gp.n_,
                "length_scales": [float(v) for v in np.atleast_1d(gp.kernel_.length_scales)],
                "signal_var": float(gp.kernel_.signal_var),
                "noise_var": float(gp.noise_var_),
            },
        }
