"""``mfrl run``: learn a policy on the fidelity ladder and write a run directory."""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from pathlib import Path

import click

from mfrl.errors import ConfigError, MfrlError

__all__ = ["run"]


@click.command("run")
@click.option("--config", "config_path", type=click.Path(path_type=Path), help="TOML config.")
@click.option("--scene", help="Scene MJCF file, or the name of a scene in scenes/.")
@click.option("--ladder", help="Rung names, bottom first, comma-separated (e.g. grid,grid).")
@click.option("--seed", type=int, help="Random seed.")
@click.option("--agent", "agent_name", help="Learner (gp-mfrl, gp-single, rmax-mfrl, rmax, ...).")
@click.option("--out", type=click.Path(path_type=Path), help="Run directory to write.")
@click.option(
    "--resume", type=click.Path(path_type=Path, file_okay=False), help="Continue a run directory."
)
@click.option("--quiet", is_flag=True, help="No progress display.")
@click.option("--connect", help="MAVLink connection string of the mavlink rung (docs/flying.md).")
def run(config_path, scene, ladder, seed, agent_name, out, resume, quiet, connect) -> None:
    """Learn a policy on the fidelity ladder and write a run directory."""
    from dataclasses import replace

    from mfrl.config import load_config
    from mfrl.mavlink.errors import LinkLostError
    from mfrl.mavlink.settings import with_connect
    from mfrl.progress import LearningProgress
    from mfrl.run import execute, load_run_config, prepare
    from mfrl.rundir_lock import acquire, park

    if resume is not None:
        if any(v is not None for v in (config_path, scene, ladder, seed, agent_name, out)):
            raise MfrlError("--resume takes the run directory's own config; drop other options")
        cfg, run_dir = with_connect(load_run_config(resume), connect), resume
        park(acquire(run_dir))  # held from here, as prepare() holds a new run's: execute claims it
    else:
        cfg = load_config(config_path, scene=scene, ladder=ladder, seed=seed)
        if agent_name is not None:  # replace() re-validates: an unknown name names agent.name
            cfg = replace(cfg, agent=replace(cfg.agent, name=agent_name))
        try:  # the checks that need the scene (cells per rung, ...) name the file too
            cfg, run_dir = prepare(with_connect(cfg, connect), out)
        except ConfigError as e:
            raise e.in_file(config_path) if config_path else e from None
    click.echo(f"run directory: {run_dir}")
    bar = LearningProgress(cfg.max_samples, cfg.ladder, enabled=not quiet)
    with bar, _warnings_as_lines():
        try:
            summary = execute(cfg, run_dir, progress=bar.on_sample, replay_progress=bar.on_replay)
        except LinkLostError as e:  # the vehicle's link: say how to continue this run
            raise e.in_run(run_dir) from None
    ev = summary["eval"]
    ratio = "n/a" if ev["path_ratio"] is None else f"{ev['path_ratio']:.2f}"
    click.echo(
        f"converged={summary['converged']} samples={summary['samples_per_rung']} "
        f"switches={summary['switches']} eval: success={ev['success_rate']:.2f} "
        f"path_ratio={ratio} wall={summary['wall_s']:.1f}s"
    )
    sim = summary.get("eval_simulated")
    if sim is not None:  # a vehicle on top: its confirmation flights above, the simulation here
        click.echo(
            f"eval ({ev['rung']}, {ev['episodes']} flights): success={ev['success_rate']:.2f}; "
            f"eval ({sim['rung']}, {sim['episodes']} roll-outs): success={sim['success_rate']:.2f}"
        )
    click.echo(f"summary: {run_dir / 'summary.json'}")


@contextmanager
def _warnings_as_lines():
    """Show warnings (e.g. a torn log line dropped) as ``warning: ...`` lines."""

    def show(message, category, filename, lineno, file=None, line=None):
        click.secho(f"warning: {message}", fg="yellow", err=True)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield
