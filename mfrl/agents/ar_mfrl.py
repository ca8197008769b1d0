"""AR-MFRL: multi-fidelity learning that trusts a lower rung until the rung above contradicts it.

The model of rung ``i`` is an autoregressive multi-fidelity GP (Kennedy & O'Hagan): ``rho`` times
the rung below plus a discrepancy GP, ``rho`` and the discrepancy's kernel fitted by the marginal
likelihood (:mod:`mfrl.dynamics_ar`), refitted also after a surprising sample (from the current
hyperparameters, once the rung has grown by an eighth since its last fit). Its discrepancy
starts with a small prior variance (``trust_var``): where nothing contradicts the rung below, what
it learned counts as known here too. A sample of rung ``i`` *contradicts* the rung below when its
velocity differs from the rung below's prediction by more than ``contradiction`` (in moves) and
three predictive standard deviations; around each contradicted cell (Chebyshev radius
``distrust_radius``, every action) rung ``i`` stops trusting the rung below and uses a GP of its
own samples alone, whose variance there is its prior's (high) wherever it has not flown. So the
predictive variance rises exactly where a sample contradicted the lower rungs, and the contradicted
pair itself is predicted by what this rung saw, not an average with the rung below (the pooled GP's
trap: many "free" samples beside a few "blocked" ones keep the variance low and the agent trying
the same closed door).

Exploration is optimism in the face of uncertainty, with the known-ness test of R-max: a pair is
*known* in a rung when it has been sampled there ``known_samples`` times (R-max's ``m``), or
where the rung trusts the rung below, is known below and its predictive variance is under
``known_var``; an unknown pair is planned as the move it commands succeeding (the best outcome a
move can have). A GP's generalisation alone never makes a pair known: a one-cell gap between two
walls looks blocked to a GP whose length scale is a cell, and only a sample there says otherwise.
Guarantee, such as it is: each rung takes at most ``known_samples`` optimistic samples per pair
and then plans it with what it saw: at most ``known_samples x cells x actions`` exploring samples
per rung before every route it plans is known (R-max's
explore-or-exploit argument, for near-deterministic moves). Where the rung below is *optimistic*
(it shows openings the rung above lacks: "shortcuts") the top rung's plan stays optimistic and the
argument holds. Where it is pessimistic (walls only below) and nothing near contradicted it, the
top rung trusts the wall and never tries it: the learner can settle on a longer route. No bound
covers that case.

Switching: in rung ``d > 0`` the agent steps down when the chosen pair is unknown in ``d``, is
trusted there, and is unknown in ``d - 1`` too (the rung below can teach it cheaply; the action is
then taken there). In rung ``d < top`` it steps up once rung ``d``'s greedy route from where it is
to the goal uses known pairs only, or once rung ``d``'s optimistic plan sees no way to the goal
from where it is (on a noisy lower rung, a long route between walls can be worth less than
wandering: that rung has nothing more to teach there), or once an episode there takes one pair
more than ``repeat_limit`` times since its last sample of a pair not yet known (a loop: a noisy
rung's plan can circle over known pairs, waiting for a rare slip of its noise that the few
samples of a known pair over-estimate; that rung has nothing more to teach there either, and the
rung above decides). Learning ends at any top-rung goal once the greedy route from the start has
been flown, pair by pair, in the top rung. It also ends, with ``converged = false`` and
``stop_reason``, when an episode in the top rung loops so (a loop its model does not explain:
exploring a long dead end and coming back crosses the same cells, but learns on the way) or no
top-rung goal came in ``stall`` samples.

Over 400 lines on purpose: one learner's model views, trust bookkeeping, empirical planner and
switching rules share its per-rung state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mfrl.agents.base import Agent
from mfrl.agents.tabular import cell_map
from mfrl.config import Config, RungConfig
from mfrl.core import MOVES
from mfrl.dynamics import RungModel, VelocityModel
from mfrl.dynamics_ar import ARRungModel, ARVelocityModels
from mfrl.ladder import Ladder
from mfrl.planning import Plan, TabularModel, value_iteration
from mfrl.runlog import Sample

#: A sample this many predictive std from its rung's model refits that rung's hyperparameters.
Z_SURPRISE = 4.0
#: A surprise refit starts from the current hyperparameters only (random restarts are the
#: scheduled refits'): one sample moves the likelihood's optimum locally, if at all.
SURPRISE_RESTARTS = 0
#: A surprise refits a rung only once it holds this fraction more samples than at its last fit:
#: on the noisy bottom rung a slipped or blocked move surprises the fit again and again (the
#: noise's tail, which no Gaussian noise variance explains), and the fit one sample later is the
#: same. So surprise refits grow with log n, not n.
SURPRISE_GROWTH = 0.125
#: A contradicting sample differs from the rung below's prediction by this many std too.
Z_CONTRADICTION = 3.0
#: Cell offsets a move is counted by (dx, dy in -2..2), and each action's commanded offset.
OFFSETS = np.array([(dx, dy) for dx in range(-2, 3) for dy in range(-2, 3)])
STAY = int(np.flatnonzero((OFFSETS == 0).all(axis=1))[0])
COMMANDED = np.array([int(np.flatnonzero((m == OFFSETS).all(axis=1))[0]) for m in MOVES])
#: ``known_samples = "auto"`` on a rung whose position noise is at least a quarter of a cell.
NOISY_SAMPLES = 3
#: Default ``stall``: this many top-rung samples per top-rung cell without a goal (at least 200).
STALL_PER_CELL = 4


class ARMFRL(Agent):
    """AR-MFRL; see the module docstring."""

    name = "ar-mfrl"

    def __init__(self, cfg: Config, ladder: Ladder, rung_cfgs: list[RungConfig]):
        super().__init__(cfg, ladder, rung_cfgs)
        a = cfg.agent
        self.speeds = [rc.cell_size / rc.dt for rc in rung_cfgs]
        n = len(ladder)
        self.mf = ARVelocityModels(
            cfg.gp,
            n,
            prior_mean=a.prior_mean,
            seed=cfg.seed * 1000,
            delta_signal_var=a.trust_var,
            surprise=Z_SURPRISE,
            surprise_restarts=SURPRISE_RESTARTS,
            surprise_growth=SURPRISE_GROWTH,
        )
        #: per rung i >= 1: a GP of rung i's own samples (used where rung i distrusts below)
        self.own = [None] + [
            VelocityModel(cfg.gp, prior_mean=a.prior_mean, seed=cfg.seed * 1000 + 500 + i)
            for i in range(1, n)
        ]
        self.ar_views = [
            ARRungModel(self.mf, i, r.grid, r.dt, s)
            for i, (r, s) in enumerate(zip(ladder, self.speeds, strict=True))
        ]
        self.own_views = [None] + [
            RungModel(m, r.grid, r.dt, s)
            for m, r, s in zip(self.own[1:], list(ladder)[1:], self.speeds[1:], strict=True)
        ]
        A = ladder[0].n_actions
        #: trusted[i]: (S, A) pairs where rung i takes the rung below's knowledge
        self.trusted = [np.ones((r.grid.n_cells, A), dtype=bool) for r in ladder]
        self.contradictions = [0] * n
        #: pairs whose trust was revoked because even the optimistic plan saw no way to the goal
        self.revoked = [0] * n
        #: samples of each pair, per rung
        self.counts = [np.zeros((r.grid.n_cells, A), dtype=np.int64) for r in ladder]
        self.top_count = self.counts[-1]
        #: per rung: how often each pair moved by each cell offset (:data:`OFFSETS`)
        self.hits = [np.zeros((r.grid.n_cells, A, len(OFFSETS)), dtype=np.int64) for r in ladder]
        #: below[d]: the cell of rung d - 1 holding each cell of rung d
        self.below = [None] + [cell_map(ladder[d].grid, ladder[d - 1].grid) for d in range(1, n)]
        self._known_cache: list[np.ndarray | None] = [None] * n
        #: samples of a pair in a rung before it can be known there
        self.known_samples = [
            a.known_samples
            if a.known_samples != "auto"
            else (NOISY_SAMPLES if rc.noise >= 0.25 * rc.cell_size else 1)
            for rc in rung_cfgs
        ]
        self.plans: list[Plan | None] = [None] * n
        #: per rung: (variance, velocity, noise) and the optimistic MDP, until rung <= d learns
        self._model_cache: list[tuple[np.ndarray, np.ndarray, float] | None] = [None] * n
        self._tab_cache: list[TabularModel | None] = [None] * n
        self.stopped = False
        self._replan: set[int] = set()
        self.episode_pairs: dict[tuple[int, int], int] = {}
        #: a rung below the top looped (see the module docstring): step up at the next choice
        self._looped = False
        self.top_since_goal = 0
        top_cells = ladder.top.grid.n_cells
        self.stall = a.stall or max(200, STALL_PER_CELL * top_cells)
        self.stop_reason: str | None = None

    # --- the model seen by each rung ----------------------------------------------------------
    def _arrays(self, d: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Rung ``d``'s latent variance (S, A), mean velocity (S, A, 2) in m/s, noise variance."""
        cached = self._model_cache[d]
        if cached is None:
            cached = self._model_cache[d] = self._compute_arrays(d)
        return cached

    def _compute_arrays(self, d: int) -> tuple[np.ndarray, np.ndarray, float]:
        ar = self.ar_views[d]
        ar.sync()
        var, vel = ar.variance(), ar.velocity()
        noise = self.mf.noise_var(d)
        own = self.own_views[d]
        if own is not None and not self.trusted[d].all():
            own.sync()
            t = self.trusted[d]
            var = np.where(t, var, own.variance())
            vel = np.where(t[..., None], vel, own.velocity())
            noise = own.model.gp.noise_var_
        return var, vel, float(noise)

    def variance(self, d: int) -> np.ndarray:
        return self._arrays(d)[0]

    def known(self, d: int) -> np.ndarray:
        """Rung ``d``'s known pairs (S, A): sampled ``known_samples`` times in ``d`` (R-max's
        count; the GP's variance at the cell's centre is not asked of a sampled pair: a jittered
        start's samples lie off the centre, where the variance can stay above ``known_var``
        however often the pair is tried), or trusted, known below and with the model's variance
        under ``known_var``."""
        if self._known_cache[d] is None:
            kv = self.cfg.agent.known_var
            own = self.own_views[d]
            sampled = self.counts[d] >= self.known_samples[d]
            if own is None:
                self._known_cache[d] = sampled
            else:
                below = self.trusted[d] & self.known(d - 1)[self.below[d]]
                self._known_cache[d] = sampled | (below & (self.variance(d) < kv))
        return self._known_cache[d]  # type: ignore[return-value]

    def observed(self, d: int) -> np.ndarray:
        """How often each pair moved by each cell offset (S, A, K), K = :data:`OFFSETS`: rung
        ``d``'s own samples where it has some, else (where ``d`` trusts the rung below) the rung
        below's most frequent offset."""
        h = self.hits[d]
        if d > 0:
            # What the rung below says is where a move goes, not how noisy it is there (its noise
            # is its own: planning the top rung with the bottom's 0.3 m noise favours detours).
            lower = self.observed(d - 1)[self.below[d]]
            mode = np.zeros_like(lower)
            np.put_along_axis(mode, lower.argmax(axis=-1)[..., None], 1, axis=-1)
            mode[lower.sum(axis=-1) == 0] = 0
            take = (self.counts[d] == 0) & self.trusted[d]
            h = np.where(take[..., None], mode, h)
        return h

    def _tabular(self, d: int, *, optimistic: bool) -> TabularModel:
        """Rung ``d``'s MDP. A known pair moves by the cell offsets its samples moved by, in
        proportion (R-max's empirical model; a GP's mean smooths a one-cell gap between walls
        shut); an unknown pair by its commanded move when ``optimistic``, else pessimistically
        as a blocked move (the vehicle stays, with the collision reward)."""
        rung = self.ladder[d]
        grid = rung.grid
        hits = self.observed(d).astype(float)
        total = hits.sum(axis=-1)
        unknown = np.zeros_like(hits)
        if optimistic:
            unknown[:, np.arange(hits.shape[1]), COMMANDED] = 1.0
        else:
            unknown[..., STAY] = 1.0
        use = self.known(d) & (total > 0)
        prob = np.where(use[..., None], hits / np.maximum(total, 1)[..., None], unknown)
        S, A, K = prob.shape
        nx, ny = grid.shape
        ix, iy = np.unravel_index(np.arange(S), grid.shape)
        tx = ix[:, None] + OFFSETS[None, :, 0]
        ty = iy[:, None] + OFFSETS[None, :, 1]
        inside = (tx >= 0) & (tx < nx) & (ty >= 0) & (ty < ny)
        succ = np.where(inside, np.clip(tx, 0, nx - 1) * ny + np.clip(ty, 0, ny - 1), -1)
        succ = np.where(inside, succ, np.arange(S)[:, None])  # off the grid: stay
        succ = np.broadcast_to(succ[:, None, :], (S, A, K))
        rewards = rung.scene.rewards
        here = np.arange(S)[:, None, None]
        reward = np.full((S, A, K), rewards.step)
        reward[succ == here] = rewards.collision
        reward[succ == rung.goal_cell] = rewards.goal
        terminal = np.zeros(S, dtype=bool)
        terminal[rung.goal_cell] = True
        return TabularModel(
            succ=np.ascontiguousarray(succ), prob=prob, reward=reward, terminal=terminal
        )

    def optimistic(self, d: int) -> TabularModel:
        if self._tab_cache[d] is None:
            self._tab_cache[d] = self._tabular(d, optimistic=True)
        return self._tab_cache[d]  # type: ignore[return-value]

    def _stale(self, d: int) -> None:
        """Rung ``d`` learned: its model and every rung's above it change."""
        for j in range(d, len(self.ladder)):
            self._model_cache[j] = None
            self._tab_cache[j] = None
            self._known_cache[j] = None
        self._replan = set(range(d, len(self.ladder)))

    def plan(self, d: int, *, fresh: bool = False) -> Plan:
        if fresh or self.plans[d] is None or d in self._replan:
            prev = self.plans[d]
            a = self.cfg.agent
            self._replan.discard(d)
            self.plans[d] = value_iteration(
                self.optimistic(d),
                a.gamma,
                a.vi_tol,
                V0=None if prev is None else prev.V,
                priority=self.tie_priority(d),
            )
        return self.plans[d]  # type: ignore[return-value]

    def _cell(self, d: int, position: np.ndarray) -> int:
        return int(self.ladder[d].grid.cells_of(position)[0])

    def route(self, d: int, cell: int) -> list[tuple[int, int]] | None:
        """Rung ``d``'s greedy route from ``cell`` along each action's most likely successor, as
        (cell, action) pairs; None if it never reaches the goal."""
        rung = self.ladder[d]
        plan = self.plan(d)
        tab = self.optimistic(d)
        pairs, seen = [], set()
        while cell != rung.goal_cell:
            if cell in seen or tab.terminal[cell]:
                return None
            seen.add(cell)
            act = int(plan.policy[cell])
            pairs.append((cell, act))
            cell = int(tab.succ[cell, act, int(np.argmax(tab.prob[cell, act]))])
        return pairs

    # --- acting --------------------------------------------------------------------------------
    def choose(self) -> tuple[int, float]:
        d = self.d
        if d < self.top:
            known = self.known(d)
            pairs = self.route(d, self._cell(d, self.position))
            here = self._cell(d, self.position)
            looped, self._looped = self._looped, False
            if (
                looped
                or (pairs is not None and all(known[c, u] for c, u in pairs))
                or self._hopeless(d, here)
            ):
                # the route is known here, or this rung sees no way on (its own noise and
                # collisions make every route worse than wandering), or it loops over known
                # pairs: it has nothing to teach
                self.switch(d + 1, "up")
                d = self.d
        cell = self._cell(d, self.position)
        if d > 0 and self._hopeless(d, cell):
            self._revoke_blocked_trust(d)
        action = int(self.plan(d).policy[cell])
        var = self.variance(d)
        if d > 0 and not self.known(d)[cell, action] and self.trusted[d][cell, action]:
            below = self.ladder.rho(self.position, d, d - 1)
            low_cell = self._cell(d - 1, below)
            if not self.ladder[d - 1].at_goal(below) and not self.known(d - 1)[low_cell, action]:
                self.switch(d - 1, "down")
                return action, float(self.variance(self.d)[low_cell, action])
        return action, float(var[cell, action])

    def learn(self, s: Sample, *, live: bool) -> None:
        d, rung = self.d, self.ladder[self.d]
        state, nxt = np.asarray(s.state, float), np.asarray(s.next_state, float)
        if d > 0:
            self._check_contradiction(d, state, s.action, nxt)
        self.mf.add(d, state, s.action, nxt, rung.dt, self.speeds[d])
        own = self.own[d]
        if own is not None:
            own.add(state, s.action, nxt, rung.dt, self.speeds[d])
        cell = self._cell(d, state)
        if self.counts[d][cell, s.action] < self.known_samples[d]:
            self.episode_pairs.clear()  # the model learned: earlier repeats were not a loop
        self.counts[d][cell, s.action] += 1
        self.hits[d][cell, s.action, _offset(rung.grid, state, nxt)] += 1
        key = (cell, int(s.action))
        self.episode_pairs[key] = self.episode_pairs.get(key, 0) + 1
        if self.episode_pairs[key] > self.cfg.agent.repeat_limit and d < self.top:
            self._looped = True  # the next choice steps up
            self.episode_pairs.clear()
        elif self.episode_pairs[key] > self.cfg.agent.repeat_limit:
            self._stop(
                f"loop: rung {d} cell {cell} action {s.action} taken "
                f"{self.episode_pairs[key]} times in one episode"
            )
        if d == self.top:
            self.top_since_goal += 1
            if self.top_since_goal >= self.stall:
                self._stop(f"stalled: no top-rung goal in {self.top_since_goal} samples")
        self._stale(d)

    def _check_contradiction(self, d: int, state, action: int, nxt) -> None:
        """Mark the neighbourhood of ``state`` distrusted in rung ``d`` if this sample
        contradicts the rung below's prediction."""
        a = self.cfg.agent
        v = (nxt - state) / (self.ladder[d].dt * self.speeds[d])
        seen = self.observed(d - 1)[self.below[d][self._cell(d, state)], action]
        if seen.sum() > 0:  # the rung below flew it: did it mostly move by this offset?
            k = _offset(self.ladder[d].grid, state, nxt)
            if seen[k] >= 0.5 * seen.sum():
                return
        else:  # compare with the rung below's GP
            predicted = self.mf.velocity(d - 1, state, action)
            sd = np.sqrt(self.mf.variance(d - 1, state, action) + self.mf.noise_var(d - 1))
            gap = float(np.max(np.abs(v - predicted)))
            if gap <= a.contradiction or gap <= Z_CONTRADICTION * sd:
                return
        self.contradictions[d] += 1
        grid = self.ladder[d].grid
        cx, cy = np.unravel_index(self._cell(d, state), grid.shape)
        r = a.distrust_radius
        ix, iy = np.unravel_index(np.arange(grid.n_cells), grid.shape)
        near = (np.abs(ix - cx) <= r) & (np.abs(iy - cy) <= r)
        self.trusted[d][near] = False
        self._stale(d)

    def _hopeless(self, d: int, cell: int) -> bool:
        """Even the optimistic plan of rung ``d`` sees no way from ``cell`` to the goal (its value
        is that of wandering for ever). Every scene's goal is reachable on every level, so a pair
        the model holds blocked is free."""
        a = self.cfg.agent
        never = self.ladder[d].scene.rewards.step / (1.0 - a.gamma)
        return bool(self.plan(d).V[cell] <= never + a.vi_tol / (1.0 - a.gamma))

    def _revoke_blocked_trust(self, d: int) -> None:
        """Stop trusting the rung below wherever it says a move is blocked and rung ``d`` has not
        tried it: those pairs are unknown again, so planned optimistically, so tried here."""
        lower = self.observed(d - 1)[self.below[d]]
        blocked = (lower.argmax(axis=-1) == STAY) & (lower.sum(axis=-1) > 0)
        revoke = blocked & (self.counts[d] == 0) & self.trusted[d]
        if not revoke.any():
            return
        self.trusted[d][revoke] = False
        self.revoked[d] += int(revoke.sum())
        self._stale(d)

    def _stop(self, reason: str) -> None:
        self.stop_reason = reason
        self.stopped = True

    def done(self) -> bool:
        return super().done() or self.stopped

    def on_goal(self) -> None:
        if self.d != self.top:
            return
        self.top_since_goal = 0
        # Any top-rung goal will do (an episode that began where a step up put the agent too):
        # what is checked is the route from the start, pair by pair.
        pairs = self.route(self.top, self.ladder.top.start_cell)
        if pairs is not None and all(self.top_count[c, u] > 0 for c, u in pairs):
            self.converged = True
            self.stop_reason = "converged: the greedy route from the start was flown"

    def _end_episode(self) -> None:
        super()._end_episode()
        self.episode_pairs = {}
        self._looped = False

    def on_switched(self, event: dict[str, Any]) -> None:
        self.episode_pairs = {}
        self._looped = False

    # --- what it would fly, and reporting -------------------------------------------------------
    def policy(self) -> np.ndarray:
        return self.plan(self.top, fresh=True).policy

    def exploitation(self) -> tuple[np.ndarray, float | None]:
        """The top rung planned on what is known, without the optimism: known pairs as their samples
        moved, unknown ones pessimistically (blocked); cached plans are left alone."""
        a, rung = self.cfg.agent, self.ladder.top
        plan = value_iteration(
            self._tabular(self.top, optimistic=False),
            a.gamma,
            a.vi_tol,
            priority=self.tie_priority(self.top),
        )
        return plan.policy.copy(), float(plan.V[rung.start_cell])

    def variance_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """Top-rung variance of every state-action at the start (the prior) and now."""
        prior = np.full_like(self.variance(self.top), self.cfg.gp.signal_var)
        return prior, self.variance(self.top)

    def summary(self) -> dict[str, Any]:
        top = self.plan(self.top)
        return {
            "model": "autoregressive GP (learned rho) with local distrust",
            "stop_reason": self.stop_reason or "budget: max_samples reached",
            "contradictions_per_rung": list(self.contradictions),
            "distrusted_pairs_per_rung": [int((~t).sum()) for t in self.trusted],
            "revoked_pairs_per_rung": list(self.revoked),
            "gp_points_per_rung": [self.mf.n(i) for i in range(len(self.ladder))],
            "rho_per_rung": [None] + [self.mf.rho(i) for i in range(1, len(self.ladder))],
            "gp": self.mf.summary(),
            "start_value": float(top.V[self.ladder.top.start_cell]),
        }


def _offset(grid, state: np.ndarray, nxt: np.ndarray) -> int:
    """Index in :data:`OFFSETS` of the cell offset from ``state`` to ``nxt`` (clipped to 2)."""
    a, b = grid.cells_of(np.vstack([state, nxt]))
    ax, ay = np.unravel_index(int(a), grid.shape)
    bx, by = np.unravel_index(int(b), grid.shape)
    dx, dy = int(np.clip(bx - ax, -2, 2)), int(np.clip(by - ay, -2, 2))
    return int((dx + 2) * 5 + (dy + 2))
