"""GPQ-MFRL: batch GPQ on a fidelity ladder, moving by the Q-GP's variance (model-free MFRL).

The ladder is skill rungs bottom first (default: the 2-D simulator of the MuJoCo scene's world,
``mujoco``, ``mujoco-wind``); each rung has its own :class:`~mfrl.gpq.rung_gpq.RungGPQ`, a Q-GP
over the Q-function of the rung below as its prior mean (with the lower rung's kernel as its
starting hyperparameters), refitted by fitted Q iteration on the rung's own samples every
``update_every`` (n_U) samples there. States are readings in every rung, so the state map rho is
the identity.

Learning starts with a training phase of ``initial_samples`` random actions in rung 0 (thesis
Algorithm 2, lines 1-9). Then, before each action, with ``a*`` the greedy action of rung ``d``
in the current readings ``s`` (GP-MFRL's rule, thesis Algorithm 3, steps 3-11):

* **down** if ``d > 0`` and rung ``d - 1``'s normalised Q-GP variance at ``(s, a*)`` is at least
  ``psi``: the lower rung does not know this state-action, so learn it where samples are cheap.
  The lower rung's robot carries on from its own state (a rung cannot be put into given
  readings);
* **up** if ``d`` is not the top, at least ``L`` (``history``) samples were taken since the last
  switch and the normalised variances of the last ``L`` greedy state-actions sum to at most
  ``Psi``. The rung above takes the current Q-function of rung ``d`` as its new prior and refits.

Then the greedy action of the (possibly new) rung is executed and recorded. Normalised variance
is the latent variance over the signal variance, 1 where a rung's GP knows nothing.

**Convergence** (the same rule for GPQ in the top rung alone, :func:`top_only`): the last
``window`` actions were all greedy actions in the top rung and had at most ``max_crashes``
crashes and a mean reward of at least ``min_reward``. Learning also stops when ``max_samples``
(all rungs) or ``max_top_samples`` is spent; then it is reported as not converged.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from mfrl.config import resolve_scene
from mfrl.core import Transition
from mfrl.gpq.batch_gpq import BatchGPQ, collect_random
from mfrl.gpq.config import GPQConfig, GPQRunConfig, MFRLQConfig, SensorConfig
from mfrl.gpq.rung_gpq import RungGPQ
from mfrl.gpq.rungs import make_mujoco, make_sim2d
from mfrl.gpq.skill import SkillRung
from mfrl.world.scene import load_scene

__all__ = ["GPQMFRL", "build_ladder", "compare", "top_only"]

Progress = Callable[[str], None]


def _noop(_: str) -> None:
    pass


class _Window:
    """The last ``size`` actions for the convergence test."""

    def __init__(self, cfg: MFRLQConfig):
        self.cfg = cfg
        self.rewards: deque[float] = deque(maxlen=cfg.window)
        self.crashes: deque[bool] = deque(maxlen=cfg.window)

    def add(self, t: Transition) -> None:
        self.rewards.append(t.reward)
        self.crashes.append(t.done)

    def clear(self) -> None:
        self.rewards.clear()
        self.crashes.clear()

    def converged(self) -> bool:
        c = self.cfg
        return (
            len(self.rewards) == c.window
            and sum(self.crashes) <= c.max_crashes
            and float(np.mean(self.rewards)) >= c.min_reward
        )


class GPQMFRL:
    """GPQ-MFRL on ``rungs`` (bottom first); see the module docstring."""

    def __init__(
        self,
        rungs: list[SkillRung],
        gpq: GPQConfig,
        cfg: MFRLQConfig,
        sensor: SensorConfig,
        *,
        seed: int = 0,
    ):
        self.rungs = rungs
        self.cfg = cfg
        self.sensor = sensor
        self._rng = np.random.default_rng(seed)
        n_beams = rungs[0].n_beams
        self.models = [
            RungGPQ(gpq, sensor, n_beams, seed=int(self._rng.integers(2**31))) for _ in rungs
        ]
        self.d = 0
        self.top = len(rungs) - 1
        self.samples = [0] * len(rungs)
        self.crashes = [0] * len(rungs)
        self.switches: list[dict[str, Any]] = []
        self.trace: list[int] = []  # rung of every sample
        self.epoch_len = 0
        self.history: deque[float] = deque(maxlen=cfg.history)
        self.window = _Window(cfg)
        self.converged = False
        self.converged_at: int | None = None  # top-rung samples when converged

    @property
    def n_samples(self) -> int:
        return sum(self.samples)

    # --- the rule ----------------------------------------------------------------------------
    def _switch(self, d: int, why: str) -> None:
        if d > self.d:
            lower = self.models[self.d]
            q = lower.function()
            kernels = BatchGPQ.kernels_of(q) if q is not None and q.models else None
            self.models[d].set_prior(q, kernels)
            self.models[d].refit()
        self.switches.append({"sample": self.n_samples, "from": self.d, "to": d, "why": why})
        self.d = d
        self.epoch_len = 0
        self.history.clear()
        self.window.clear()

    def choose(self) -> int:
        """Steps 3-12 of Algorithm 3 with the Q-GP: maybe switch, then the greedy action."""
        c = self.cfg
        s = self.rungs[self.d].readings
        a = self.models[self.d].greedy(s)
        if self.d > 0 and self.models[self.d - 1].variance(s)[0, a] >= c.psi:
            self._switch(self.d - 1, "down")
        elif (
            self.d < self.top
            and self.epoch_len >= c.history
            and len(self.history) == c.history
            and sum(self.history) <= c.Psi
        ):
            self._switch(self.d + 1, "up")
        return self.models[self.d].greedy(self.rungs[self.d].readings)

    def step(self) -> Transition:
        """One greedy action in the current rung, recorded; refit every ``update_every``."""
        a = self.choose()
        d, model, rung = self.d, self.models[self.d], self.rungs[self.d]
        var = float(model.variance(rung.readings)[0, a])
        t = rung.step(a)
        model.add(t)
        self.samples[d] += 1
        self.crashes[d] += int(t.done)
        self.trace.append(d)
        self.epoch_len += 1
        self.history.append(var)
        if model.n % self.cfg.update_every == 0:
            model.refit()
        if d == self.top:
            self.window.add(t)
            if self.window.converged():
                self.converged = True
                self.converged_at = self.samples[self.top]
        return t

    def run(self, progress: Progress = _noop) -> dict[str, Any]:
        """The training phase in rung 0, then :meth:`step` until converged or out of budget."""
        c = self.cfg
        t0 = time.perf_counter()
        data = collect_random(self.rungs[0], c.initial_samples, self._rng)
        self.models[0].extend(data)
        self.models[0].refit()
        self.samples[0] += len(data)
        self.crashes[0] += int(data.D.sum())
        self.trace.extend([0] * len(data))
        report = max(1, c.max_samples // 10)
        while (
            not self.converged
            and self.n_samples < c.max_samples
            and self.samples[self.top] < c.max_top_samples
        ):
            self.step()
            if self.n_samples % report == 0:
                progress(
                    f"gpq-mfrl: rung {self.d} ({self.rungs[self.d].name}), samples per rung "
                    f"{self.samples}, switches {len(self.switches)}"
                )
        return self.summary(time.perf_counter() - t0)

    def summary(self, wall_s: float) -> dict[str, Any]:
        return {
            "ladder": [r.name for r in self.rungs],
            "samples_per_rung": list(self.samples),
            "crashes_per_rung": list(self.crashes),
            "top_samples": self.samples[self.top],
            "total_samples": self.n_samples,
            "cost": float(sum(n * r.cost for n, r in zip(self.samples, self.rungs, strict=True))),
            "converged": self.converged,
            "switches": len(self.switches),
            "switch_log": self.switches,
            "trace": self.trace,
            "models": [m.summary() for m in self.models],
            "wall_s": wall_s,
        }


def top_only(
    rung: SkillRung,
    gpq: GPQConfig,
    cfg: MFRLQConfig,
    sensor: SensorConfig,
    *,
    seed: int = 0,
    progress: Progress = _noop,
) -> dict[str, Any]:
    """GPQ in ``rung`` alone: ``top_initial_samples`` random actions, then greedy with refits
    every ``update_every`` samples, until the convergence rule holds or ``max_top_samples``."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    model = RungGPQ(gpq, sensor, rung.n_beams, seed=int(rng.integers(2**31)))
    data = collect_random(rung, cfg.top_initial_samples, rng)
    model.extend(data)
    model.refit()
    n, crashes = len(data), int(data.D.sum())
    window = _Window(cfg)
    converged = False
    while not converged and n < min(cfg.max_top_samples, cfg.max_samples):
        t = rung.step(model.greedy(rung.readings))
        model.add(t)
        n += 1
        crashes += int(t.done)
        window.add(t)
        converged = window.converged()
        if model.n % cfg.update_every == 0:
            model.refit()
    progress(f"gpq top rung only ({rung.name}): {n} samples, converged {converged}")
    return {
        "rung": rung.name,
        "top_samples": n,
        "crashes": crashes,
        "converged": converged,
        "model": model.summary(),
        "wall_s": time.perf_counter() - t0,
    }


