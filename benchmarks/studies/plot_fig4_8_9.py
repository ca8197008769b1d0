"""Thesis Figs. 4.8 and 4.9 from a sweep of fig4_8_9.toml: total samples, top-rung samples and
the top rung's share against the grid rung's noise (median and IQR over seeds); gp-single (top
rung only) is the reference line, from this sweep or from ``--reference``.

    python benchmarks/studies/plot_fig4_8_9.py SWEEP_DIR [--tag grid] [--reference SWEEP_DIR]
        [--label gp-mfrl] [--reference-label gp-single]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from common import RESULTS, fmt_q, load, markdown

from mfrl.sweep import quartiles

KEY = "rungs.0.noise"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("sweep_dir", type=Path)
    ap.add_argument("--tag", default="grid")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument(
        "--reference", type=Path, help="another sweep whose gp-single runs give the reference"
    )
    ap.add_argument("--label", default="gp-mfrl", help="the sweep's label to plot")
    ap.add_argument("--reference-label", default="gp-single")
    args = ap.parse_args()
    rows, _ = load(args.sweep_dir)
    args.out.mkdir(parents=True, exist_ok=True)
    noises = sorted({r[KEY] for r in rows})
    mf = [r for r in rows if r["label"] == args.label]
    if not mf:
        raise SystemExit(f"{args.sweep_dir}: no runs labelled {args.label!r}")
    ref_rows = load(args.reference)[0] if args.reference else rows
    ref = [r for r in ref_rows if r["label"] == args.reference_label]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    cols = [
        ("total_samples", "total samples (Fig. 4.8)"),
        ("top_rung_samples", "top-rung samples"),
        ("top_share", "top-rung share of samples (Fig. 4.9)"),
    ]
    for ax, (col, title) in zip(axes, cols, strict=True):
        q = [quartiles(r[col] for r in mf if r[KEY] == x) for x in noises]
        med, lo, hi = (np.array([t[i] for t in q]) for i in range(3))
        ax.plot(noises, med, marker="o", label=args.label)
        ax.fill_between(noises, lo, hi, alpha=0.2)
        if ref and col != "top_share":
            m = quartiles(r[col] for r in ref)[0]
            name = f"{args.reference_label} (top rung only): {m:.0f}"
            ax.axhline(m, color="k", ls="--", lw=1, label=name)
        ax.set_xlabel("noise of the grid rung (sigma, m)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{rows[0]['rungs']}: median and IQR over {len(mf) // len(noises)} seeds")
    png = args.out / f"fig4_8_9_{args.tag}.png"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    table = []
    for x in noises:
        sel = [r for r in mf if r[KEY] == x]
        table.append(
            [
                x,
                len(sel),
                fmt_q(r["total_samples"] for r in sel),
                fmt_q(r["top_rung_samples"] for r in sel),
                fmt_q((r["top_share"] for r in sel), 2),
                fmt_q((r["eval_success_rate"] for r in sel), 2),
            ]
        )
    if ref:
        table.append(
            [
                f"{args.reference_label} (no lower rung)",
                len(ref),
                fmt_q(r["total_samples"] for r in ref),
                fmt_q(r["top_rung_samples"] for r in ref),
                "1",
                fmt_q((r["eval_success_rate"] for r in ref), 2),
            ]
        )
    header = ["grid noise", "runs", "total samples", "top-rung samples", "top share"]
    header.append("eval success")
    text = markdown(header, table) + "\n"
    (args.out / f"fig4_8_9_{args.tag}.md").write_text(text)
    print(text)
    print(png)


if __name__ == "__main__":
    main()
