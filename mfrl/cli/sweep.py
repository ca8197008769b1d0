"""``mfrl sweep``: run a sweep file on local processes or a Ray cluster (docs/sweeps.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from mfrl.errors import MfrlError


@click.command("sweep")
@click.argument("sweep_file", type=click.Path(path_type=Path))
@click.option(
    "--out",
    type=click.Path(path_type=Path, file_okay=False),
    help="Sweep directory (default: sweeps/NAME). Finished runs in it are skipped.",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Runs at once on this machine (default: the number of CPUs; with --ray local, its CPUs).",
)
@click.option(
    "--ray",
    "ray_address",
    metavar="ADDRESS",
    help="Run on Ray: 'local' starts a local instance; otherwise a cluster address ('auto').",
)
@click.option(
    "--only",
    "only",
    multiple=True,
    metavar="PATTERN",
    help="Run only the runs whose id matches this shell pattern (repeatable): a slice.",
)
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--no-plots", is_flag=True, help="Write the table only.")
@click.option(
    "--table-only", is_flag=True, help="Run nothing: the table and plots of the finished runs."
)
def sweep(sweep_file, out, workers, ray_address, only, quiet, no_plots, table_only) -> None:
    """Run every combination of a sweep file's agents, varied parameters and seeds."""
    import os

    from mfrl.sweep import load_sweep, run_sweep, selected

    spec = load_sweep(sweep_file)
    out = out or Path("sweeps") / spec.name
    workers = workers or os.cpu_count() or 1
    click.echo(f"sweep {spec.name}: {spec.n_runs} runs -> {out}")
    if only:
        picked = sum(selected(r.id, only) for r in spec.runs())
        if not picked:
            raise MfrlError(f"--only {' '.join(only)}: no run id of {spec.name} matches")
        click.echo(f"--only: {picked} of them")
    try:
        result = run_sweep(
            spec,
            out,
            workers=workers,
            ray_address=ray_address,
            progress=not quiet,
            plots=not no_plots,
            run=not table_only,
            only=only,
        )
    except KeyboardInterrupt:
        click.secho(
            "interrupted: queued runs cancelled, running runs stopped; "
            "start the sweep again to resume them",
            fg="red",
            err=True,
        )
        sys.exit(130)
    minutes = result.seconds / 60
    rate = result.ran / minutes if minutes > 0 else float("nan")
    click.echo(
        f"ran {result.ran}, skipped {result.skipped} finished, failed {len(result.failed)} "
        f"in {result.seconds:.1f} s ({rate:.1f} runs/min)"
    )
    if table_only:
        click.echo(f"table of {len(result.rows)} finished runs of {spec.n_runs}")
    if result.stats:
        click.echo("IQM [95% CI] over seeds x worlds (stratified bootstrap):")
        click.echo(result.stats)
    if result.improvement:
        click.echo("probability of improvement over seeds x worlds (stratified bootstrap 95% CI):")
        click.echo(result.improvement)
    for path in result.files:
        click.echo(str(path))
    if result.failed:
        for run, error in result.failed.items():
            click.secho(f"failed {run}: {error}", fg="red", err=True)
        raise MfrlError(f"{len(result.failed)} runs failed; start the sweep again to retry them")
