"""The suite study's report tables (benchmarks/README.md), from a finished sweep's results.csv.

    python benchmarks/studies/suite_report.py SWEEP_DIR [--single gp-single] > report.md

Markdown, every number an IQM with a 95 % stratified bootstrap interval over seeds x worlds
(mfrl.evaluation.stats), unless it is a count:

1. per learner: runs; converged with final success >= 0.95; the learner's own stopping rule
   declared convergence with a failing policy (M5 false convergence); M2 never; M2; M3 top-rung
   collisions and regret; M4 total samples and cost-weighted at 1:10:100 and 1:100:10^4; the
   final policy's score (1 optimal, 0 wandering to the step limit);
2. the same M2 and final score by what the lower rung shows (none, shortcuts, walls, both: the
   suite's ``--mislead``, read from the world's name);
3. the probability of improvement of every learner over every other (M2, final score);
4. per world: converged runs and M2 per learner, and each multi-fidelity learner's paired
   per-seed M2 ratio to the single-rung learner.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from learner_targets import interval, load, num, ok, paired

from mfrl.evaluation.stats import probability_of_improvement_ci

M2, SCORE = "m2_top_samples_to_optimal", "final_score"
MISLEAD = ("none", "shortcuts", "walls", "both")


def mislead(world: str) -> str:
    """The suite's ``--mislead`` of a world, from its name (``maze_11x11_walls_s1``)."""
    return next((m for m in MISLEAD if f"_{m}_" in world), "other")


def overall(data: dict, labels: list[str], worlds: list[str]) -> None:
    print(
        "| learner | runs | converged, success >= 0.95 | false convergence (M5) | M2 never | "
        "M2 top samples | M3 collisions | M3 regret | M4 total samples | M4 cost 1:10:100 | "
        "M4 cost 1:100:10^4 | final score |"
    )
    print("|---|---:|---:|---:|---:|---|---|---|---|---|---|---|")
    for label in labels:
        runs = data[label]
        rows = [r for w in worlds for r in runs.get(w, {}).values()]
        false_conv = sum(r.get("m5_false_convergence", "").lower() == "true" for r in rows)
        never = sum(not math.isfinite(num(r, M2)) for r in rows)
        cells = [
            interval(runs, worlds, k)
            for k in (
                M2,
                "m3_top_collisions",
                "m3_top_regret",
                "m4_total_samples",
                "m4_cost_ratio_10",
                "m4_cost_ratio_100",
                SCORE,
            )
        ]
        good = sum(ok(r) for r in rows)
        print(
            f"| {label} | {len(rows)} | {good} | {false_conv} | {never} | "
            + " | ".join(str(c) for c in cells)
            + " |"
        )


def by_mislead(data: dict, labels: list[str], worlds: list[str]) -> None:
    groups = [m for m in MISLEAD if any(mislead(w) == m for w in worlds)]
    print("| lower rung shows | worlds | learner | converged, success >= 0.95 | M2 | final score |")
    print("|---|---:|---|---:|---|---|")
    for m in groups:
        ws = [w for w in worlds if mislead(w) == m]
        for label in labels:
            runs = data[label]
            rows = [r for w in ws for r in runs.get(w, {}).values()]
            good = sum(ok(r) for r in rows)
            print(
                f"| {m} | {len(ws)} | {label} | {good} / {len(rows)} | "
                f"{interval(runs, ws, M2)} | {interval(runs, ws, SCORE)} |"
            )


def improvement(data: dict, labels: list[str], worlds: list[str]) -> None:
    print("| metric | x | y | P(x better than y) |")
    print("|---|---|---|---|")
    for key, sign, name in ((M2, -1.0, "M2 (fewer is better)"), (SCORE, 1.0, "final score")):
        for i, x in enumerate(labels):
            for y in labels[i + 1 :]:
                sx = [[sign * num(r, key) for r in data[x].get(w, {}).values()] for w in worlds]
                sy = [[sign * num(r, key) for r in data[y].get(w, {}).values()] for w in worlds]
                print(f"| {name} | {x} | {y} | {probability_of_improvement_ci(sx, sy)} |")


def per_world(data: dict, labels: list[str], worlds: list[str], single: str) -> None:
    multi = [x for x in labels if x != single and single in data]
    head = " | ".join(f"{x}: converged, M2" for x in labels)
    ratios = " | ".join(f"M2 {x} / {single} (paired)" for x in multi)
    print(f"| world | {head} | {ratios} |")
    print("|---|" + "---|" * (len(labels) + len(multi)))
    for w in worlds:
        cells = []
        for label in labels:
            rows = list(data[label].get(w, {}).values())
            m2 = interval(data[label], [w], M2)
            cells.append(f"{sum(ok(r) for r in rows)}/{len(rows)}, {m2}")
        cells += [str(paired(data[x], data[single], [w], M2)) for x in multi]
        print(f"| {w} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--single", default="gp-single", help="the single-rung reference learner")
    args = ap.parse_args()
    data = load(args.sweep)
    labels = sorted(data)
    worlds = sorted({w for label in data.values() for w in label})
    n = sum(len(seeds) for label in data.values() for seeds in label.values())
    print(f"{n} runs, {len(labels)} learners, {len(worlds)} worlds ({args.sweep})\n")
    for title, table in (
        ("Over all worlds and seeds", lambda: overall(data, labels, worlds)),
        ("By what the lower rung shows", lambda: by_mislead(data, labels, worlds)),
        ("Probability of improvement", lambda: improvement(data, labels, worlds)),
        ("World by world", lambda: per_world(data, labels, worlds, args.single)),
    ):
        print(f"#### {title}\n")
        table()
        print()


if __name__ == "__main__":
    main()
