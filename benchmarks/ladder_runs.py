"""`mfrl run` over seeds: convergence, samples per rung, evaluation, wall time (median).

    python benchmarks/ladder_runs.py --ladder grid,grid --seeds 0-4 [--json]
    python benchmarks/ladder_runs.py --seeds 0-4            # the default ladder

Each seed is a full run in a temporary directory (learning, 20 evaluation episodes, plots).
Targets: grid,grid converges in under 60 s with success >= 0.95 and path ratio <= 1.2;
the default ladder converges in under 5 minutes with success >= 0.95 in mujoco-wind and path
ratio <= 1.3 (medians over seeds 0-4).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from mfrl.config import load_config
from mfrl.run import execute, prepare


def seeds(spec: str) -> list[int]:
    if "-" in spec:
        lo, hi = spec.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in spec.split(",")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--ladder", default=None, help="rung names (default: the config default)")
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds(args.seeds):
            cfg, run_dir = prepare(
                load_config(ladder=args.ladder, seed=seed), Path(tmp) / f"s{seed}"
            )
            s = execute(cfg, run_dir)
            rows.append(
                {
                    "seed": seed,
                    "converged": s["converged"],
                    "samples_per_rung": s["samples_per_rung"],
                    "top_rung_samples": s["top_rung_samples"],
                    "switches": s["switches"],
                    "success_rate": s["eval"]["success_rate"],
                    "path_ratio": s["eval"]["path_ratio"],
                    "wall_s": s["wall_s"],
                }
            )
    med = {
        k: statistics.median(r[k] for r in rows if r[k] is not None)
        for k in ("top_rung_samples", "switches", "success_rate", "path_ratio", "wall_s")
    }
    out = {"ladder": cfg.ladder, "runs": rows, "median": med}
    if args.json:
        print(json.dumps(out))
        return
    print(f"ladder {','.join(cfg.ladder)}")
    print("seed  converged  samples per rung      switches  success  path ratio  wall s")
    for r in rows:
        print(
            f"{r['seed']:4d}  {r['converged']!s:9s}  {r['samples_per_rung']!s:20s}  "
            f"{r['switches']:8d}  {r['success_rate']:7.2f}  {r['path_ratio'] or float('nan'):10.2f}"
            f"  {r['wall_s']:6.1f}"
        )
    print(
        f"median: top-rung samples {med['top_rung_samples']}, success {med['success_rate']:.2f},"
        f" path ratio {med['path_ratio']:.2f}, wall {med['wall_s']:.1f} s"
    )


if __name__ == "__main__":
    main()
