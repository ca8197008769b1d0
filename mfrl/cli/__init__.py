"""The ``mfrl`` command line: one module per command group, gathered here under :func:`main`.

* :mod:`mfrl.cli.run`: ``mfrl run``;
* :mod:`mfrl.cli.scene`: ``mfrl scene check``, ``mfrl scene show``, ``mfrl scene generate``;
* :mod:`mfrl.cli.sweep`: ``mfrl sweep``;
* :mod:`mfrl.cli.mavlink`: ``mfrl sitl``, ``mfrl fly``;
* :mod:`mfrl.cli.gpq`: ``mfrl gpq``.

The command modules import none of each other and not this package; each imports what its
command runs only when the command runs, so ``mfrl --help`` stays fast.
"""

from __future__ import annotations

import sys

import click

from mfrl.cli.gpq import gpq
from mfrl.cli.mavlink import fly, sitl
from mfrl.cli.run import run
from mfrl.cli.scene import scene
from mfrl.cli.sweep import sweep
from mfrl.errors import MfrlError

__all__ = ["main"]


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


for _command in (run, scene, sweep, gpq, sitl, fly):
    main.add_command(_command)
