"""``mfrl gpq``: batch GPQ against Q-learning in 2-D and MuJoCo, and GPQ-MFRL (docs/gpq.md)."""

from __future__ import annotations

import time
from pathlib import Path

import click


@click.command("gpq")
@click.option("--config", "config_path", type=click.Path(path_type=Path), help="TOML config.")
@click.option("--seed", type=int, help="Random seed.")
@click.option("--out", type=click.Path(path_type=Path), help="Directory to write.")
@click.option("--quiet", is_flag=True, help="No progress lines.")
def gpq(config_path: Path | None, seed: int | None, out: Path | None, quiet: bool) -> None:
    """Train batch GPQ and Q-learning on obstacle avoidance, fly both in MuJoCo, run GPQ-MFRL."""
    from mfrl.gpq.config import load_gpq_config
    from mfrl.gpq.runner import SUMMARY_FILE, run_gpq

    cfg = load_gpq_config(config_path, seed=seed)
    out = out or Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-gpq-s{cfg.seed}"
    click.echo(f"output directory: {out}")
    summary = run_gpq(cfg, out, progress=(lambda m: None) if quiet else click.echo)
    for name in ("gpq", "qlearning"):
        parts = []
        for sim, r in summary[name].items():
            reward = r.get("final_reward_per_epoch", _mean(r["reward_per_epoch"]))
            parts.append(f"{sim} reward/epoch {reward:.1f} crashes/100 {r['crashes_per_100']:.1f}")
        click.echo(f"{name:9s} " + "; ".join(parts))
    mf = summary.get("mfrl")
    if mf:
        g, t = mf["gpq_mfrl"], mf["gpq_top_only"]
        click.echo(
            f"gpq-mfrl  top-rung samples {g['top_samples']} (converged {g['converged']}) vs "
            f"top only {t['top_samples']} (converged {t['converged']}); "
            f"samples per rung {g['samples_per_rung']}"
        )
    click.echo(f"summary: {out / SUMMARY_FILE} ({summary['wall_s']:.0f} s)")


def _mean(values: list[float]) -> float:
    return sum(values) / len(values) if values else 0.0
