"""Batch GPQ against Q-learning over seeds (benchmarks/README.md, "Batch GPQ").

    .venv/bin/python benchmarks/gpq_study.py --part main --seeds 10     # the headline numbers
    .venv/bin/python benchmarks/gpq_study.py --part model --seeds 10    # joint GP or one per action
    .venv/bin/python benchmarks/gpq_study.py --part qbins --seeds 10    # Q-learning, coarser table
    .venv/bin/python benchmarks/gpq_study.py --part beams3 --seeds 10   # the thesis's 3 beams
    .venv/bin/python benchmarks/gpq_study.py --part main --report       # aggregate saved seeds

Each seed's result is written to ``benchmarks/results/gpq_study/<part>/<variant>-seed<N>.json``
as soon as it is done (a rerun skips seeds already there); ``--report`` prints medians over the
seeds found and writes ``benchmarks/results/gpq_study_<part>.json``.

Parts (all with the default config of ``mfrl gpq`` unless named):

* ``main``: ``mfrl gpq``'s whole pipeline per seed (2-D training of both learners, MuJoCo in still
  air and in wind, GPQ-MFRL against GPQ in the top rung alone), plus the MuJoCo flights without
  learning there (``mujoco/frozen``, ``mujoco-wind/frozen``: the pure transfer).
* ``model``: 2-D training and MuJoCo transfer with ``gpq.model = "joint"`` (600 inducing
  points) and ``"per_action"`` (200 for each of the three GPs).
* ``qbins``: the same with ``qlearning.bins = 4`` (a 4^5 = 1024-state table instead of 20^5).
* ``beams3``: the thesis's 3 beams (``THESIS_BEAMS_DEG``) instead of 5, with Q-learning tables
  of 20 levels (``bins20``: 20^3 = 8000 states) and 4 levels (``bins4``: 4^3 = 64 states); 2-D
  training and MuJoCo transfer as in ``qbins``. GPQ does not depend on ``qlearning.bins``, so
  both variants' GPQ runs of a seed are the same run.
* ``topinit``: GPQ in the top rung alone (the GPQ-MFRL baseline) with a training phase of 100 or
  200 random actions instead of 400.
* ``mfrlpsi``: GPQ-MFRL alone with ``(psi, Psi)`` = (0.5, 2.0) and (0.3, 1.0) instead of
  (0.3, 2.0).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

# One BLAS thread, as importing mfrl sets (numpy must not load first with more).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from mfrl.gpq.config import GPQRunConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SIMS = ("2d", "mujoco", "mujoco-wind", "mujoco/frozen", "mujoco-wind/frozen")
#: Thesis section 3.4 ("we use 3 lasers on the robot"); it gives no angles, so these are the
#: forward beam and the two at 45 degrees either side, the middle three of the default five.
THESIS_BEAMS_DEG = [45.0, 0.0, -45.0]


def variants(part: str) -> dict[str, GPQRunConfig]:
    base = GPQRunConfig()
    if part == "main":
        return {"default": base}
    if part == "model":  # the same number of inducing points in all: 600
        return {
            m: replace(base, gpq=replace(base.gpq, model=m, n_inducing=k), run_mfrl=False)
            for m, k in (("joint", 600), ("per_action", 200))
        }
    if part == "qbins":
        return {"bins4": replace(base, qlearning=replace(base.qlearning, bins=4), run_mfrl=False)}
    if part == "beams3":
        task = replace(base.task, sensor=replace(base.task.sensor, angles_deg=THESIS_BEAMS_DEG))
        three = replace(base, task=task, run_mfrl=False)
        return {
            f"bins{b}": replace(three, qlearning=replace(three.qlearning, bins=b)) for b in (20, 4)
        }
    if part == "mfrlpsi":
        return {
            f"psi{psi}_Psi{Psi}": replace(base, mfrl=replace(base.mfrl, psi=psi, Psi=Psi))
            for psi, Psi in ((0.5, 2.0), (0.3, 1.0))
        }
    if part == "topinit":
        return {
            f"init{k}": replace(base, mfrl=replace(base.mfrl, top_initial_samples=k))
            for k in (100, 200)
        }
    raise SystemExit(f"unknown part {part!r}")


def run_mfrl_only(cfg: GPQRunConfig, seed: int) -> dict:
    """GPQ-MFRL alone, as ``compare`` runs it (the ``mfrlpsi`` part)."""
    from mfrl.gpq.mfrl_q import GPQMFRL, build_ladder

    t0 = time.perf_counter()
    agent = GPQMFRL(build_ladder(cfg, seed), cfg.gpq, cfg.mfrl, cfg.task.sensor, seed=seed)
    res = agent.run()
    for key in ("trace", "switch_log", "models"):
        res.pop(key, None)
    return {"gpq_mfrl": res, "wall_s": time.perf_counter() - t0}


def run_top_only(cfg: GPQRunConfig, seed: int) -> dict:
    """GPQ in the top rung alone, as ``compare`` runs it (the ``topinit`` part)."""
    from mfrl.gpq.mfrl_q import build_ladder, top_only

    t0 = time.perf_counter()
    top = build_ladder(cfg, seed)[-1]
    res = top_only(top, cfg.gpq, cfg.mfrl, cfg.task.sensor, seed=seed)
    res.pop("model", None)
    return {"gpq_top_only": res, "wall_s": time.perf_counter() - t0}


def run_seed(cfg: GPQRunConfig, seed: int) -> dict:
    from mfrl.config import resolve_scene
    from mfrl.gpq.mfrl_q import compare
    from mfrl.gpq.runner import train_2d, transfer
    from mfrl.world.scene import load_scene

    t0 = time.perf_counter()
    cfg = replace(cfg, seed=seed)
    res2d, q, ql = train_2d(cfg, seed)
    out: dict = {name: {"2d": res2d[name]} for name in ("gpq", "qlearning")}
    for name in out:
        out[name]["2d"].pop("fits", None)
    scene = load_scene(resolve_scene(cfg.mujoco.scene))
    frozen = replace(cfg, mujoco=replace(cfg.mujoco, learn=False))
    for sim, wind in (("mujoco", False), ("mujoco-wind", True)):
        res = transfer(cfg, seed, q, ql, scene, wind=wind)
        for name in out:
            out[name][sim] = res[name]
        if cfg.run_mfrl:  # the main part: also the pure transfer, without learning in MuJoCo
            res = transfer(frozen, seed, q, ql, scene, wind=wind)
            for name in out:
                out[name][f"{sim}/frozen"] = res[name]
    if cfg.run_mfrl:
        mf = compare(cfg, seed)
        for key in ("trace", "switch_log", "models"):
            mf["gpq_mfrl"].pop(key, None)
        mf["gpq_top_only"].pop("model", None)
        out["mfrl"] = mf
    out["wall_s"] = time.perf_counter() - t0
    return out


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def report(part: str) -> dict:
    folder = RESULTS / "gpq_study" / part
    table: dict = {}
    for variant in variants(part):
        runs = [json.loads(p.read_text()) for p in sorted(folder.glob(f"{variant}-seed*.json"))]
        if not runs:
            continue
        row: dict = {"seeds": len(runs)}
        if part == "mfrlpsi":
            mf = [r["gpq_mfrl"] for r in runs]
            row["median_top_samples"] = _median(m["top_samples"] for m in mf)
            row["median_top_crashes"] = _median(m["crashes_per_rung"][-1] for m in mf)
            row["median_samples_per_rung"] = np.median(
                [m["samples_per_rung"] for m in mf], axis=0
            ).tolist()
            row["converged"] = sum(m["converged"] for m in mf)
            row["top_samples"] = [m["top_samples"] for m in mf]
            table[variant] = row
            continue
        if part == "topinit":
            alone = [r["gpq_top_only"] for r in runs]
            row["median_top_samples"] = _median(a["top_samples"] for a in alone)
            row["median_top_crashes"] = _median(a["crashes"] for a in alone)
            row["converged"] = sum(a["converged"] for a in alone)
            row["top_samples"] = [a["top_samples"] for a in alone]
            table[variant] = row
            continue
        sims = [s for s in SIMS if all(s in r["gpq"] for r in runs)]
        for learner in ("gpq", "qlearning"):
            for sim in sims:
                rs = [r[learner][sim] for r in runs]
                curves = np.array([x["reward_per_epoch"] for x in rs], dtype=float)
                row[f"{learner}/{sim}"] = {
                    "median_reward_per_epoch": np.median(curves, axis=0).round(2).tolist(),
                    "median_mean_reward_per_epoch": float(np.median(curves.mean(axis=1))),
                    "median_crashes_per_100": _median(x["crashes_per_100"] for x in rs),
                    "median_final_reward_per_epoch": _median(
                        x.get("final_reward_per_epoch") for x in rs
                    ),
                    "iqm_ci": {
                        "mean_reward_per_epoch": _iqm_ci(curves.mean(axis=1)),
                        "final_reward_per_epoch": _iqm_ci(
                            [x.get("final_reward_per_epoch") for x in rs]
                        ),
                        "crashes_per_100": _iqm_ci([x["crashes_per_100"] for x in rs]),
                    },
                }
        for sim in sims:
            g = np.array([r["gpq"][sim]["reward_per_epoch"] for r in runs], dtype=float)
            q = np.array([r["qlearning"][sim]["reward_per_epoch"] for r in runs], dtype=float)
            gc = [r["gpq"][sim]["crashes_per_100"] for r in runs]
            qc = [r["qlearning"][sim]["crashes_per_100"] for r in runs]
            half = sum(a <= 0.5 * b for a, b in zip(gc, qc, strict=True))
            row[f"compare/{sim}"] = {
                "epochs_gpq_median_above": int(np.sum(np.median(g, 0) > np.median(q, 0))),
                "epochs": int(g.shape[1]),
                "seeds_gpq_mean_above": int(np.sum(g.mean(1) > q.mean(1))),
                "crash_ratio_of_medians": _ratio(_median(gc), _median(qc)),
                "seeds_crashes_at_most_half": int(half),
                "paired": _paired(g.mean(1), q.mean(1), gc, qc),
            }
        if all("mfrl" in r for r in runs):
            mf = [r["mfrl"] for r in runs]
            row["mfrl"] = {
                "median_top_samples_gpq_mfrl": _median(m["gpq_mfrl"]["top_samples"] for m in mf),
                "median_top_samples_top_only": _median(
                    m["gpq_top_only"]["top_samples"] for m in mf
                ),
                "median_top_crashes_gpq_mfrl": _median(
                    m["gpq_mfrl"]["crashes_per_rung"][-1] for m in mf
                ),
                "median_top_crashes_top_only": _median(m["gpq_top_only"]["crashes"] for m in mf),
                "median_total_samples_gpq_mfrl": _median(
                    m["gpq_mfrl"]["total_samples"] for m in mf
                ),
                "median_samples_per_rung": np.median(
                    [m["gpq_mfrl"]["samples_per_rung"] for m in mf], axis=0
                ).tolist(),
                "converged_gpq_mfrl": sum(m["gpq_mfrl"]["converged"] for m in mf),
                "converged_top_only": sum(m["gpq_top_only"]["converged"] for m in mf),
                "median_top_samples_saved": _median(m["top_samples_saved"] for m in mf),
                "top_samples_saved": [m["top_samples_saved"] for m in mf],
            }
        row["median_wall_s"] = _median(r["wall_s"] for r in runs)
        table[variant] = row
    path = RESULTS / f"gpq_study_{part}.json"
    path.write_text(json.dumps(table, indent=2) + "\n")
    print(json.dumps(table, indent=1))
    return table


def _iqm_ci(values) -> dict | None:
    """IQM over the seeds with a 95% bootstrap interval, and the range (None if any is missing)."""
    from mfrl.evaluation.stats import stratified_bootstrap

    if any(v is None for v in values):
        return None
    v = np.asarray(values, dtype=float)
    ci = stratified_bootstrap([v])
    span = [float(v.min()), float(v.max())]
    return {"iqm": ci.estimate, "ci95": [ci.low, ci.high], "min_max": span}


def _paired(g_mean, q_mean, g_crashes, q_crashes) -> dict:
    """Per-seed GPQ minus Q-learning mean reward per epoch, and GPQ / Q-learning crashes: the
    IQM over the seeds with a 95% bootstrap interval (an interval off 0, or off 1, is a win)."""
    from mfrl.evaluation.stats import paired_ratios, stratified_bootstrap

    diff = stratified_bootstrap([np.asarray(g_mean) - np.asarray(q_mean)])
    ratio = paired_ratios([g_crashes], [q_crashes])
    return {
        "mean_reward_gpq_minus_qlearning": {"iqm": diff.estimate, "ci95": [diff.low, diff.high]},
        "crash_ratio_gpq_over_qlearning": {"iqm": ratio.estimate, "ci95": [ratio.low, ratio.high]},
    }


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or not b:
        return None
    return a / b


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parts = ["main", "model", "qbins", "beams3", "topinit", "mfrlpsi"]
    ap.add_argument("--part", default="main", choices=parts)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--report", action="store_true", help="only aggregate saved results")
    args = ap.parse_args()
    folder = RESULTS / "gpq_study" / args.part
    folder.mkdir(parents=True, exist_ok=True)
    if not args.report:
        for seed in range(args.first_seed, args.first_seed + args.seeds):  # all variants per seed
            for variant, cfg in variants(args.part).items():
                path = folder / f"{variant}-seed{seed}.json"
                if path.exists():
                    continue
                from mfrl.gpq.runner import _jsonable

                run = {"topinit": run_top_only, "mfrlpsi": run_mfrl_only}.get(args.part, run_seed)
                res = run(cfg, seed)
                path.write_text(json.dumps(_jsonable(res)) + "\n")
                print(f"{args.part} {variant} seed {seed}: {res['wall_s']:.0f} s", flush=True)
    report(args.part)


if __name__ == "__main__":
    main()
