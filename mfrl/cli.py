"""The ``mfrl`` command line: ``mfrl run``, ``mfrl scene check``."""

from __future__ import annotations

import sys
import warnings
from contextlib import contextmanager
from pathlib import Path

import click

from mfrl.errors import MfrlError
from mfrl.world_gen import KINDS, MISLEADS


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
        cfg, run_dir = prepare(with_connect(cfg, connect), out)
    click.echo(f"run directory: {run_dir}")
    bar = _Progress(cfg, quiet)
    with bar as update, _warnings_as_lines():
        summary = execute(cfg, run_dir, progress=update, replay_progress=bar.replay)
    ev = summary["eval"]
    ratio = "n/a" if ev["path_ratio"] is None else f"{ev['path_ratio']:.2f}"
    click.echo(
        f"converged={summary['converged']} samples={summary['samples_per_rung']} "
        f"switches={summary['switches']} eval: success={ev['success_rate']:.2f} "
        f"path_ratio={ratio} wall={summary['wall_s']:.1f}s"
    )
    click.echo(f"summary: {run_dir / 'summary.json'}")


class _Progress:
    """A rich progress bar over the sample budget: the log being replayed, then the rung,
    samples per rung, switches. Entering it gives the per-sample callback (None if ``quiet``);
    ``replay`` is the replay callback."""

    def __init__(self, cfg, quiet: bool):
        self.cfg = cfg
        self.quiet = quiet
        self.update = None
        self.replay = None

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
        self.update = self._update
        self.replay = self._replay
        return self.update

    def _replay(self, done: int, total: int) -> None:
        self._bar.update(self._task, completed=done, description=f"replaying {total} samples")

    def _update(self, agent) -> None:
        names = self.cfg.ladder
        status = (
            f"rung {agent.d} ({names[agent.d]})  per rung {agent.samples_per_rung}  "
            f"switches {len(agent.switches)}  episodes {agent.episodes}"
        )
        self._bar.update(
            self._task, completed=agent.n_samples, status=status, description="learning"
        )

    def __exit__(self, *exc):
        if not self.quiet:
            self._bar.__exit__(*exc)


@contextmanager
def _warnings_as_lines():
    """Show warnings (e.g. a torn log line dropped) as ``warning: ...`` lines."""

    def show(message, category, filename, lineno, file=None, line=None):
        click.secho(f"warning: {message}", fg="yellow", err=True)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


@main.group()
def scene() -> None:
    """Check, inspect and generate scene files."""


@scene.command("check")
@click.argument("file", type=click.Path(path_type=Path), metavar="FILE|NAME")
def scene_check(file: Path) -> None:
    """Validate a scene and print what each ladder level sees."""
    from mfrl.config import resolve_scene
    from mfrl.scene_check import check_scene

    click.echo(check_scene(resolve_scene(file)))


@scene.command("show")
@click.argument("file", type=click.Path(path_type=Path), metavar="FILE|NAME")
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=Path("."),
    show_default=True,
    help="Directory for the PNGs.",
)
def scene_show(file: Path, out: Path) -> None:
    """Render the scene offscreen: top-down per ladder level, and a perspective view."""
    from mfrl.config import resolve_scene
    from mfrl.render import render_scene

    for path in render_scene(resolve_scene(file), out):
        click.echo(str(path))


@scene.command("generate")
@click.argument("kind", type=click.Choice(KINDS))
@click.option("-s", "--seed", type=click.IntRange(min=0), required=True, help="Random seed.")
@click.option(
    "-S",
    "--size",
    type=(int, int),
    default=(21, 21),
    show_default=True,
    metavar="W H",
    help="Width and height in cells of 1 m, 11 to 31.",
)
@click.option(
    "-m",
    "--mislead",
    type=click.Choice(MISLEADS),
    default="none",
    show_default=True,
    help="How the lower levels differ from the top one (docs/scenes.md).",
)
@click.option("-o", "--out", type=click.Path(path_type=Path, dir_okay=False), required=True)
def scene_generate(kind: str, seed: int, size: tuple[int, int], mislead: str, out: Path) -> None:
    """Write a generated scene: a maze, rooms and doors, a pillar forest or a long corridor."""
    from mfrl.world_gen.generate import generate, save

    click.echo(save(generate(kind, seed, size, mislead), out))


# Commands defined in their own modules are added here, one line each.
main.add_command(__import__("mfrl.cli_sweep", fromlist=["sweep"]).sweep)
main.add_command(__import__("mfrl.cli_gpq", fromlist=["gpq"]).gpq)
main.add_command(__import__("mfrl.cli_mavlink", fromlist=["sitl"]).sitl)
main.add_command(__import__("mfrl.cli_mavlink", fromlist=["fly"]).fly)


if __name__ == "__main__":  # pragma: no cover
    main()
