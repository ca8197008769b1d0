"""One learning run: build the ladder, learn, evaluate, and write the run directory.

The run directory holds ``config.toml`` (the resolved configuration), ``samples.jsonl`` (the
append-only sample log), ``log_config.json`` (what the log was made with), ``summary.json``
(documented in docs/run-directory.md), PNG plots and ``run.lock``: one writer holds the directory
from :func:`prepare` (or the start of :func:`execute`, when resuming) until :func:`execute`
returns, and any other is refused (:mod:`mfrl.rundir_lock`).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from mfrl import __version__
from mfrl.agents import Agent, make_agent
from mfrl.config import Config, load_config
from mfrl.errors import MfrlError
from mfrl.evaluation.curve import (
    SUCCESS_RATE,
    Curve,
    curve_on,
    evaluated_policy,
    final_limit,
    final_seeds,
    greedy_policy,
    is_protocol,
    read_curve,
)
from mfrl.evaluation.metrics import run_metrics
from mfrl.evaluation.rollouts import EvalResult, rollout
from mfrl.ladder import VEHICLE_RUNGS, Ladder, make_rung, resolve_rungs, simulated_below
from mfrl.rundir_lock import acquire, claim, park
from mfrl.runlog import (
    RunLog,
    check_log_record,
    count_lines,
    log_record,
    read_samples,
    repair_log,
    write_log_record,
    writes_to,
)
from mfrl.world.scene import load_scene

CONFIG_FILE = "config.toml"
SAMPLES_FILE = "samples.jsonl"
SUMMARY_FILE = "summary.json"
CURVE_FILE = "curve.jsonl"
LOG_CONFIG_FILE = "log_config.json"
#: Re-exported: the learning curve lives in mfrl.evaluation.curve.
__all__ = ["SUCCESS_RATE", "Curve", "execute", "greedy_policy", "prepare", "read_curve"]
#: A confirmation flight on a vehicle stops after this many times the shortest path's moves.
VEHICLE_STEPS = 2

Progress = Callable[[Agent], None]
#: Called while a log is replayed: (samples replayed, samples in the log).
ReplayProgress = Callable[[int, int], None]
#: Replay progress is reported every this many samples (and at the last).
REPLAY_REPORT_EVERY = 25


def default_run_dir(cfg: Config) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}-{Path(cfg.scene).stem}-{'-'.join(cfg.ladder)}-s{cfg.seed}"


def prepare(cfg: Config, out: Path | None) -> tuple[Config, Path]:
    """Resolve the config (scene path, every rung's parameters), create the run directory and
    take its lock, which :func:`execute` takes over (:func:`mfrl.rundir_lock.release` gives it up
    without executing). A directory another writer holds is refused naming its pid and host."""
    cfg = resolve_config(cfg)
    out = out or default_run_dir(cfg)
    lock = acquire(out)
    try:
        start_run_dir(cfg, out)
    except BaseException:
        lock.release()
        raise
    park(lock)
    return cfg, out


def resolve_config(cfg: Config) -> Config:
    """The config with its scene path made absolute and every rung's ``auto`` resolved."""
    scene_path = cfg.scene_path().resolve()
    scene = load_scene(scene_path)
    return replace(cfg, scene=str(scene_path), rungs=resolve_rungs(cfg, scene))


def start_run_dir(cfg: Config, out: Path) -> None:
    """Write a new run's ``config.toml`` and log record into ``out``, which the caller holds;
    a directory with a sample log is refused (it is continued with ``--resume``)."""
    if (out / SAMPLES_FILE).exists():
        raise MfrlError(f"{out} already holds a run; continue it with --resume {out}")
    with writes_to(out / CONFIG_FILE):
        (out / CONFIG_FILE).write_text(cfg.to_toml())
    write_log_record(out / LOG_CONFIG_FILE, log_record(cfg.to_dict(), cfg.scene_path()))


def load_run_config(run_dir: Path) -> Config:
    path = run_dir / CONFIG_FILE
    if not path.exists():
        raise MfrlError(f"{run_dir} is not a run directory (no {CONFIG_FILE})")
    return load_config(path)


def execute(
    cfg: Config,
    run_dir: Path,
    *,
    progress: Progress | None = None,
    plots: bool = True,
    replay_progress: ReplayProgress | None = None,
) -> dict[str, Any]:
    """Learn (continuing the run directory's log if it has one), evaluate, write the summary
    (and the PNGs, unless ``plots`` is false: sweeps draw their own).

    The run directory is held for the whole call (the lock :func:`prepare` took, or a fresh
    one); a log made with another config, or one whose lines are not its samples in order, is
    refused with one line."""
    with claim(run_dir):
        return _execute(cfg, run_dir, progress, plots, replay_progress)


def _execute(
    cfg: Config,
    run_dir: Path,
    progress: Progress | None,
    plots: bool,
    replay_progress: ReplayProgress | None,
) -> dict[str, Any]:
    t0 = time.perf_counter()
    log_path = run_dir / SAMPLES_FILE
    scene = load_scene(cfg.scene_path())
    check_config(cfg, run_dir)
    ladder = Ladder.build(cfg, scene, cfg.rungs)
    agent = make_agent(cfg, ladder, cfg.rungs)
    with writes_to(log_path):
        repair_log(log_path)
    replayed = replay(agent, log_path, replay_progress)
    top = len(cfg.ladder) - 1
    curve = Curve(cfg, scene, run_dir / CURVE_FILE) if curve_on(cfg) else None
    try:
        with RunLog(log_path) as log:
            if curve:
                curve.maybe_record(agent)
            while not agent.done():
                log.append(agent.step())
                if curve:
                    curve.maybe_record(agent)
                if progress:
                    progress(agent)
    finally:
        if curve:
            curve.close()
    learn_s = time.perf_counter() - t0 - (curve.seconds if curve else 0.0)
    policy = agent.policy()
    if cfg.ladder[top] in VEHICLE_RUNGS:  # confirmation flights, then simulated roll-outs
        result, evaluations = final_evaluations(cfg, scene, policy, ladder)
        summary = build_summary(cfg, agent, evaluations[0], learn_s, replayed)
        if len(evaluations) > 1:
            summary["eval_simulated"] = evaluations[1]
        if curve:
            summary["curve"] = curve.finish(agent, evaluations[0])
    else:
        scored, start_value = evaluated_policy(cfg, agent) if is_protocol(cfg) else (policy, None)
        eval_rung = make_rung(cfg.ladder[top], scene, cfg.rungs[top], cfg.eval.seed, top)
        try:
            result = rollout(
                eval_rung,
                scored,
                cfg.eval.episodes,
                final_limit(cfg),
                cfg.agent.gamma,
                cfg.eval.seed,
                final_seeds(cfg),
            )
            where = {"rung": cfg.ladder[top], "rung_index": top}
            summary = build_summary(cfg, agent, {**result.to_dict(), **where}, learn_s, replayed)
            if curve:
                summary["curve"] = curve.finish(agent, result.to_dict(), start_value)
            summary["metrics"] = run_metrics(
                rung=eval_rung,
                gamma=cfg.agent.gamma,
                epsilon=cfg.eval.epsilon,
                log=log_path,
                top=top,
                samples_per_rung=agent.samples_per_rung,
                cost=summary["cost"],
                converged=agent.converged,
                final_success=result.success_rate,
                points=curve.points if curve else None,
                schedule=curve.schedule.kind if curve else None,
                steps=final_limit(cfg),
            )
        finally:
            eval_rung.close()
    summary["wall_s"] = round(time.perf_counter() - t0, 3)
    write_summary(run_dir, summary)
    if plots:
        from mfrl.plots import plot_run  # matplotlib only once learning is over

        with writes_to(run_dir):
            summary["plots"] = plot_run(run_dir, agent, policy, result.route)
        write_summary(run_dir, summary)
    ladder.close()
    return summary


def evaluate_in(
    cfg: Config, scene, index: int, policy: Any, episodes: int, seed: int, policy_grid: Any
) -> EvalResult:
    """Roll ``policy`` out ``episodes`` times in a fresh instance of ladder rung ``index``; on a
    vehicle each flight stops after :data:`VEHICLE_STEPS` times the shortest path's moves (a
    policy that loops would otherwise fly ``max_episode_steps`` moves, many minutes)."""
    rung = make_rung(cfg.ladder[index], scene, cfg.rungs[index], seed, index)
    steps = cfg.max_episode_steps
    if cfg.ladder[index] in VEHICLE_RUNGS:
        g = rung.grid
        shortest = g.shortest_path_steps(g.cell_of(scene.start), g.cell_of(scene.goal))
        steps = min(steps, VEHICLE_STEPS * shortest) if shortest else steps
    try:
        return rollout(
            rung,
            policy,
            episodes,
            steps,
            cfg.agent.gamma,
            seed,
            policy_grid=policy_grid,
        )
    finally:
        rung.close()


def final_evaluations(
    cfg: Config, scene, policy: Any, ladder: Ladder
) -> tuple[EvalResult, list[dict[str, Any]]]:
    """The final policy's evaluations, each naming its rung: the top rung's ``eval.episodes``
    roll-outs; with a vehicle on top, ``eval.vehicle_episodes`` confirmation flights on it (the
    first entry, ``eval``) and ``eval.episodes`` roll-outs in the highest simulated rung
    (``eval_simulated``), so a real vehicle never flies a silent 20-episode evaluation. The
    result returned is the first entry's (its route is drawn)."""
    top = len(cfg.ladder) - 1
    grid = ladder[top].grid
    plan: list[tuple[int, int]] = [(top, cfg.eval.episodes)]
    if cfg.ladder[top] in VEHICLE_RUNGS:
        sim = simulated_below(cfg.ladder)
        flights = cfg.eval.vehicle_episodes
        plan = [(top, flights)] if flights else []
        if sim is not None:
            plan.append((sim, cfg.eval.episodes))
        elif not flights:
            plan = [(top, 1)]
    results: list[tuple[EvalResult, dict[str, Any]]] = []
    for i, (index, episodes) in enumerate(plan):
        r = evaluate_in(cfg, scene, index, policy, episodes, cfg.eval.seed, grid)
        results.append((r, {**r.to_dict(), "rung": cfg.ladder[index], "rung_index": index}))
        if i == 0 and index == top and len(plan) > 1:
            ladder.close()  # the vehicle lands before the simulated roll-outs
    return results[0][0], [d for _, d in results]


def check_config(cfg: Config, run_dir: Path) -> None:
    """Refuse to continue a log made with another config (or scene file); record the config
    of a log that is new (or predates the record)."""
    record = log_record(cfg.to_dict(), cfg.scene_path())
    path = run_dir / LOG_CONFIG_FILE
    with writes_to(run_dir / SAMPLES_FILE, "read"):
        logged = count_lines(run_dir / SAMPLES_FILE)
    if path.exists() and logged > 0:
        check_log_record(path, record, run_dir / SAMPLES_FILE)
    else:
        write_log_record(path, record)


def replay(agent: Agent, log_path: Path, progress: ReplayProgress | None = None) -> int:
    """Feed a log's samples to the agent (checked line by line); return how many."""
    with writes_to(log_path, "read"):
        total = count_lines(log_path)
    n = 0
    for sample in read_samples(log_path, n_rungs=len(agent.ladder), strict=True):
        agent.observe(sample, live=False)
        n += 1
        if progress and (n % REPLAY_REPORT_EVERY == 0 or n == total):
            progress(n, total)
    return n


def write_summary(run_dir: Path, summary: dict[str, Any]) -> None:
    with writes_to(run_dir / SUMMARY_FILE):
        (run_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")


def build_summary(
    cfg: Config, agent: Agent, evaluation: dict, learn_s: float, replayed: int
) -> dict[str, Any]:
    top = agent.top
    return {
        "mfrl_version": __version__,
        "agent": cfg.agent.name,
        "scene": cfg.scene,
        "seed": cfg.seed,
        "converged": agent.converged,
        "rungs": list(cfg.ladder),
        "levels": [rc.level for rc in cfg.rungs],
        "samples_per_rung": list(agent.samples_per_rung),
        "total_samples": agent.n_samples,
        "top_rung_samples": agent.samples_per_rung[top],
        "cost": float(
            sum(n * rc.cost for n, rc in zip(agent.samples_per_rung, cfg.rungs, strict=True))
        ),
        "switches": len(agent.switches),
        "switch_events": agent.switches,
        "episodes": agent.episodes,
        "goals_per_rung": list(agent.goals_per_rung),
        "resumed_samples": replayed,
        "learn_s": round(learn_s, 3),
        "wall_s": None,
        **agent.summary(),
        "eval": evaluation,
    }
