"""AR-MFRL: it learns the tiny world through the rung below, distrusts the rung below where the
top rung contradicts it (the variance rises there), explores optimistically with a known-ness
test that generalisation alone cannot pass, and stops with a reason instead of looping."""

from dataclasses import replace

import numpy as np
import pytest

from mfrl.agents.ar_mfrl import OFFSETS, _offset
from mfrl.config import Config, from_dict
from mfrl.errors import ConfigError
from mfrl.evaluate import rollout
from mfrl.ladder import Ladder, make_rung, resolve_rungs
from mfrl.world.scene import load_scene
from scenes import TINY


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "tiny.xml"
    path.write_text(TINY)
    return path


def make(tiny, max_samples: int = 3000, seed: int = 0, **agent_opts):
    from mfrl.agents import make_agent

    cfg = from_dict(
        Config,
        {
            "scene": str(tiny),
            "ladder": ["grid", "grid"],
            "seed": seed,
            "max_samples": max_samples,
            "max_episode_steps": 100,
            "agent": {"name": "ar-mfrl", **agent_opts},
            "gp": {"restarts": 0},
        },
        "",
    )
    scene = load_scene(tiny)
    cfg = replace(cfg, rungs=resolve_rungs(cfg, scene))
    ladder = Ladder.build(cfg, scene, cfg.rungs)
    return cfg, ladder, make_agent(cfg, ladder, cfg.rungs)


def run_to_end(agent):
    while not agent.done():
        agent.step()


@pytest.mark.parametrize("seed", [0, 1])
def test_learns_the_tiny_world_mostly_in_the_rung_below(tiny, seed):
    cfg, ladder, ag = make(tiny, seed=seed)
    run_to_end(ag)
    assert ag.converged, ag.stop_reason
    assert ag.stop_reason.startswith("converged")
    low, top = ag.samples_per_rung
    assert low > top > 0
    rung = make_rung("grid", ladder.top.scene, cfg.rungs[-1], 99, 1)
    result = rollout(rung, ag.policy(), 10, cfg.max_episode_steps, cfg.agent.gamma, 99)
    assert result.success_rate == 1.0
    # converged: the greedy route from the start was flown, pair by pair, in the top rung
    route = ag.route(ag.top, ladder.top.start_cell)
    assert route and all(ag.top_count[c, a] > 0 for c, a in route)
    s = ag.summary()
    assert s["stop_reason"] == ag.stop_reason
    ladder.close()


def test_a_contradiction_raises_the_variance_around_it(tiny):
    """The top rung finds the shortcut closed: the pairs around it stop trusting the rung below,
    and where the top rung has not flown them their variance rises (the top rung's own GP's
    instead of the small one trust gave)."""
    for seed in range(6):  # whether the top rung tries the closed shortcut depends on the seed
        cfg, ladder, ag = make(tiny, seed=seed)
        before = None
        while not ag.done() and ag.contradictions[1] == 0:
            before = ag.variance(1).copy()
            trusted = ag.trusted[1].copy()
            ag.step()
        if ag.contradictions[1]:
            break
        ladder.close()
    assert ag.contradictions[1] == 1
    after = ag.variance(1)
    newly = trusted & ~ag.trusted[1]
    rising = newly & (ag.top_count == 0) & (before < cfg.agent.known_var)
    assert rising.any()
    # the own GP's variance: its prior's away from the top rung's samples (near one of them it
    # can be lower than trust gave)
    assert np.mean(after[rising] > before[rising]) > 0.75
    assert np.median(after[rising] / before[rising]) > 2.0
    assert not ag.known(1)[rising].any()  # unknown again: planned optimistically
    assert ag.trusted[0].all()
    run_to_end(ag)
    assert ag.converged, ag.stop_reason
    ladder.close()


def test_generalisation_alone_does_not_make_a_pair_known(tiny):
    _, ladder, ag = make(tiny)
    for _ in range(60):
        ag.step()
    known, counts = ag.known(0), ag.counts[0]
    assert ag.known_samples == [3, 1]  # auto: the noisy bottom rung needs three
    assert np.all(counts[known] >= 3)
    ladder.close()


