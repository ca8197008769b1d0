"""``mfrl scene check`` (validate a scene, what each level sees), ``show`` and ``generate``."""

from __future__ import annotations

from pathlib import Path

import click

from mfrl.world_gen import KINDS, MISLEADS

__all__ = ["scene"]


@click.group()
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
