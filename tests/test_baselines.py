"""The baselines (rmax-mfrl, rmax, gp-single, qlearning) and GP-MFRL's options on a tiny world,
R-max's known/unknown bookkeeping, and the learning curve of a run."""

import json
from dataclasses import replace

import numpy as np
import pytest

from mfrl.agents import AGENTS, make_agent
from mfrl.agents.tabular import KnownCounts
from mfrl.config import Config, from_dict
from mfrl.errors import ConfigError
from mfrl.evaluate import rollout
from mfrl.ladder import Ladder, make_rung, resolve_rungs
from mfrl.run import execute, prepare
from mfrl.runlog import Sample
from mfrl.world.scene import load_scene
from scenes import TINY


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "tiny.xml"
    path.write_text(TINY)
    return path


def make(tiny, agent: str, max_samples: int = 3000, **agent_opts):
    cfg = from_dict(
        Config,
        {
            "scene": str(tiny),
            "ladder": ["grid", "grid"],
            "max_samples": max_samples,
            "max_episode_steps": 100,
            "agent": {"name": agent, **agent_opts},
            "gp": {"restarts": 0},
        },
        "",
    )
    scene = load_scene(tiny)
    cfg = replace(cfg, rungs=resolve_rungs(cfg, scene))
    ladder = Ladder.build(cfg, scene, cfg.rungs)
    return cfg, ladder, make_agent(cfg, ladder, cfg.rungs)


def evaluate(cfg, ladder, policy):
    """Greedy roll-outs in a separate instance of the top rung (never the learner's)."""
    rung = make_rung("grid", ladder.top.scene, cfg.rungs[-1], 99, 1)
    return rollout(rung, policy, 10, cfg.max_episode_steps, cfg.agent.gamma, 99)


@pytest.mark.parametrize(
    ("agent", "opts", "budget"),
    [
        ("rmax-mfrl", {"m": 2, "m_known": 12}, 3000),
        ("rmax", {"m": 2}, 3000),
        ("gp-single", {}, 600),
        ("qlearning", {"epsilon": 0.1, "learning_rate": 0.5}, 6000),
        ("gp-mfrl", {"optimism": 1.0}, 600),
    ],
)
def test_each_learner_improves_its_policy_on_a_tiny_world(tiny, agent, opts, budget):
    cfg, ladder, learner = make(tiny, agent, budget, **opts)
    before = evaluate(cfg, ladder, learner.policy().copy())
    while not learner.done():
        learner.step()
    after = evaluate(cfg, ladder, learner.policy())
    assert after.success_rate == 1.0
    assert after.mean_discounted_return > before.mean_discounted_return
    if agent in ("rmax", "gp-single", "qlearning"):  # top rung only
        assert learner.samples_per_rung[0] == 0 and not learner.switches
    if agent == "rmax-mfrl":
        assert learner.samples_per_rung[0] > 0 and learner.samples_per_rung[1] > 0
    ladder.close()


def test_per_rung_models_choose_the_highest_confident_rung_with_the_fidelity_bonus(tiny):
    _, ladder, ag = make(tiny, "gp-mfrl", model="per-rung", beta=2.0, psi=0.1)
    assert ag.models[0] is not ag.models[1]
    grid = ladder[0].grid
    s = grid.centre((1, 1))
    for _ in range(6):  # bottom samples of (s, E): the bottom's GP is confident there
        ag.observe(
            _sample(ag, 0, grid.flat_index((1, 1)), 2, grid.flat_index((2, 1)), -1), live=False
        )
    assert ag.models[0].n == 6 and ag.models[1].n == 0
    top = ag.views[1]
    top.sync()
    src = top.source()
    cell = grid.flat_index((1, 1))
    assert src[cell, 2] == 0  # the top rung borrows the bottom's model where it is confident
    assert src[grid.flat_index((5, 5)), 2] == 1  # and keeps its own elsewhere
    assert ag._variance(1, s, 2) < 0.1 <= ag._variance(1, grid.centre((5, 5)), 2)
    tab, plain = ag._tabular(1), top.tabular(ladder[1].scene.rewards, ladder[1].goal_cell)
    np.testing.assert_allclose(tab.reward[cell, 2] - plain.reward[cell, 2], 2.0)  # beta * 1 rung
    np.testing.assert_allclose(
        tab.reward[grid.flat_index((5, 5)), 2], plain.reward[grid.flat_index((5, 5)), 2]
    )
    ladder.close()