def test_a_loop_or_a_stall_ends_the_run_with_a_reason(tiny):
    _, ladder, ag = make(tiny, stall=1)
    run_to_end(ag)
    assert not ag.converged and ag.stopped
    assert ag.stop_reason.startswith(("stalled", "loop"))
    assert ag.summary()["stop_reason"] == ag.stop_reason
    ladder.close()


def _back_and_forth(ag, n: int, start: int = 0, rung: int = 0) -> None:
    """Feed ``n`` moves between (-3, -3) and (-3, -2) of the tiny world's rung ``rung``."""
    from mfrl.runlog import Sample

    for k in range(n):
        a, b = ([-3.0, -3.0], [-3.0, -2.0]) if k % 2 == 0 else ([-3.0, -2.0], [-3.0, -3.0])
        ag.observe(Sample(start + k, "grid", rung, a, k % 2, b, -1.0, False, 0.0), live=False)


def test_a_loop_is_repeats_that_teach_nothing(tiny):
    # the first known_samples moves of each pair teach the model: not a loop yet
    _, ladder, ag = make(tiny, repeat_limit=4, known_samples=5)
    _back_and_forth(ag, 10, rung=1)
    assert not ag.stopped
    # then the same two known moves over and over in the top rung: a loop, with its reason
    _back_and_forth(ag, 10, start=10, rung=1)
    assert ag.stopped and not ag.converged
    assert ag.stop_reason.startswith("loop: rung 1")
    ladder.close()


def test_a_loop_in_a_lower_rung_steps_up(tiny):
    """The rung below circles over two known pairs (a noisy rung's plan can wait there for a
    rare slip): it has nothing more to teach there, so the agent steps up instead of stopping."""
    _, ladder, ag = make(tiny, repeat_limit=4, known_samples=5)
    _back_and_forth(ag, 20)
    assert not ag.stopped and ag.d == 0
    ladder[0].reset(position=np.array([-3.0, -3.0]))
    ag.choose()
    assert ag.d == 1 and ag.switches[-1]["reason"] == "up"
    assert not ag.stopped
    ladder.close()


def test_offsets_count_the_cells_a_move_crossed(tiny):
    scene = load_scene(tiny)
    grid = scene.occupancy(1.0, 1)
    k = _offset(grid, np.array([0.0, 0.0]), np.array([1.0, 0.1]))
    assert tuple(OFFSETS[k]) == (1, 0)
    k = _offset(grid, np.array([0.0, 0.0]), np.array([0.0, -2.9]))
    assert tuple(OFFSETS[k]) == (0, -2)


def test_options_are_checked():
    for key, bad in [("known_var", 0.0), ("known_samples", 0), ("repeat_limit", 0)]:
        with pytest.raises(ConfigError) as e:
            from_dict(Config, {"agent": {"name": "ar-mfrl", key: bad}}, "")
        assert e.value.key == f"agent.{key}"


def test_a_hopeless_plan_revokes_the_trust_in_untried_blocked_moves(tiny):
    """If the rung below (noisy, or with walls only below) holds every way out blocked, even the
    optimistic plan sees no way to the goal: the top rung stops trusting those verdicts it has
    not tried itself, plans them optimistically again, and finds the goal reachable."""
    from mfrl.agents.ar_mfrl import STAY

    _, ladder, ag = make(tiny)
    start = ladder.top.start_cell
    low = ag.below[1][start]
    here = ladder[0].grid.centres()[low]
    r0, r1 = ladder[0], ladder[1]
    for a in range(4):  # the rung below saw every move from the start blocked, three times
        for _ in range(3):
            ag.mf.add(0, here, a, here, r0.dt, ag.speeds[0])
        ag.hits[0][low, a, STAY] = 3
        ag.counts[0][low, a] = 3
    top_here = r1.grid.centres()[start]
    ag.own[1].add(top_here, 0, top_here, r1.dt, ag.speeds[1])  # one the top rung tried itself
    ag.mf.add(1, top_here, 0, top_here, r1.dt, ag.speeds[1])
    ag.counts[1][start, 0] = 1
    ag.hits[1][start, 0, STAY] = 1
    ag._stale(0)
    assert ag.known(1)[start].all() and ag._hopeless(1, start)
    ag._revoke_blocked_trust(1)
    assert ag.revoked[1] == 3
    assert not ag.trusted[1][start, 1:].any() and ag.trusted[1][start, 0]
    assert not ag._hopeless(1, start)
    ladder.close()
