"""A learner against the baselines, world by world, from a finished sweep's results.csv.

    python benchmarks/studies/learner_targets.py SWEEP_DIR [--learner ar-mfrl]
        [--single gp-single] [--rmax rmax-mfrl]

Prints a markdown table per world and one over all worlds: runs, converged with final success
>= 0.95, M2 (top-rung samples until the evaluated return stays within epsilon of the optimum;
never = inf), M3 top-rung collisions, M4 cost-weighted samples (1:10:100), each as an IQM with a
95 % stratified bootstrap interval over seeds (x worlds), and the paired per-seed M2 ratio of the
learner to the single-rung GP learner. Then the targets, each marked met or missed:

- the learner converges with final success >= 0.95 in every run;
- M2 IQM at most 0.5x the single-rung learner's and at most 0.25x R-max MFRL's;
- on every world the paired M2 ratio's upper bound is below 1;
- M4 IQM at most the single-rung learner's; M3 IQM at most half of it.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path

from mfrl.evaluation.stats import Interval, iqm, paired_ratios, stratified_bootstrap

SUCCESS = 0.95


def load(sweep: Path) -> dict[str, dict[str, dict[int, dict[str, float]]]]:
    """``label -> world -> seed -> row`` of the sweep's results.csv."""
    out: dict[str, dict[str, dict[int, dict[str, float]]]] = defaultdict(lambda: defaultdict(dict))
    with open(sweep / "results.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            out[row["label"]][row["scene_name"]][int(row["seed"])] = row  # type: ignore[assignment]
    return out


def num(row: dict, key: str) -> float:
    v = row.get(key, "")
    return float(v) if v not in ("", None) else math.nan


def ok(row: dict) -> bool:
    return row["converged"].lower() == "true" and num(row, "eval_success_rate") >= SUCCESS


def strata(runs: dict, worlds: list[str], key: str) -> list[list[float]]:
    return [[num(runs[w][s], key) for s in sorted(runs[w])] for w in worlds if w in runs]


def paired(a: dict, b: dict, worlds: list[str], key: str) -> Interval:
    xs, ys = [], []
    for w in worlds:
        seeds = sorted(set(a.get(w, {})) & set(b.get(w, {})))
        xs.append([num(a[w][s], key) for s in seeds])
        ys.append([num(b[w][s], key) for s in seeds])
    return paired_ratios(xs, ys)


def interval(runs: dict, worlds: list[str], key: str) -> Interval:
    return stratified_bootstrap(strata(runs, worlds, key), iqm)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--learner", default="ar-mfrl")
    ap.add_argument("--single", default="gp-single")
    ap.add_argument("--rmax", default="rmax-mfrl")
    args = ap.parse_args()
    data = load(args.sweep)
    worlds = sorted({w for label in data.values() for w in label})
    labels = [x for x in (args.learner, args.single, args.rmax) if x in data]
    m2, m3, m4 = "m2_top_samples_to_optimal", "m3_top_collisions", "m4_cost_ratio_10"
    print("| world | learner | runs | converged, success >= 0.95 | M2 | M3 | M4 (1:10:100) |")
    print("|---|---|---|---|---|---|---|")
    for w in [*worlds, "all"]:
        ws = worlds if w == "all" else [w]
        for label in labels:
            runs = data[label]
            rows = [r for x in ws for r in runs.get(x, {}).values()]
            good = sum(ok(r) for r in rows)
            print(
                f"| {w} | {label} | {len(rows)} | {good} | {interval(runs, ws, m2)} | "
                f"{interval(runs, ws, m3)} | {interval(runs, ws, m4)} |"
            )
    if args.learner not in data or args.single not in data:
        return
    me, single = data[args.learner], data[args.single]
    print()
    print(f"Paired M2 ratio {args.learner} / {args.single} (IQM [95 % CI]):")
    print()
    uppers = []
    for w in worlds:
        r = paired(me, single, [w], m2)
        uppers.append(r.high)
        print(f"- {w}: {r}")
    print()
    rows = [r for x in worlds for r in me.get(x, {}).values()]
    i_me, i_single = interval(me, worlds, m2), interval(single, worlds, m2)

    def at_most(x: float, y: float) -> bool:
        """``x <= y``, and ``x`` finite: "never" is not at most anything."""
        return math.isfinite(x) and x <= y

    targets = [
        ("converges with success >= 0.95 in every run", all(ok(r) for r in rows)),
        (f"M2 IQM <= 0.5 x {args.single}", at_most(i_me.estimate, 0.5 * i_single.estimate)),
        (
            "paired M2 ratio's upper bound < 1 on every world",
            all(u < 1 for u in uppers),
        ),
        (
            f"M4 IQM <= {args.single}",
            at_most(interval(me, worlds, m4).estimate, interval(single, worlds, m4).estimate),
        ),
        (
            f"M3 IQM <= 0.5 x {args.single}",
            at_most(interval(me, worlds, m3).estimate, 0.5 * interval(single, worlds, m3).estimate),
        ),
    ]
    if args.rmax in data:
        i_rmax = interval(data[args.rmax], worlds, m2)
        met = at_most(i_me.estimate, 0.25 * i_rmax.estimate)
        targets.insert(2, (f"M2 IQM <= 0.25 x {args.rmax}", met))
    print("Targets:")
    print()
    for name, met in targets:
        print(f"- {name}: {'met' if met else 'MISSED'}")


if __name__ == "__main__":
    main()
