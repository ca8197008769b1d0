"""Benchmark sweeps: many runs from one sweep file, on local processes or a Ray cluster.

A sweep file (TOML, docs/sweeps.md) names a base run config, the agents, the parameters to vary
and the seeds; the sweep is every combination of them. Each run gets its own run directory under
``OUT/runs/``; a directory that already holds ``summary.json`` is finished and is skipped when the
sweep is started again (an interrupted one is resumed from its sample log). At the end one table,
one row per run with its parameters and summary figures, is written as ``results.parquet`` and
``results.csv``, with the statistics over seeds x worlds (``stats.csv``, ``profiles.csv``,
``improvement.csv``, ``ratios.csv``), and the plots into ``OUT/plots/``.

The modules, each importing only those after it: ``driver`` (``run_sweep``), the backends
``pool`` and ``ray_backend``, ``runs`` (one run in its directory), ``table`` and ``plots``,
``sweep_file`` (``load_sweep``) and ``spec`` (a sweep's runs and their ids). This package
re-exports their public names.
"""

from mfrl.sweep.driver import PLOTS_DIR, RUNS_DIR, SweepResult, run_sweep, selected
from mfrl.sweep.plots import curve_values, plot_profiles, plot_sweep, quartiles
from mfrl.sweep.pool import die_with_parent, worker_init
from mfrl.sweep.runs import SPEC_FILE, Finished, RunFailedError, check_spec, read_result, run_one
from mfrl.sweep.spec import RunSpec, Sweep, SweepError, flatten, run_id, set_dotted
from mfrl.sweep.sweep_file import SWEEP_KEYS, load_sweep
from mfrl.sweep.table import (
    IMPROVEMENT_FILE,
    PROFILES_FILE,
    RATIOS_FILE,
    RESULTS,
    STATS_FILE,
    read_table,
    table_row,
    write_rows,
    write_stats,
    write_table,
)

__all__ = [
    "IMPROVEMENT_FILE",
    "PLOTS_DIR",
    "PROFILES_FILE",
    "RATIOS_FILE",
    "RESULTS",
    "RUNS_DIR",
    "SPEC_FILE",
    "STATS_FILE",
    "SWEEP_KEYS",
    "Finished",
    "RunFailedError",
    "RunSpec",
    "Sweep",
    "SweepError",
    "SweepResult",
    "check_spec",
    "curve_values",
    "die_with_parent",
    "flatten",
    "load_sweep",
    "plot_profiles",
    "plot_sweep",
    "quartiles",
    "read_result",
    "read_table",
    "run_id",
    "run_one",
    "run_sweep",
    "selected",
    "set_dotted",
    "table_row",
    "worker_init",
    "write_rows",
    "write_stats",
    "write_table",
]
