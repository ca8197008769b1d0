"""Roll-outs of a policy in a rung; kept as an import path, the code lives in
:mod:`mfrl.evaluation.rollouts`."""

from __future__ import annotations

from mfrl.evaluation.rollouts import EvalResult, rollout

__all__ = ["EvalResult", "rollout"]
