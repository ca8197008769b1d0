"""The learning curve: the learner's policy rolled out in its own instance of the top rung at the
counts of top-rung samples a :class:`~mfrl.evaluation.schedule.Schedule` names.

Roll-outs are never learning samples and the learner's cached plans are put back afterwards, so
a curve does not change what it learns. Points are appended to ``curve.jsonl``; a resumed run
continues after its last point. With ``eval.curve = "protocol"`` (docs/config.md) the points use
the protocol's schedule, ``eval.protocol_episodes`` roll-outs from evaluation seeds drawn for the
run, the step limit of the final evaluation, and the learner's exploitation policy; each point
also records the learner's own value of the start, ``start_value``.

Every point of a run flies the same roll-out seeds in the same rung, so a point whose policy is
the one an earlier point scored has the earlier point's result: it is reused, not flown again
(the learner's value of the start is still its own). Learners keep one policy for long stretches,
and most of a protocol's points then cost nothing.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from mfrl.config import Config
from mfrl.evaluation.rollouts import EvalResult, episode_seeds, rollout
from mfrl.evaluation.schedule import Schedule
from mfrl.ladder import VEHICLE_RUNGS, make_rung, simulated_below
from mfrl.rungs.base import Rung
from mfrl.runlog import writes_to
from mfrl.world.scene import Scene

#: A learning-curve point counts as a success at this evaluation success rate.
SUCCESS_RATE = 0.95
#: Seed streams of :func:`~mfrl.evaluation.rollouts.episode_seeds`.
FINAL_STREAM, CURVE_STREAM = 0, 1
#: Distinct policies whose roll-out results a curve keeps for reuse.
MAX_SCORED = 256


class Learner(Protocol):
    """What evaluation needs of a learner (:class:`mfrl.agents.Agent` has it)."""

    samples_per_rung: list[int]
    d: int
    entering_top: Callable[[], None] | None

    @property
    def top(self) -> int: ...

    @property
    def n_samples(self) -> int: ...

    def policy(self) -> np.ndarray: ...

    def exploitation(self) -> tuple[np.ndarray, float | None]: ...


def is_protocol(cfg: Config) -> bool:
    return cfg.eval.curve == "protocol"


def curve_on(cfg: Config) -> bool:
    """Whether the run records a learning curve."""
    return is_protocol(cfg) or cfg.eval.curve_every > 0


def schedule_of(cfg: Config) -> Schedule:
    e = cfg.eval
    if is_protocol(cfg):
        return Schedule("protocol", dense=e.curve_dense, per_decade=e.curve_per_decade)
    return Schedule("every", every=e.curve_every)


def step_limit(cfg: Config) -> int:
    """The step limit of a curve roll-out (and, under the protocol, of the final evaluation)."""
    return cfg.eval.curve_max_steps or cfg.max_episode_steps


def final_limit(cfg: Config) -> int:
    """The step limit of the final evaluation: the protocol's, else ``max_episode_steps``."""
    return step_limit(cfg) if is_protocol(cfg) else cfg.max_episode_steps


def final_seeds(cfg: Config) -> list[int] | None:
    """The final evaluation's roll-out seeds: drawn for the run under the protocol; else None
    (``eval.seed + k``, the same for every run)."""
    if not is_protocol(cfg):
        return None
    return episode_seeds(cfg.eval.seed, cfg.seed, cfg.eval.episodes, FINAL_STREAM)


def evaluated_policy(cfg: Config, agent: Learner) -> tuple[np.ndarray, float | None]:
    """The policy a curve point or the final evaluation scores and the learner's V(start):
    the exploitation policy under the protocol, else the greedy policy (plans put back)."""
    if is_protocol(cfg):
        return agent.exploitation()
    return greedy_policy(agent), None


