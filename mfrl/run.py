"""One learning run: build the ladder, learn, evaluate, and write the run directory.

The run directory holds ``config.toml`` (the resolved configuration), ``samples.jsonl`` (the
append-only sample log), ``summary.json`` (documented in docs/run-directory.md) and PNG plots.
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
from mfrl.evaluate import rollout
from mfrl.ladder import Ladder, make_rung, resolve_rungs
from mfrl.rungs.base import Rung
from mfrl.runlog import RunLog, read_samples
from mfrl.world.scene import load_scene

CONFIG_FILE = "config.toml"
SAMPLES_FILE = "samples.jsonl"
SUMMARY_FILE = "summary.json"
CURVE_FILE = "curve.jsonl"
#: A learning-curve point counts as a success at this evaluation success rate.
SUCCESS_RATE = 0.95

Progress = Callable[[Agent], None]


def default_run_dir(cfg: Config) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}-{Path(cfg.scene).stem}-{'-'.join(cfg.ladder)}-s{cfg.seed}"


def prepare(cfg: Config, out: Path | None) -> tuple[Config, Path]:
    """Resolve the config (scene path, every rung's parameters) and create the run directory."""
    scene_path = cfg.scene_path().resolve()
    scene = load_scene(scene_path)
    resolved = resolve_rungs(cfg, scene)
    cfg = replace(cfg, scene=str(scene_path), rungs=resolved)
    out = out or default_run_dir(cfg)
    if (out / SAMPLES_FILE).exists():
        raise MfrlError(f"{out} already holds a run; continue it with --resume {out}")
    out.mkdir(parents=True, exist_ok=True)
    (out / CONFIG_FILE).write_text(cfg.to_toml())
    return cfg, out


def load_run_config(run_dir: Path) -> Config:
    path = run_dir / CONFIG_FILE
    if not path.exists():
        raise MfrlError(f"{run_dir} is not a run directory (no {CONFIG_FILE})")
    return load_config(path)


def execute(
    cfg: Config, run_dir: Path, *, progress: Progress | None = None, plots: bool = True
) -> dict[str, Any]:
    """Learn (continuing the run directory's log if it has one), evaluate, write the summary
    (and the PNGs, unless ``plots`` is false: sweeps draw their own)."""
    t0 = time.perf_counter()
    scene = load_scene(cfg.scene_path())
    ladder = Ladder.build(cfg, scene, cfg.rungs)
    agent = make_agent(cfg, ladder, cfg.rungs)
    replayed = 0
    for sample in read_samples(run_dir / SAMPLES_FILE):
        agent.observe(sample, live=False)
        replayed += 1
    top = len(cfg.ladder) - 1
    curve = Curve(cfg, scene, run_dir / CURVE_FILE) if cfg.eval.curve_every else None
    try:
        with RunLog(run_dir / SAMPLES_FILE) as log:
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
    eval_rung = make_rung(cfg.ladder[top], scene, cfg.rungs[top], cfg.eval.seed, top)
    try:
        result = rollout(
            eval_rung,
            policy,
            cfg.eval.episodes,
            cfg.max_episode_steps,
            cfg.agent.gamma,
            cfg.eval.seed,
        )
    finally:
        eval_rung.close()
    summary = build_summary(cfg, agent, result.to_dict(), learn_s, replayed)
    if curve:
        summary["curve"] = curve.finish(agent, result.to_dict())
    summary["wall_s"] = round(time.perf_counter() - t0, 3)
    (run_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")
    if plots:
        from mfrl.plots import plot_run  # matplotlib only once learning is over

        summary["plots"] = plot_run(run_dir, agent, policy, result.route)
        (run_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")
    ladder.close()
    return summary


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
        lines = path.read_text().splitlines() if path.exists() else []
        self.points = [json.loads(x) for x in lines if x.strip()]
        if any(p.get("final") for p in self.points):  # a finished run evaluated again
            self.points = [p for p in self.points if not p.get("final")]
            path.write_text("".join(json.dumps(p) + "\n" for p in self.points))
        last = self.points[-1]["top_samples"] if self.points else 0
        self.next = (last // self.every + 1) * self.every
        self.seconds = 0.0  # spent evaluating (not learning)
        top = len(cfg.ladder) - 1
        self.seed = cfg.eval.seed + 1
        self.rung: Rung | None = make_rung(cfg.ladder[top], scene, cfg.rungs[top], self.seed, top)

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
        )
        self._write(_point(agent, result.to_dict()))
        self.seconds += time.perf_counter() - t0

    def _write(self, point: dict[str, Any]) -> None:
        self.points.append(point)
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(point) + "\n")

    def finish(self, agent: Agent, evaluation: dict[str, Any]) -> dict[str, Any]:
        """Add the final evaluation as the last point; the figures summary.json reports."""
        self._write({**_point(agent, evaluation), "final": True})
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
