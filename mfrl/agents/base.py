"""What every learner shares: one sample per step, episodes, switches, the books a run reports.

A learner subclasses :class:`Agent` and supplies :meth:`Agent.choose` (which rung, which action),
:meth:`Agent.learn` (what a sample teaches it) and :meth:`Agent.policy` (its greedy policy on the
top rung's grid). Live samples and samples replayed from a run log go through the same
:meth:`Agent.observe`, so a resumed run continues from exactly the state the log describes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from mfrl.config import Config, RungConfig
from mfrl.ladder import Ladder
from mfrl.runlog import Sample

#: Seed stream of the tie-breaking order (:meth:`Agent.tie_priority`).
TIE_STREAM = 0x71E
#: Seed stream of the learning episodes' start points (:meth:`Agent.start_point`).
START_STREAM = 0x57A7


class Agent(ABC):
    """A learner on a fidelity ladder; rung ``d`` is the one it is sampling now."""

    name: ClassVar[str]

    def __init__(self, cfg: Config, ladder: Ladder, rung_cfgs: list[RungConfig]):
        self.cfg = cfg
        self.ladder = ladder
        self.rung_cfgs = rung_cfgs
        self.d = self.first_rung()
        self.samples_per_rung = [0] * len(ladder)
        self.goals_per_rung = [0] * len(ladder)
        self.switches: list[dict[str, Any]] = []
        self.episodes = 0
        self.episode_steps = 0
        self.converged = False
        #: The current episode began at the start of its rung (not where a switch put it).
        self.from_start = True
        #: What :meth:`choose` wants logged with the sample it chose (the sample's ``info``).
        self.note: dict[str, Any] = {}
        #: Called when the agent is about to enter the top rung (the evaluation protocol measures
        #: what the lower rungs taught there); None: nothing.
        self.entering_top: Callable[[], None] | None = None
        self._starts = np.random.default_rng([cfg.seed, START_STREAM])
        self.ladder[self.d].reset(position=self.start_point())

    # --- what a learner supplies -----------------------------------------------------------
    def first_rung(self) -> int:
        """The rung learning starts in (the bottom; single-rung learners use the top)."""
        return 0

    @abstractmethod
    def choose(self) -> tuple[int, float]:
        """Pick the rung (calling :meth:`switch`) and the action; return it and its variance."""

    @abstractmethod
    def learn(self, sample: Sample, *, live: bool) -> None:
        """Take in one sample of rung ``self.d`` (``live`` False while replaying a log)."""

    @abstractmethod
    def policy(self) -> np.ndarray:
        """The greedy action of every cell of the top rung's grid."""

    def on_goal(self) -> None:  # noqa: B027 - optional hook
        """Called after a sample that reached the goal (convergence tests go here)."""

    def on_switched(self, event: dict[str, Any]) -> None:  # noqa: B027 - optional hook
        """Called after the agent moved to another rung."""

    def summary(self) -> dict[str, Any]:
        """Learner-specific figures for summary.json."""
        return {}

    def exploitation(self) -> tuple[np.ndarray, float | None]:
        """The policy the evaluation protocol scores (what the learner would fly if it stopped
        learning now) and its own value of the top rung's start; cached plans are left as they
        were. By default the greedy policy, with no value."""
        plans = getattr(self, "plans", None)
        saved = list(plans) if isinstance(plans, list) else None
        policy = self.policy().copy()
        if saved is not None:
            self.plans = saved
        return policy, None

    def tie_priority(self, d: int) -> np.ndarray:
        """Rung ``d``'s tie-breaking order (cells x actions): among equally valued actions the
        planner takes the one of highest priority. Drawn once from the run's seed, so a seed
        changes the run even where the rungs' noise never moves the vehicle to another cell."""
        cache = self.__dict__.setdefault("_tie_priority", {})
        if d not in cache:
            rung = self.ladder[d]
            rng = np.random.default_rng([self.cfg.seed, TIE_STREAM, d])
            cache[d] = rng.random((rung.grid.n_cells, rung.n_actions))
        return cache[d]

    def start_point(self) -> np.ndarray | None:
        """Where the next learning episode of rung ``d`` starts: a point drawn uniformly in the
        square of ``start_jitter`` cells centred on the start cell's centre, one draw per
        episode from the run's seed (a replayed log draws the same ones). None (the centre) at
        ``start_jitter = 0`` and on a rung that cannot be placed (a real vehicle)."""
        jitter = self.cfg.start_jitter
        if jitter == 0:
            return None
        u = self._starts.uniform(-0.5, 0.5, 2)
        rung = self.ladder[self.d]
        if not rung.can_teleport:
            return None
        grid = rung.grid
        return grid.centre(grid.cell_of(rung.scene.start)) + jitter * grid.cell_size * u

    # --- shared ----------------------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        return sum(self.samples_per_rung)

    @property
    def top(self) -> int:
        return len(self.ladder) - 1

    @property
    def position(self) -> np.ndarray:
        return self.ladder[self.d].position

    def switch(self, to: int, reason: str) -> None:
        """Move to rung ``to``, carrying the state across with rho."""
        if to == self.top and self.entering_top is not None:
            self.entering_top()
        event = {"sample": self.n_samples, "from": self.d, "to": to, "reason": reason}
        self.switches.append(event)
        rung = self.ladder[to]
        rung.reset(position=self.ladder.rho(self.position, self.d, to))
        self.from_start = False
        self.d = to
        if rung.at_goal(rung.position):
            # rho landed in the goal cell (a coarser grid's goal cell is larger): the episode is
            # over without a goal reached by acting; start the next one.
            self._end_episode()
        self.on_switched(event)

    def _end_episode(self) -> None:
        self.episodes += 1
        self.episode_steps = 0
        self.from_start = True
        self.ladder[self.d].reset(position=self.start_point())

    def step(self) -> Sample:
        """One learning sample: choose, act, observe. Returns the sample to log."""
        action, variance = self.choose()
        rung = self.ladder[self.d]
        tr = rung.step(action)
        sample = Sample(
            i=self.n_samples,
            rung=rung.name,
            rung_index=self.d,
            state=[float(v) for v in tr.state],
            action=int(action),
            next_state=[float(v) for v in tr.next_state],
            reward=float(tr.reward),
            done=bool(tr.done),
            variance=float(variance),
            info={**_jsonable(tr.info), **self.note},
        )
        self.note = {}
        self.observe(sample, live=True)
        return sample

    def observe(self, s: Sample, *, live: bool) -> None:
        """Book a sample (live, or replayed from a log), learn from it, end episodes."""
        if s.rung_index != self.d:  # replaying a log: follow the logged rung
            self.switch(s.rung_index, "up" if s.rung_index > self.d else "down")
        rung = self.ladder[self.d]
        self.samples_per_rung[self.d] += 1
        self.episode_steps += 1
        self.learn(s, live=live)
        # The rung's own goal test (a crash is done too, and a replayed sample has no rung
        # behind it): the episode ends in the goal cell whatever the sample says.
        reached = rung.at_goal(s.next_state)
        if reached:
            self.goals_per_rung[self.d] += 1
            self.on_goal()
        if s.done or reached or self.episode_steps >= self.cfg.max_episode_steps:
            self._end_episode()
        elif not live:
            rung.reset(position=np.asarray(s.next_state))

    def done(self) -> bool:
        return self.converged or self.n_samples >= self.cfg.max_samples


def _jsonable(info: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in info.items():
        if isinstance(v, np.ndarray):
            out[k] = [float(x) for x in v.ravel()]
        elif isinstance(v, np.generic):
            out[k] = v.item()
        else:
            out[k] = v
    return out
