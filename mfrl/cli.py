"""The ``mfrl`` command line: ``mfrl run``, ``mfrl scene check``."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from mfrl.errors import ConfigError, MfrlError


class _Group(click.Group):
    """Turns user-input errors into one clear line and exit status 2."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except MfrlError as e:
            click.secho(f"error: {e}", fg="red", err=True)
            sys.exit(2)


@click.group(cls=_Group)
@click.version_option(package_name="mfrl")
def main() -> None:
    """Multi-fidelity reinforcement learning for UAV navigation."""


@main.command()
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
    from mfrl.mavlink.settings import with_connect
    from mfrl.run import execute, load_run_config, prepare

    if resume is not None:
        if any(v is not None for v in (config_path, scene, ladder, seed, agent_name, out)):
            raise MfrlError("--resume takes the run directory's own config; drop other options")
        cfg, run_dir = with_connect(load_run_config(resume), connect), resume
    else:
        cfg = load_config(config_path, scene=scene, ladder=ladder, seed=seed)
        if agent_name is not None:  # replace() re-validates: an unknown name names agent.name
            cfg = replace(cfg, agent=replace(cfg.agent, name=agent_name))
        try:  # the checks that need the scene (cells per rung, ...) name the file too
            cfg, run_dir = prepare(with_connect(cfg, connect), out)
        except ConfigError as e:
            raise e.in_file(config_path) if config_path else e from None
    click.echo(f"run directory: {run_dir}")
    with _Progress(cfg, quiet) as update:
        summary = execute(cfg, run_dir, progress=update)
    ev = summary["eval"]
    ratio = "n/a" if ev["path_ratio"] is None else f"{ev['path_ratio']:.2f}"
    click.echo(
        f"converged={summary['converged']} samples={summary['samples_per_rung']} "
        f"switches={summary['switches']} eval: success={ev['success_rate']:.2f} "
        f"path_ratio={ratio} wall={summary['wall_s']:.1f}s"
    )
    click.echo(f"summary: {run_dir / 'summary.json'}")


class _Progress:
    """A rich progress bar over the sample budget: rung, samples per rung, switches."""

    def __init__(self, cfg, quiet: bool):
        self.cfg = cfg
        self.quiet = quiet

    def __enter__(self):
        if self.quiet:
            return None
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        self._bar = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            "{task.fields[status]}",
        )
        self._bar.__enter__()
        self._task = self._bar.add_task("learning", total=self.cfg.max_samples, status="")
        names = self.cfg.ladder

        def update(agent) -> None:
            status = (
                f"rung {agent.d} ({names[agent.d]})  per rung {agent.samples_per_rung}  "
                f"switches {len(agent.switches)}  episodes {agent.episodes}"
            )
            self._bar.update(self._task, completed=agent.n_samples, status=status)

        return update

    def __exit__(self, *exc):
        if not self.quiet:
            self._bar.__exit__(*exc)


@main.group()
def scene() -> None:
    """Check and inspect scene files."""


@scene.command("check")
@click.argument("file", type=click.Path(path_type=Path))
def scene_check(file: Path) -> None:
    """Validate a scene and print what each ladder level sees."""
    from mfrl.scene_check import check_scene

    click.echo(check_scene(file))


@scene.command("show")
@click.argument("file", type=click.Path(path_type=Path))
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=Path("."),
    show_default=True,
    help="Directory for the PNGs.",
)
def scene_show(file: Path, out: Path) -> None:
    """Render the scene offscreen: top-down per ladder level, and a perspective view."""
    from mfrl.render import render_scene

    for path in render_scene(file, out):
        click.echo(str(path))


# Commands defined in their own modules are added here, one line each.
main.add_command(__import__("mfrl.cli_sweep", fromlist=["sweep"]).sweep)
main.add_command(__import__("mfrl.cli_gpq", fromlist=["gpq"]).gpq)
main.add_command(__import__("mfrl.cli_mavlink", fromlist=["sitl"]).sitl)
main.add_command(__import__("mfrl.cli_mavlink", fromlist=["fly"]).fly)


if __name__ == "__main__":  # pragma: no cover
    main()
