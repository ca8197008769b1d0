"""The evaluation protocol: its schedule, per-run seeds, exploitation policies, the metrics
M1-M5 in summary.json and the sweep table, seeded tie-breaking, R-max's m per rung."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mfrl.agents import make_agent
from mfrl.config import ConfigError, load_config
from mfrl.evaluation.metrics import optimal_values, to_optimal, true_model
from mfrl.evaluation.report import iqm_table, metric_columns
from mfrl.evaluation.rollouts import episode_seeds
from mfrl.evaluation.schedule import Schedule
from mfrl.ladder import Ladder, make_rung
from mfrl.planning import greedy
from mfrl.run import execute, prepare, resolve_config
from mfrl.world.scene import load_scene
from scenes import TINY


def write_scene(tmp_path):
    path = tmp_path / "tiny.xml"
    path.write_text(TINY)
    return path


def test_protocol_schedule():
    s = Schedule("protocol", dense=50, per_decade=10)
    pts = s.points(1000)
    assert pts[:51] == list(range(51))
    later = pts[51:]
    assert later == sorted(set(later)) and later[0] > 50 and later[-1] <= 1000
    ratios = np.diff(np.log10(later))
    assert np.allclose(ratios, 0.1, atol=0.02)  # ten a decade
    assert Schedule("every", every=5).points(20) == [5, 10, 15, 20]


def test_evaluation_seeds_are_drawn_per_run():
    a, b = episode_seeds(7, 0, 20), episode_seeds(7, 1, 20)
    assert len(set(a)) == 20 and a != b
    assert episode_seeds(7, 0, 20) == a
    assert episode_seeds(7, 0, 20, stream=1) != a


def _cfg(tmp_path, agent, seed=0, **eval_keys):
    eval_keys = {
        "curve": "protocol",
        "protocol_episodes": 20,
        "curve_max_steps": 30,
        "curve_dense": 10,
        "curve_per_decade": 4,
        "episodes": 20,
        **eval_keys,
    }
    lines = "\n".join(f"{k} = {json.dumps(v)}" for k, v in eval_keys.items())
    path = tmp_path / f"{agent}{seed}.toml"
    path.write_text(
        f'scene = "{write_scene(tmp_path)}"\nladder = ["grid", "grid"]\nseed = {seed}\n'
        f"max_samples = {400 if agent == 'qlearning' else 1500}\n"
        f'[agent]\nname = "{agent}"\n[eval]\n{lines}\n'
    )
    return load_config(path)


@pytest.mark.parametrize("agent", ["gp-mfrl", "rmax-mfrl", "qlearning"])
def test_protocol_run_writes_curve_and_metrics(tmp_path, agent):
    cfg, out = prepare(_cfg(tmp_path, agent), tmp_path / "run")
    s = execute(cfg, out, plots=False)
    points = [json.loads(x) for x in (out / "curve.jsonl").read_text().splitlines()]
    assert points[0]["top_samples"] == 0 and points[0]["total_samples"] == 0
    assert all(p["episodes"] == 20 for p in points)
    assert all("start_value" in p for p in points)
    tops = [p["top_samples"] for p in points if not p.get("final")]
    assert tops == sorted(tops)
    assert s["curve"]["schedule"] == "protocol" and s["curve"]["max_steps"] == 30
    m = s["metrics"]
    assert math.isfinite(m["optimal_return"])
    assert m["reached_optimal"] in (True, False)
    assert m["to_optimal"] is None or m["to_optimal"]["top_samples"] <= s["top_rung_samples"]
    assert m["samples"]["total"] == s["total_samples"]
    n = s["samples_per_rung"]
    assert m["samples"]["cost_ratio_10"] == n[0] + 10 * n[1]
    assert m["samples"]["cost_ratio_100"] == n[0] + 100 * n[1]
    assert m["top_rung_learning"]["samples"] == s["top_rung_samples"]
    assert m["top_rung_learning"]["regret"] >= -1e-6
    own = m["own_stop"]
    assert "own stopping rule" in own["label"]
    assert own["false_convergence"] == (s["converged"] and s["eval"]["success_rate"] < 0.95)
    cols = metric_columns(s)
    assert cols["m4_total_samples"] == s["total_samples"]
    never = m["to_optimal"] is None
    assert math.isinf(cols["m2_top_samples_to_optimal"]) == never


def test_multi_fidelity_curve_has_a_point_at_zero_in_the_top_rung(tmp_path):
    cfg, out = prepare(_cfg(tmp_path, "gp-mfrl"), tmp_path / "run")
    execute(cfg, out, plots=False)
    points = [json.loads(x) for x in (out / "curve.jsonl").read_text().splitlines()]
    zero = [p for p in points if p["top_samples"] == 0]
    assert len(zero) == 2 and zero[1]["at_top"] and zero[1]["samples_per_rung"][0] > 0


def test_default_run_has_no_curve_and_still_metrics(tmp_path):
    cfg, out = prepare(_cfg(tmp_path, "gp-single", curve="every"), tmp_path / "run")
    s = execute(cfg, out, plots=False)
    assert not (out / "curve.jsonl").exists() and "curve" not in s
    assert s["metrics"]["to_optimal"] is None and s["metrics"]["reached_optimal"] is None
    assert metric_columns(s)["m2_top_samples_to_optimal"] is None


def test_optimal_return_on_the_true_grid(tmp_path):
    cfg = resolve_config(_cfg(tmp_path, "gp-single"))
    scene = load_scene(cfg.scene_path())
    rung = make_rung("grid", scene, cfg.rungs[1], 0, 1)
    grid = rung.grid
    steps = grid.shortest_path_steps(grid.cell_of(scene.start), grid.cell_of(scene.goal))
    g, r = 0.99, scene.rewards
    expect = sum(r.step * g**t for t in range(steps - 1)) + r.goal * g ** (steps - 1)
    V = optimal_values(rung, g)
    assert V[rung.start_cell] == pytest.approx(expect, abs=1e-6)
    assert true_model(rung).succ.shape == (grid.n_cells, 4, 1)


def test_m2_needs_the_return_to_stay_within_epsilon():
    pts = [
        {
            "mean_discounted_return": v,
            "top_samples": i,
            "total_samples": 2 * i,
            "samples_per_rung": [i, i],
        }
        for i, v in enumerate([-50, 0.9, -3, 0.8, 1.0])
    ]
    assert to_optimal(pts, 1.0, 0.5)["top_samples"] == 3
    assert to_optimal(pts, 1.0, 0.5)["cost_ratio_10"] == 3 + 30
    assert to_optimal(pts[:3], 1.0, 0.5) is None  # ends below: never


@pytest.mark.parametrize("agent", ["gp-single", "rmax"])
def test_a_seed_changes_the_run(tmp_path, agent):
    """The top grid rung's 0.1 m noise never moves the vehicle to another cell: without seeded
    tie-breaking every seed made the same run."""
    logs = set()
    for seed in range(4):
        cfg = _cfg(tmp_path, agent, seed, curve="every")
        cfg.max_samples = 150
        cfg.eval.episodes = 1
        cfg, out = prepare(cfg, tmp_path / f"r{seed}")
        execute(cfg, out, plots=False)
        logs.add(tuple(json.loads(x)["action"] for x in (out / "samples.jsonl").open()))
    assert len(logs) >= (4 if agent == "rmax" else 2)


def test_tie_breaking_is_seeded_and_only_among_ties():
    Q = np.array([[1.0, 1.0, 0.0, 1.0], [0.0, 2.0, 1.0, 1.0]])
    picks = {int(greedy(Q, 0.0, np.random.default_rng(s).random(Q.shape))[0]) for s in range(30)}
    assert picks == {0, 1, 3}
    assert all(greedy(Q, 0.0, np.random.default_rng(s).random(Q.shape))[1] == 1 for s in range(9))
    assert list(greedy(Q)) == [0, 1]


def test_rmax_m_per_rung_and_exploitation(tmp_path):
    cfg = resolve_config(_cfg(tmp_path, "rmax-mfrl"))
    cfg.agent.m = [3, 1]
    scene = load_scene(cfg.scene_path())
    agent = make_agent(cfg, Ladder.build(cfg, scene, cfg.rungs), cfg.rungs)
    assert [c.m for c in agent.counts] == [3, 1]
    for _ in range(300):
        agent.step()
    tab = agent.tabular(1)
    assert np.allclose(tab.prob.sum(axis=2), 1.0)
    policy, v = agent.exploitation()
    assert policy.shape == (agent.ladder.top.grid.n_cells,) and v is not None
    # nothing known anywhere: a pessimistic (blocked) model, never the optimistic vmax
    fresh = make_agent(cfg, Ladder.build(cfg, scene, cfg.rungs), cfg.rungs)
    _, v0 = fresh.exploitation()
    assert v0 < 0


def test_m_per_rung_is_checked(tmp_path):
    with pytest.raises(ConfigError, match=r"agent\.m"):
        load_config(None, ladder=["grid", "grid"], agent={"m": [1, 2, 3]})
    with pytest.raises(ConfigError, match=r"agent\.m\[1\]"):
        load_config(None, ladder=["grid", "grid"], agent={"m": [1, 0]})
    assert load_config(None, ladder=["grid", "grid"], agent={"m": [5, 1]}).agent.m == [5, 1]


def test_iqm_table_has_intervals_and_counts_never():
    rows = [
        {
            "label": "a",
            "scene_name": w,
            "m2_top_samples_to_optimal": v,
            "m4_total_samples": 10.0,
            "m4_cost_ratio_10": 1.0,
            "m4_cost_ratio_100": 1.0,
        }
        for w in ("w1", "w2")
        for v in (1.0, 2.0, 3.0, math.inf)
    ]
    (row,) = iqm_table(rows, [], reps=200)
    assert row["runs"] == 8 and row["worlds"] == 2 and row["m2_never"] == 2
    assert row["M4 total samples"].startswith("10 [10, 10]")
    assert "[" in row["M2 top samples to optimal"]


def test_stats_agree_with_rliable():
    rliable = pytest.importorskip("rliable.metrics")
    from mfrl.evaluation.stats import iqm, probability_of_improvement, stratified_bootstrap

    rng = np.random.default_rng(3)
    x, y = rng.normal(1.0, 1.0, (10, 3)), rng.normal(0.5, 1.0, (10, 3))  # seeds x worlds
    assert iqm(x) == pytest.approx(rliable.aggregate_iqm(x))
    assert probability_of_improvement(list(x.T), list(y.T)) == pytest.approx(
        rliable.probability_of_improvement(x, y)
    )
    ci = stratified_bootstrap(list(x.T), reps=2000)
    assert ci.low < ci.estimate < ci.high
    assert ci.high - ci.low < 2.0


def test_paired_ratios_and_profiles():
    from mfrl.evaluation.stats import paired_ratios, performance_profile

    a = [np.array([2.0, 4.0, 6.0, math.inf]), np.array([1.0, 1.0])]
    b = [np.array([1.0, 2.0, 3.0, math.inf]), np.array([1.0, 1.0])]
    r = paired_ratios(a, b, reps=200)
    assert r.n == 5 and 1.0 <= r.estimate <= 2.0
    prof = performance_profile([np.array([1.0, 2.0, math.inf])], [0.5, 1.5, 10])
    assert list(prof) == pytest.approx([0.0, 1 / 3, 2 / 3])


def test_a_policy_scored_before_is_not_flown_again(tmp_path, monkeypatch):
    """Curve points with the policy of an earlier point reuse its roll-outs: same seeds, same
    rung, so the same result; a new policy is flown."""
    from mfrl.evaluation import curve as curve_mod

    cfg, out = prepare(_cfg(tmp_path, "gp-mfrl"), tmp_path / "run")
    scene = load_scene(cfg.scene)
    flown = []
    real = curve_mod.rollout
    monkeypatch.setattr(curve_mod, "rollout", lambda *a, **k: flown.append(1) or real(*a, **k))

    class Fixed:
        d = 1
        top = 1
        n_samples = 0
        entering_top = None

        def __init__(self, policy):
            self.p = policy
            self.samples_per_rung = [0, 0]

        def policy(self):
            return self.p

        def exploitation(self):
            return self.p, None

    c = curve_mod.Curve(cfg, scene, out / "curve.jsonl")
    try:
        n = c.policy_grid.n_cells
        north, east = np.full(n, 0), np.full(n, 1)
        for agent in (Fixed(north), Fixed(north.copy()), Fixed(east), Fixed(north)):
            c._record(agent, at_top=True)
        assert len(flown) == 2 and c.reused == 2
        a, b, e, d = c.points
        assert a == b == d and a != e
        fresh = real(
            c.rung,
            north,
            c.episodes,
            curve_mod.step_limit(cfg),
            cfg.agent.gamma,
            c.seed,
            c.seeds,
            policy_grid=c.policy_grid,
        )
        assert fresh.mean_return == a["mean_return"]
    finally:
        c.close()
