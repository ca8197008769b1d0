"""The evaluation protocol, in one place: schedules (:mod:`.schedule`), roll-outs and evaluation
seeds (:mod:`.rollouts`), the learning curve (:mod:`.curve`), the per-run metrics M1-M5
(:mod:`.metrics`), the statistics over runs (:mod:`.stats`), the sweep table's columns and IQMs
(:mod:`.report`) and the comparisons of learners (:mod:`.compare`). Every learner and the sweep
table go through it (docs/sweeps.md, "The evaluation protocol")."""

from __future__ import annotations

from mfrl.evaluation.curve import SUCCESS_RATE, Curve, greedy_policy, read_curve
from mfrl.evaluation.rollouts import EvalResult, episode_seeds, rollout
from mfrl.evaluation.schedule import Schedule

__all__ = [
    "SUCCESS_RATE",
    "Curve",
    "EvalResult",
    "Schedule",
    "episode_seeds",
    "greedy_policy",
    "read_curve",
    "rollout",
]