class Curve:
    """The learning curve of one run (see the module docstring)."""

    def __init__(self, cfg: Config, scene: Scene, path: Path):
        self.cfg = cfg
        self.path = path
        self.schedule = schedule_of(cfg)
        self.protocol = is_protocol(cfg)
        self.every = cfg.eval.curve_every
        self.points = read_curve(path)
        if any(p.get("final") for p in self.points) or _torn(path):  # evaluated again; killed
            self.points = [p for p in self.points if not p.get("final")]
            with writes_to(path):
                path.write_text("".join(json.dumps(p) + "\n" for p in self.points))
        if self.points:
            self.next = self.schedule.next_after(self.points[-1]["top_samples"])
        else:
            self.next = self.schedule.first()
        #: the protocol's second point at 0: once the learner is in the top rung
        self.zero_at_top = any(p.get("at_top") or p["top_samples"] > 0 for p in self.points)
        self.seconds = 0.0  # spent evaluating (not learning)
        top = len(cfg.ladder) - 1
        if self.protocol:
            self.episodes = cfg.eval.protocol_episodes
            self.seeds: list[int] | None = episode_seeds(
                cfg.eval.seed, cfg.seed, self.episodes, CURVE_STREAM
            )
            self.seed = self.seeds[0]
        else:
            self.episodes = cfg.eval.curve_episodes
            self.seeds = None
            self.seed = cfg.eval.seed + 1
        where = top  # a vehicle on top flies curve points only with eval.curve_on_vehicle
        if cfg.ladder[top] in VEHICLE_RUNGS and not cfg.eval.curve_on_vehicle:
            sim = simulated_below(cfg.ladder)
            where = top if sim is None else sim
        self.rung_name = cfg.ladder[where]
        self.rung: Rung | None = make_rung(
            cfg.ladder[where], scene, cfg.rungs[where], self.seed, where
        )
        self.policy_grid = scene.occupancy(cfg.rungs[top].cell_size, 0)  # the top rung's cells
        #: roll-out results by the policy they scored (the seeds and rung never change in a run)
        self.scored: dict[bytes, EvalResult] = {}
        self.reused = 0  # points whose roll-outs were those of an earlier point's policy

    def maybe_record(self, agent: Learner) -> None:
        """Measure a point if the schedule says so (after a learning sample). Under the protocol
        it also arranges the second point at 0 top-rung samples, as the learner enters the top
        rung for the first time."""
        n = agent.samples_per_rung[agent.top]
        if self.protocol and not self.zero_at_top and n == 0:
            agent.entering_top = lambda: self._entering_top(agent)
        if n >= self.next:
            self.next = self.schedule.next_after(n)
            self._record(agent, at_top=agent.d == agent.top)

    def _entering_top(self, agent: Learner) -> None:
        agent.entering_top = None
        if not self.zero_at_top and agent.samples_per_rung[agent.top] == 0:
            self.zero_at_top = True
            self._record(agent, at_top=True)

    def _record(self, agent: Learner, *, at_top: bool) -> None:
        assert self.rung is not None
        t0 = time.perf_counter()
        policy, value = evaluated_policy(self.cfg, agent)
        key = np.ascontiguousarray(policy, dtype=np.int64).tobytes()
        result = self.scored.get(key)
        if result is None:
            result = rollout(
                self.rung,
                policy,
                self.episodes,
                step_limit(self.cfg),
                self.cfg.agent.gamma,
                self.seed,
                self.seeds,
                policy_grid=self.policy_grid,
            )
            if len(self.scored) >= MAX_SCORED:
                self.scored.pop(next(iter(self.scored)))
            self.scored[key] = result
        else:
            self.reused += 1
        point = {**_point(agent, result.to_dict()), "rung": self.rung_name}
        if self.protocol:
            point.update(start_value=value, at_top=at_top)
        self._write(point)
        self.seconds += time.perf_counter() - t0

    def _write(self, point: dict[str, Any]) -> None:
        self.points.append(point)
        with writes_to(self.path), open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(point) + "\n")

    def finish(
        self, agent: Learner, evaluation: dict[str, Any], start_value: float | None = None
    ) -> dict[str, Any]:
        """Add the final evaluation as the last point; the figures summary.json reports."""
        point = {**_point(agent, evaluation), "rung": evaluation.get("rung"), "final": True}
        if self.protocol:
            point.update(start_value=start_value, at_top=agent.d == agent.top)
        self._write(point)
        hit = next((p for p in self.points if p["success_rate"] >= SUCCESS_RATE), None)
        return {
            "every": self.every,
            "schedule": self.schedule.kind,
            "eval_s": round(self.seconds, 3),
            "reused_points": self.reused,
            "episodes": self.episodes,
            "max_steps": step_limit(self.cfg),
            "points": len(self.points),
            "success_rate_threshold": SUCCESS_RATE,
            "top_samples_to_success": None if hit is None else hit["top_samples"],
            "total_samples_to_success": None if hit is None else hit["total_samples"],
        }

    def close(self) -> None:
        """Release the evaluation rung (idempotent)."""
        if self.rung is not None:
            self.rung.close()
            self.rung = None


def read_curve(path: Path) -> list[dict[str, Any]]:
    """The points of ``curve.jsonl`` (a torn last line, from a killed run, is skipped)."""
    lines = path.read_text().splitlines(keepends=True) if path.exists() else []
    if lines and _torn(path):
        lines = lines[:-1]
    return [json.loads(x) for x in lines if x.strip()]


def _torn(path: Path) -> bool:
    """Whether the last line of ``path`` was cut short (no newline, or not JSON)."""
    if not path.exists():
        return False
    lines = path.read_text().splitlines(keepends=True)
    if not lines:
        return False
    try:
        json.loads(lines[-1])
    except ValueError:
        return True
    return not lines[-1].endswith("\n")


def greedy_policy(agent: Learner) -> Any:
    """The agent's greedy top-rung policy, leaving its cached plans as they were."""
    plans = getattr(agent, "plans", None)
    saved = list(plans) if isinstance(plans, list) else None
    policy = agent.policy().copy()
    if saved is not None:
        agent.plans = saved  # type: ignore[attr-defined]
    return policy


def _point(agent: Learner, evaluation: dict[str, Any]) -> dict[str, Any]:
    return {
        "top_samples": agent.samples_per_rung[agent.top],
        "total_samples": agent.n_samples,
        "samples_per_rung": list(agent.samples_per_rung),
        "success_rate": evaluation["success_rate"],
        "mean_return": evaluation["mean_return"],
        "mean_discounted_return": evaluation["mean_discounted_return"],
        "episodes": evaluation["episodes"],
    }