def test_mf_gp_top_rung_learns_the_discrepancy_from_the_rung_below(tiny):
    _, ladder, ag = make(tiny, "gp-mfrl", model="mf-gp")
    grid = ladder[0].grid
    s, east = grid.flat_index((1, 1)), grid.flat_index((2, 1))
    ag.observe(_sample(ag, 1, s, 2, s, -20.0), live=False)  # the top rung: east is blocked
    for _ in range(4):  # later, the bottom rung: east is free
        ag.observe(_sample(ag, 0, s, 2, east, -1.0), live=False)
    mf = ag.mf
    x = mf.models[1].gp.X_.copy()
    f0 = mf.mean(0, x)
    mf.retarget(1)  # the top's targets follow the bottom's new posterior mean
    np.testing.assert_allclose(mf.models[1].gp.Y_, mf.raw[1] - f0, atol=1e-12)
    top, bottom = ag.views[1], ag.views[0]
    top.sync()
    bottom.sync()
    v_top, v_bottom = top.velocity()[s, 2], bottom.velocity()[s, 2]
    assert v_bottom[0] > 0.8  # bottom: about one move east
    assert v_top[0] < v_bottom[0] - 0.3  # top: pulled towards its own blocked observation
    assert top.variance()[s, 2] > bottom.variance()[s, 2]  # variances add
    # The views agree with exact prediction of the sum of the GPs.
    from mfrl.dynamics import features

    q = features(grid.centres()[[s]], [2])
    np.testing.assert_allclose(top.variance()[s, 2], sum(m.gp.predict(q)[1][0] for m in mf.models))
    ladder.close()


def test_known_counts_freeze_the_first_m_samples():
    scene = load_scene_tiny()
    grid = scene.occupancy(1.0, 0)
    k = KnownCounts(grid, 4, m=3)
    assert not k.add(5, 2, 12, -1.0)
    assert not k.add(5, 2, 12, -1.0)
    assert not k.known[5, 2]
    assert k.add(5, 2, 5, -20.0)  # the m-th sample makes the pair known
    assert k.known[5, 2] and k.n_known == 1
    assert not k.add(5, 2, 7, -1.0)  # later samples are counted, the model stays frozen
    assert k.n[5, 2] == 4
    assert list(k.succ[5, 2]) == [12, 12, 5]
    np.testing.assert_array_equal(k.modal_move(5, 2), [1, 0])  # 12 = 5 + one cell east (ny=7)


def load_scene_tiny():
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "tiny.xml"
        p.write_text(TINY)
        return load_scene(p)


def _sample(agent, d, s, a, s_next, reward):
    grid = agent.ladder[d].grid
    return Sample(
        i=agent.n_samples,
        rung=agent.ladder[d].name,
        rung_index=d,
        state=[float(v) for v in grid.centre(grid.unflat(s))],
        action=a,
        next_state=[float(v) for v in grid.centre(grid.unflat(s_next))],
        reward=reward,
        done=False,
        variance=1.0,
    )


