"""``mfrl gpq``: train batch GPQ and Q-learning in 2-D, fly both in MuJoCo, and GPQ-MFRL.

For one seed (docs/gpq.md has the details):

1. **2-D** (thesis Fig. 3.5). Both learners get ``epoch_actions_2d`` (200) new training samples
   per epoch from the same training world: GPQ takes random actions (the training phase) and
   refits on all its samples so far, warm-started; Q-learning learns online, epsilon-greedy.
   After each epoch, each learner's *greedy* policy flies one evaluation epoch (200 actions) in
   an evaluation world (a different random world, or the same scene, with its own seed; the same
   for every learner and epoch): ``reward_per_epoch[k]`` is that epoch's summed reward after
   ``k + 1`` epochs of samples. Finally each greedy policy flies ``eval_epochs`` more epochs:
   ``crashes_per_100`` and ``final_reward_per_epoch``.
2. **MuJoCo** (thesis Fig. 3.6). Each learner's final Q-function flies the quadrotor in the
   ``mujoco.scene`` greedily for ``mujoco.epochs`` epochs of ``epoch_actions`` (20) actions, in
   still air (``mujoco``) and in wind (``mujoco-wind``), from the same start and seeds for both
   learners. With ``mujoco.learn`` both keep learning from what they fly: Q-learning updates its
   table after every action; GPQ refits a Q-GP over its 2-D Q-function (the prior) every
   ``refit_every`` MuJoCo samples. ``reward_per_epoch`` is the reward collected in each epoch and
   ``crashes_per_100`` the crashes per 100 actions over all epochs.
3. **GPQ-MFRL** (:mod:`mfrl.gpq.mfrl_q`) against GPQ in the top rung alone, if ``run_mfrl``.

``summary.json`` holds ``j[learner][simulator][key]`` for learner ``gpq`` and ``qlearning`` and
simulator ``2d``, ``mujoco`` and ``mujoco-wind``, plus ``mfrl``, ``config`` and timings.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mfrl.config import resolve_scene
from mfrl.core import Transition
from mfrl.gpq.batch_gpq import BatchGPQ, Dataset, QFunction, collect_random
from mfrl.gpq.config import GPQRunConfig
from mfrl.gpq.qlearning import QLearner
from mfrl.gpq.rung_gpq import RungGPQ
from mfrl.gpq.rungs import make_mujoco, make_sim2d
from mfrl.gpq.transfer import fly
from mfrl.world.scene import Scene, load_scene

__all__ = ["make_mujoco", "make_sim2d", "run_gpq", "train_2d", "transfer"]

SUMMARY_FILE = "summary.json"
CONFIG_FILE = "config.toml"
LEARNERS = ("gpq", "qlearning")

Progress = Callable[[str], None]


def _noop(_: str) -> None:
    pass


def _epochs(ts: list[Transition], size: int) -> tuple[list[float], int]:
    """Summed reward of each epoch of ``size`` transitions, and the number of crashes."""
    r = np.array([t.reward for t in ts])
    n = len(r) // size
    return [float(v) for v in r[: n * size].reshape(n, size).sum(axis=1)], sum(t.done for t in ts)


# --- 2-D ---------------------------------------------------------------------------------------
def train_2d(
    cfg: GPQRunConfig, seed: int, progress: Progress = _noop
) -> tuple[dict[str, dict[str, Any]], QFunction, QLearner]:
    """Step 1 of the module docstring; returns the 2-D results and both learned Q-functions."""
    E, size = cfg.epochs_2d, cfg.epoch_actions_2d
    ss = np.random.SeedSequence(seed)
    s_world, s_gpq, s_ql, s_act = (int(s.generate_state(1)[0]) for s in ss.spawn(4))
    scene = load_scene(resolve_scene(cfg.world.scene)) if cfg.world.scene else None
    gpq_sim = make_sim2d(cfg, s_world, scene)
    ql_sim = make_sim2d(cfg, s_world, scene)
    act_rng = np.random.default_rng(s_act)

    def evaluator(policy, epochs: int, offset: int) -> tuple[list[float], int]:
        sim = make_sim2d(cfg, cfg.eval_seed + offset, scene)
        return _epochs(fly(sim, policy, epochs * size), size)

    learner = BatchGPQ(cfg.gpq, cfg.task.sensor, seed=s_gpq)
    ql = QLearner(cfg.qlearning, cfg.task.sensor, seed=s_ql)
    data = Dataset.empty(gpq_sim.n_beams)
    q: QFunction | None = None
    res: dict[str, dict[str, Any]] = {
        k: {"reward_per_epoch": [], "train_reward_per_epoch": [], "train_crashes": 0}
        for k in LEARNERS
    }
    fits: list[dict[str, Any]] = []
    for k in range(E):
        new = collect_random(gpq_sim, size, act_rng)
        data = data + new
        learner.kernels = None if q is None else BatchGPQ.kernels_of(q)
        q = learner.fit(data, warm=q)
        fits.append(q.info)
        (r_gpq,), _ = evaluator(q.greedy, 1, 0)
        trained = ql.learn(ql_sim, size)
        (r_ql,), _ = evaluator(ql.greedy, 1, 0)
        res["gpq"]["reward_per_epoch"].append(r_gpq)
        res["qlearning"]["reward_per_epoch"].append(r_ql)
        res["gpq"]["train_reward_per_epoch"].append(float(new.R.sum()))
        res["gpq"]["train_crashes"] += int(new.D.sum())
        res["qlearning"]["train_reward_per_epoch"].append(float(sum(t.reward for t in trained)))
        res["qlearning"]["train_crashes"] += sum(t.done for t in trained)
        progress(
            f"2d epoch {k + 1}/{E}: {len(data)} samples, reward per epoch gpq {r_gpq:.1f} "
            f"qlearning {r_ql:.1f} (gpq fit {q.info['seconds']:.1f} s, "
            f"{q.info['iterations']} iterations)"
        )
    assert q is not None
    for name, policy in (("gpq", q.greedy), ("qlearning", ql.greedy)):
        rewards, crashes = evaluator(policy, cfg.eval_epochs, 1)
        res[name].update(
            final_reward_per_epoch=float(np.mean(rewards)),
            crashes_per_100=100.0 * crashes / (cfg.eval_epochs * size),
            samples=E * size,
            epoch_actions=size,
        )
    res["gpq"]["fits"] = fits
    res["gpq"]["gp"] = q.hyperparameters()
    res["qlearning"]["table_states"] = len(ql.table)
    return res, q, ql


# --- MuJoCo ------------------------------------------------------------------------------------
def transfer(
    cfg: GPQRunConfig,
    seed: int,
    q2d: QFunction,
    ql2d: QLearner,
    scene: Scene,
    *,
    wind: bool,
    progress: Progress = _noop,
) -> dict[str, dict[str, Any]]:
    """Step 2 of the module docstring for one rung (still air or wind)."""
    m = cfg.mujoco
    n = m.epochs * m.epoch_actions
    out: dict[str, dict[str, Any]] = {}
    rung_seed = int(np.random.SeedSequence([seed, 2 if wind else 1]).generate_state(1)[0])
    for name in LEARNERS:
        rung = make_mujoco(cfg, scene, rung_seed, wind=wind)
        t0 = time.perf_counter()
        if name == "gpq":
            model = RungGPQ(
                cfg.gpq,
                cfg.task.sensor,
                rung.n_beams,
                prior=q2d,
                kernels=BatchGPQ.kernels_of(q2d),
                seed=seed,
            )

            def learn(t: Transition, model=model) -> None:
                model.add(t)
                if model.n % m.refit_every == 0:
                    model.refit()

            ts = fly(rung, model.greedy, n, learn if m.learn else None)
            extra = {"fits": model.fits}
        else:
            ql = copy.deepcopy(ql2d)
            ts = fly(rung, ql.greedy, n, ql.update if m.learn else None)
            extra = {"table_states": len(ql.table)}
        rewards, crashes = _epochs(ts, m.epoch_actions)
        out[name] = {
            "reward_per_epoch": rewards,
            "crashes_per_100": 100.0 * crashes / n,
            "actions": n,
            "epoch_actions": m.epoch_actions,
            "wall_s": time.perf_counter() - t0,
            **extra,
        }
        rung.close()
        progress(
            f"{rung.name} {name}: mean reward per epoch {np.mean(rewards):.2f}, "
            f"crashes per 100 actions {100.0 * crashes / n:.1f}"
        )
    return out


# --- the command -------------------------------------------------------------------------------
def run_gpq(cfg: GPQRunConfig, out: Path, progress: Progress = _noop) -> dict[str, Any]:
    """Everything of the module docstring for ``cfg.seed``; writes ``out``; returns the summary."""
    from mfrl.gpq.plots import plot_summary

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    (out / CONFIG_FILE).write_text(cfg.to_toml())
    summary: dict[str, Any] = {"seed": cfg.seed, "config": cfg.to_dict()}
    res2d, q, ql = train_2d(cfg, cfg.seed, progress)
    for name in LEARNERS:
        summary[name] = {"2d": res2d[name]}
    summary["wall_s_2d"] = time.perf_counter() - t0
    if cfg.run_mujoco:
        scene = load_scene(resolve_scene(cfg.mujoco.scene))
        rungs = [("mujoco", False)] + ([("mujoco-wind", True)] if cfg.run_wind else [])
        for sim, wind in rungs:
            res = transfer(cfg, cfg.seed, q, ql, scene, wind=wind, progress=progress)
            for name in LEARNERS:
                summary[name][sim] = res[name]
    if cfg.run_mfrl:
        from mfrl.gpq.mfrl_q import compare

        summary["mfrl"] = compare(cfg, cfg.seed, progress=progress)
    summary["wall_s"] = time.perf_counter() - t0
    summary["plots"] = plot_summary(summary, out)
    (out / SUMMARY_FILE).write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
    return summary


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x
