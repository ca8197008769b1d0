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
from mfrl.evaluate import EvalResult, rollout
from mfrl.ladder import VEHICLE_RUNGS, Ladder, make_rung, resolve_rungs, simulated_below
from mfrl.rundir_lock import acquire, claim, park
from mfrl.rungs.base import Rung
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
#: A confirmation flight on a vehicle stops after this many times the shortest path's moves.
VEHICLE_STEPS = 2
#: A learning-curve point counts as a success at this evaluation success rate.
SUCCESS_RATE = 0.95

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
    curve = Curve(cfg, scene, run_dir / CURVE_FILE) if cfg.eval.curve_every else None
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
    result, evaluations = final_evaluations(cfg, scene, policy, ladder)
    summary = build_summary(cfg, agent, evaluations[0], learn_s, replayed)
    if len(evaluations) > 1:
        summary["eval_simulated"] = evaluations[1]
    if curve:
        summary["curve"] = curve.finish(agent, evaluations[0])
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


class Curve:
    """The learning curve: every ``eval.curve_every`` top-rung samples, the greedy policy is rolled
    out ``eval.curve_episodes`` times in its own instance of the top rung (never a learning sample;
    the agent's plans are put back afterwards, so evaluating does not change what it learns).
    Points are appended to ``curve.jsonl``; a resumed run continues after its last point."""

    def __init__(self, cfg: Config, scene, path: Path):
        self.cfg = cfg
        self.path = path
        self.every = cfg.eval.curve_every
        self.points = read_curve(path)
        if any(p.get("final") for p in self.points) or _torn(path):  # evaluated again; killed
            self.points = [p for p in self.points if not p.get("final")]
            with writes_to(path):
                path.write_text("".join(json.dumps(p) + "\n" for p in self.points))
        last = self.points[-1]["top_samples"] if self.points else 0
        self.next = (last // self.every + 1) * self.every
        self.seconds = 0.0  # spent evaluating (not learning)
        top = len(cfg.ladder) - 1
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

    def maybe_record(self, agent: Agent) -> None:
        n = agent.samples_per_rung[agent.top]
        if n < self.next:
            return
        self.next = (n // self.every + 1) * self.every
        assert self.rung is not None
        t0 = time.perf_counter()
        result = rollout(
            self.rung,
            greedy_policy(agent),
            self.cfg.eval.curve_episodes,
            self.cfg.eval.curve_max_steps or self.cfg.max_episode_steps,
            self.cfg.agent.gamma,
            self.seed,
            policy_grid=self.policy_grid,
        )
        self._write({**_point(agent, result.to_dict()), "rung": self.rung_name})
        self.seconds += time.perf_counter() - t0

    def _write(self, point: dict[str, Any]) -> None:
        self.points.append(point)
        with writes_to(self.path), open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(point) + "\n")

    def finish(self, agent: Agent, evaluation: dict[str, Any]) -> dict[str, Any]:
        """Add the final evaluation as the last point; the figures summary.json reports."""
        self._write({**_point(agent, evaluation), "rung": evaluation.get("rung"), "final": True})
        hit = next((p for p in self.points if p["success_rate"] >= SUCCESS_RATE), None)
        return {
            "every": self.every,
            "eval_s": round(self.seconds, 3),
            "episodes": self.cfg.eval.curve_episodes,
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


def greedy_policy(agent: Agent) -> Any:
    """The agent's greedy top-rung policy, leaving its cached plans as they were."""
    plans = getattr(agent, "plans", None)
    saved = list(plans) if isinstance(plans, list) else None
    policy = agent.policy().copy()
    if saved is not None:
        agent.plans = saved  # type: ignore[attr-defined]
    return policy


def _point(agent: Agent, evaluation: dict[str, Any]) -> dict[str, Any]:
    return {
        "top_samples": agent.samples_per_rung[agent.top],
        "total_samples": agent.n_samples,
        "samples_per_rung": list(agent.samples_per_rung),
        "success_rate": evaluation["success_rate"],
        "mean_return": evaluation["mean_return"],
        "mean_discounted_return": evaluation["mean_discounted_return"],
        "episodes": evaluation["episodes"],
    }
