"""``mfrl scene check`` (validate a scene, what each level sees) and ``mfrl scene show``."""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["scene"]


@click.group()
def scene() -> None:
    """Check and inspect scene files."""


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