def build_ladder(cfg: GPQRunConfig, seed: int) -> list[SkillRung]:
    """The GPQ-MFRL ladder of ``cfg.mfrl.ladder``; rung ``i`` costs ``10 ** i``."""
    scene = load_scene(resolve_scene(cfg.mujoco.scene))
    rungs: list[SkillRung] = []
    for i, name in enumerate(cfg.mfrl.ladder):
        s = int(np.random.SeedSequence([seed, 10 + i]).generate_state(1)[0])
        if name == "2d":
            r: SkillRung = make_sim2d(cfg, s, scene if cfg.mfrl.world_from_scene else None)
        else:
            r = make_mujoco(cfg, scene, s, wind=name == "mujoco-wind")
        r.level, r.cost = i, float(10**i)
        rungs.append(r)
    return rungs


def compare(cfg: GPQRunConfig, seed: int, progress: Progress = _noop) -> dict[str, Any]:
    """GPQ-MFRL on the ladder against GPQ in its top rung alone (fresh rungs, same seeds)."""
    rungs = build_ladder(cfg, seed)
    agent = GPQMFRL(rungs, cfg.gpq, cfg.mfrl, cfg.task.sensor, seed=seed)
    mf = agent.run(progress)
    progress(
        f"gpq-mfrl: samples per rung {mf['samples_per_rung']}, converged {mf['converged']}, "
        f"{mf['switches']} switches"
    )
    top = build_ladder(cfg, seed)[-1]
    alone = top_only(top, cfg.gpq, cfg.mfrl, cfg.task.sensor, seed=seed, progress=progress)
    saved = None
    if mf["converged"] and alone["converged"]:
        saved = 1.0 - mf["top_samples"] / alone["top_samples"]
    return {"gpq_mfrl": mf, "gpq_top_only": alone, "top_samples_saved": saved}
