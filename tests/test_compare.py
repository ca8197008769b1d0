"""Comparing learners over a sweep's table: performance profiles with bootstrap bands, the
probability of improvement and paired per-seed ratios, checked on hand-built tables whose answers
are known (docs/sweeps.md, "Comparing learners")."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from mfrl.evaluation.compare import (
    M2,
    MAX_TAUS,
    improvement_rows,
    improvement_table,
    profile_rows,
    ratio_rows,
    thresholds,
)
from mfrl.evaluation.metrics import final_score, never_return
from mfrl.evaluation.report import metric_columns
from mfrl.evaluation.stats import (
    paired_ratios,
    performance_profile,
    performance_profile_ci,
    probability_of_improvement_ci,
)
from mfrl.sweep.plots import plot_profiles
from mfrl.sweep.table import write_rows

INF = math.inf


def run(label, world, seed, m2, ret, total=100.0, **extra):
    return {
        "label": label,
        "scene_name": world,
        "seed": seed,
        "m2_top_samples_to_optimal": m2,
        "final_score": ret,
        "m4_total_samples": total,
        **extra,
    }


def dominance_table() -> list[dict]:
    """``a`` needs fewer top-rung samples and earns more than ``b`` on every world and seed;
    ``b`` never gets there on one seed of each world; ``c`` is ``a`` again."""
    rows = []
    for w in ("w1", "w2"):
        for s in range(5):
            rows.append(run("a", w, s, 10.0 + s, 5.0 + s, total=100.0 + s))
            rows.append(run("b", w, s, INF if s == 4 else 50.0 + s, 1.0 + 0.1 * s, 200.0 + 2 * s))
            rows.append(run("c", w, s, 10.0 + s, 5.0 + s, total=100.0 + s))
    return rows


def test_known_dominance_gives_probability_of_improvement_one():
    rows = improvement_rows(dominance_table(), [], reps=300)
    got = {(r["metric"], r["x"], r["y"]): r for r in rows}
    for metric in ("M2 top samples to optimal", "final score"):
        ab = got[(metric, "a", "b")]
        assert (ab["p_x_better"], ab["low"], ab["high"]) == (1.0, 1.0, 1.0)
        assert ab["worlds"] == 2 and ab["runs_x"] == ab["runs_y"] == 10
        bc = got[(metric, "b", "c")]  # the other way round: never better
        assert (bc["p_x_better"], bc["low"], bc["high"]) == (0.0, 0.0, 0.0)
        ac = got[(metric, "a", "c")]  # equal runs: every pair ties, half each way
        assert ac["p_x_better"] == 0.5 and ac["low"] <= 0.5 <= ac["high"]
    assert len(rows) == 2 * 3  # two metrics, three pairs
    printed = improvement_table(rows)[0]
    assert printed["P(x better than y)"] == "1.00 [1.00, 1.00]"


def test_a_never_is_worse_than_any_number_and_ties_with_a_never():
    rows = [run("a", "w", 0, 1e6, 0.0), run("b", "w", 0, INF, 0.0)]
    rows += [run("a", "w", 1, INF, 0.0), run("b", "w", 1, INF, 0.0)]
    (m2,) = [r for r in improvement_rows(rows, [], reps=100) if r["metric"].startswith("M2")]
    # a's 1e6 beats both b runs (2 of 4 pairs), a's never ties both nevers (2 pairs, half each)
    assert m2["p_x_better"] == pytest.approx((2 + 0.5 * 2) / 4)


def test_probability_of_improvement_is_per_world_then_averaged():
    # w1: a always better; w2: a always worse (one run each side): 0.5 whatever the run counts
    rows = [run("a", "w1", s, 1.0, 0.0) for s in range(6)] + [run("b", "w1", 0, 2.0, 0.0)]
    rows += [run("a", "w2", 0, 3.0, 0.0), run("b", "w2", 0, 2.0, 0.0)]
    (m2,) = [r for r in improvement_rows(rows, [], reps=200) if r["metric"].startswith("M2")]
    assert m2["p_x_better"] == 0.5 and m2["worlds"] == 2


def test_profiles_on_a_hand_built_table():
    rows = profile_rows(dominance_table(), [], reps=300)
    m2b = {r["tau"]: r for r in rows if r["metric"].startswith("M2") and r["label"] == "b"}
    assert m2b[0.0]["fraction"] == 0.0
    assert m2b[50.0]["fraction"] == pytest.approx(0.2)  # one of five seeds in each world
    assert m2b[53.0]["fraction"] == pytest.approx(0.8)  # the never stays out for ever
    assert m2b[53.0]["runs"] == 10 and m2b[53.0]["worlds"] == 2
    m2a = {
        r["tau"]: r["fraction"] for r in rows if r["metric"].startswith("M2") and r["label"] == "a"
    }
    assert m2a[14.0] == 1.0 and m2a[12.0] == pytest.approx(0.6)
    ret = {r["tau"]: r for r in rows if r["metric"] == "final score" and r["label"] == "a"}
    assert ret[5.0]["fraction"] == 1.0 and ret[9.0]["fraction"] == pytest.approx(0.2)
    assert ret[1.0]["fraction"] == 1.0  # every threshold of the group, b's included
    for r in rows:
        assert 0.0 <= r["low"] <= r["fraction"] <= r["high"] <= 1.0
    # a deterministic outcome has a degenerate band: all of a's runs reach 14 samples
    assert (m2a[14.0], ret[5.0]["low"], ret[5.0]["high"]) == (1.0, 1.0, 1.0)


def test_profile_bands_cover_and_agree_with_the_definition():
    rng = np.random.default_rng(4)
    strata = [rng.normal(0, 1, 15), rng.normal(1, 1, 15)]
    taus = np.array([-1.1, 0.13, 0.77, 2.3])
    est, lo, hi = performance_profile_ci(strata, taus, at_least=True, reps=1000)
    by_hand = np.mean([[np.mean(g >= t) for t in taus] for g in strata], axis=0)
    np.testing.assert_allclose(est, by_hand)
    assert np.all(lo <= est) and np.all(est <= hi) and np.all(hi - lo < 0.5)
    assert np.all(np.diff(est) <= 0)  # at least tau: falls as tau grows
    np.testing.assert_allclose(
        performance_profile(strata, taus),
        [np.mean([np.mean(g <= t) for g in strata]) for t in taus],
    )


def test_paired_ratios_on_a_hand_built_table():
    rows = []
    for w in ("w1", "w2"):
        for s in range(4):
            rows.append(run("fast", w, s, 10.0 * (s + 1), 0.0, total=100.0 * (s + 1)))
            rows.append(run("slow", w, s, 20.0 * (s + 1), 0.0, total=400.0 * (s + 1)))
    rows.append(run("fast", "w1", 9, 5.0, 0.0))  # no partner: left out
    got = {(r["metric"], r["x"], r["y"]): r for r in ratio_rows(rows, [], reps=200)}
    m2 = got[("M2 top samples to optimal", "fast", "slow")]
    assert (m2["iqm_ratio"], m2["low"], m2["high"], m2["pairs"]) == (0.5, 0.5, 0.5, 8)
    m4 = got[("M4 total samples", "fast", "slow")]
    assert (m4["iqm_ratio"], m4["low"], m4["high"]) == (0.25, 0.25, 0.25)
    assert m2["worlds"] == 2


def test_a_world_where_neither_got_there_has_no_ratio():
    rows = [run("x", "w1", 0, INF, 0.0), run("y", "w1", 0, INF, 0.0)]
    rows += [run("x", "w2", 0, 4.0, 0.0), run("y", "w2", 0, 8.0, 0.0)]
    (m2,) = [r for r in ratio_rows(rows, [], reps=50) if r["metric"].startswith("M2")]
    assert (m2["pairs"], m2["worlds"], m2["iqm_ratio"]) == (1, 1, 0.5)


def test_paired_ratios_of_zeros_and_nevers():
    # 0/0: both at once, 1; never/never: left out; never/2: inf; 4/never: 0
    x = np.array([0.0, INF, INF, 4.0, 3.0, 2.0])
    y = np.array([0.0, INF, 2.0, INF, 3.0, 1.0])
    r = paired_ratios([x], [y], reps=50)
    assert r.n == 5 and r.estimate == pytest.approx((1 + 1 + 2) / 3)  # IQM of 0, 1, 1, 2, inf


def test_groups_compare_within_the_same_varied_values():
    rows = [run("a", "w", s, 1.0, 1.0, **{"agent.psi": p}) for s in range(3) for p in (0.1, 0.2)]
    rows += [run("b", "w", s, 2.0, 0.0, **{"agent.psi": p}) for s in range(3) for p in (0.1, 0.2)]
    rows_ = improvement_rows(rows, ["agent.psi", "scene"], reps=100)
    assert sorted(r["agent.psi"] for r in rows_) == ["0.1", "0.1", "0.2", "0.2"]
    assert all(r["p_x_better"] == 1.0 and r["runs_x"] == 3 for r in rows_)


def test_thresholds_are_the_observed_values_thinned():
    assert list(thresholds([3.0, INF, 1.0, 3.0], M2)) == [0.0, 1.0, 3.0]
    many = thresholds([float(i) for i in range(1000)], M2)
    assert many.size <= MAX_TAUS and many[0] == 0 and many[-1] == 999


def test_the_interval_of_probability_of_improvement_is_a_bootstrap_band():
    rng = np.random.default_rng(0)
    x, y = [rng.normal(0.3, 1, 20)], [rng.normal(0, 1, 20)]
    ci = probability_of_improvement_ci(x, y, reps=2000)
    assert ci.low < ci.estimate < ci.high and ci.low >= 0.0 and ci.high <= 1.0
    assert ci == probability_of_improvement_ci(x, y, reps=2000)  # seeded


def test_the_files_and_the_plot(tmp_path):
    table = dominance_table()
    profiles = profile_rows(table, [], reps=100)
    path = write_rows(profiles, tmp_path / "profiles.csv")
    with open(path, newline="") as fh:
        back = list(csv.DictReader(fh))
    assert len(back) == len(profiles)
    assert set(back[0]) == {"metric", "label", "tau", "fraction", "low", "high", "runs", "worlds"}
    drawn = plot_profiles(profiles, tmp_path / "plots", [])
    assert drawn is not None and drawn.name == "profiles.png" and drawn.stat().st_size > 0
    assert plot_profiles([], tmp_path / "plots", []) is None


def test_the_final_score_puts_every_world_on_one_scale():
    never = never_return(-1.0, 0.99, 400)
    assert never == pytest.approx(-(1 - 0.99**400) / 0.01) and -99 < never < -98
    assert final_score(19.0, 19.0, never) == 1.0 and final_score(never, 19.0, never) == 0.0
    assert final_score(-200.0, 19.0, never) < 0  # collisions score below wandering
    assert final_score(1.0, never, never) is None
    summary = {
        "scene": "/x/suite/maze_11x11_shortcuts_s1.xml",
        "eval": {"mean_discounted_return": 0.0},
        "metrics": {"optimal_return": 10.0, "never_return": -10.0, "to_optimal": None},
    }
    cols = metric_columns(summary)
    assert cols["final_score"] == 0.5 and cols["never_return"] == -10.0
    assert cols["scene_name"] == "maze_11x11_shortcuts_s1"
