"""An ablation sweep against its reference runs, on the same worlds and seeds.

    python benchmarks/studies/ablation_report.py ABLATION_SWEEP REFERENCE_SWEEP

Each ablated learner (a label of ABLATION_SWEEP, e.g. ``gp-mfrl zero prior``) is compared with
the reference sweep's runs of the same learner (its ``agent`` column, e.g. ``gp-mfrl``) on the
(world, seed) pairs both hold. Markdown: runs; converged with final success >= 0.95; M2 never;
M2 and the final score as IQMs with 95 % stratified bootstrap intervals over seeds x worlds; the
probability that the ablated run scores better than the reference run (final score) and the
paired per-seed M2 ratio ablated / reference.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from learner_targets import interval, load, num, ok, paired

from mfrl.evaluation.stats import probability_of_improvement_ci

M2, SCORE = "m2_top_samples_to_optimal", "final_score"


def matched(ablated: dict, reference: dict) -> tuple[dict, dict]:
    """Both runs' rows restricted to the (world, seed) pairs both hold."""
    a, r = {}, {}
    for w in sorted(set(ablated) & set(reference)):
        seeds = sorted(set(ablated[w]) & set(reference[w]))
        if seeds:
            a[w] = {s: ablated[w][s] for s in seeds}
            r[w] = {s: reference[w][s] for s in seeds}
    return a, r


def row(label: str, runs: dict) -> str:
    worlds = sorted(runs)
    rows = [x for w in worlds for x in runs[w].values()]
    never = sum(not math.isfinite(num(x, M2)) for x in rows)
    good = sum(ok(x) for x in rows)
    m2, score = interval(runs, worlds, M2), interval(runs, worlds, SCORE)
    return f"| {label} | {len(rows)} | {good} | {never} | {m2} | {score} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ablation", type=Path)
    ap.add_argument("reference", type=Path)
    args = ap.parse_args()
    abl, ref = load(args.ablation), load(args.reference)
    print("| learner | runs | converged, success >= 0.95 | M2 never | M2 top samples | final score")
    print("|---|---:|---:|---:|---|---|")
    pairs = []
    for label in sorted(abl):
        agent = next(iter(next(iter(abl[label].values())).values()))["agent"]
        if agent not in ref:
            continue
        a, r = matched(abl[label], ref[agent])
        if not a:
            continue
        print(row(label, a))
        print(row(f"{agent} (reference, same seeds)", r))
        pairs.append((label, agent, a, r))
    print()
    print("| ablated vs reference | worlds | P(ablated better), final score | M2 ablated / ref. |")
    print("|---|---:|---|---|")
    for label, agent, a, r in pairs:
        worlds = sorted(a)
        sx = [[num(x, SCORE) for x in a[w].values()] for w in worlds]
        sy = [[num(x, SCORE) for x in r[w].values()] for w in worlds]
        p = probability_of_improvement_ci(sx, sy)
        ratio = paired(a, r, worlds, M2)
        print(f"| {label} vs {agent} | {len(worlds)} | {p} | {ratio} |")


if __name__ == "__main__":
    main()