def test_rmax_mfrl_known_unknown_bookkeeping_and_switches(tiny):
    _, ladder, ag = make(tiny, "rmax-mfrl", m=2, m_known=3, beta=0.5)
    grid = ladder[0].grid
    E = 2  # action index of east
    s = grid.flat_index((1, 1))
    east = grid.flat_index((2, 1))
    # Unknown everywhere: optimistic vmax (the goal reward) for every pair of every rung.
    assert ag.vmax == 50.0
    assert np.allclose(ag.plan(0).Q[s], 50.0) and np.allclose(ag.plan(1).Q[s], 50.0)
    assert not ag.known_at(0, s, E)
    # Two bottom samples of (s, E) make it known there; the top borrows it with the bonus.
    for _ in range(2):
        ag.observe(_sample(ag, 0, s, E, east, -1.0), live=False)
    assert ag.counts[0].known[s, E] and ag.known_at(0, s, E) and not ag.known_at(1, s, E)
    top = ag.tabular(1)
    assert set(top.succ[s, E]) == {east}
    assert np.allclose(top.reward[s, E], -1.0 + 0.5)  # beta per rung below
    assert np.allclose(ag.tabular(0).reward[s, E], -1.0)
    # m_known consecutive samples of known pairs: the policy has settled, move up.
    for _ in range(3):
        ag.observe(_sample(ag, 0, s, E, east, -1.0), live=False)
    assert ag.m_k >= 3
    ag.ladder[0].reset(position=grid.centre((1, 1)))
    ag.choose()
    assert ag.d == 1 and ag.switches[-1]["reason"] == "up" and not ag.change[1]
    # The top rung finds (s, E) blocked: known there, differs from below -> change_1.
    for _ in range(2):
        ag.observe(_sample(ag, 1, s, E, s, -20.0), live=False)
    assert ag.counts[1].known[s, E] and ag.change[1]
    # What the top learned is passed down: the bottom plans (s, E) as blocked now.
    assert set(ag.tabular(0).succ[s, E]) == {s}
    # Down: change_1 and the greedy pair at this state is unknown below and above.
    ag.ladder[1].reset(position=grid.centre((1, 1)))
    action = ag.greedy(1, ag.position)
    assert not ag.known_at(0, s, action)
    ag.choose()
    assert ag.d == 0 and ag.switches[-1]["reason"] == "down"
    ladder.close()


def test_agents_are_registered_and_names_validated():
    assert set(AGENTS) >= {"gp-mfrl", "gp-single", "rmax-mfrl", "rmax", "qlearning"}
    with pytest.raises(ConfigError) as e:
        from_dict(Config, {"agent": {"name": "sarsa"}}, "")
    assert e.value.key == "agent.name"
    for key, bad in [("m", 0), ("epsilon", 1.5), ("learning_rate", 0.0), ("beta", -1.0)]:
        with pytest.raises(ConfigError) as e:
            from_dict(Config, {"agent": {key: bad}}, "")
        assert e.value.key == f"agent.{key}"


def test_learning_curve_is_recorded_and_not_counted_as_samples(tiny, tmp_path):
    cfg = from_dict(
        Config,
        {
            "scene": str(tiny),
            "ladder": ["grid", "grid"],
            "max_samples": 400,
            "max_episode_steps": 60,
            "agent": {"name": "rmax", "m": 1},
            "eval": {"curve_every": 20, "curve_episodes": 3, "episodes": 5},
        },
        "",
    )
    cfg, run_dir = prepare(cfg, tmp_path / "run")
    summary = execute(cfg, run_dir, plots=False)
    points = [json.loads(x) for x in (run_dir / "curve.jsonl").read_text().splitlines()]
    tops = [p["top_samples"] for p in points]
    assert tops[:-1] == list(range(20, 20 * len(tops[:-1]) + 1, 20))
    assert points[-1]["final"] and tops[-1] == summary["top_rung_samples"]
    n_logged = len((run_dir / "samples.jsonl").read_text().splitlines())
    assert n_logged == summary["total_samples"]  # curve roll-outs are not learning samples
    hit = summary["curve"]["top_samples_to_success"]
    assert hit == next(p["top_samples"] for p in points if p["success_rate"] >= 0.95)
