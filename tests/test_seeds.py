"""A seed changes the run: every learner behaves differently for two seeds on ``grid,grid`` (whose
top rung is deterministic in effect), through the episodes' start points (``start_jitter``) and
the seeded tie-breaking order; the start points lie in the start cell, follow the seed, and a
replayed log draws the same ones (docs/config.md, "Seeds")."""

from __future__ import annotations

import numpy as np
import pytest

from mfrl.agents import make_agent
from mfrl.config import AGENTS, load_config
from mfrl.ladder import Ladder
from mfrl.run import execute, prepare, resolve_config
from mfrl.rungs.grid import GridRung
from mfrl.runlog import read_samples
from mfrl.world.scene import load_scene
from scenes import scene_xml

# 7 x 7 cells; a level-0 wall with a gap, closed further at level 1 (as tests/test_protocol.py).
TINY = scene_xml(
    '\n    <geom name="wall_a" class="level0" pos="-1 0 1" size="2.5 0.5 1"/>'
    '\n    <geom name="wall_b" class="level1" pos="2 0 1" size="0.5 0.5 1"/>',
    custom='\n    <numeric name="mfrl:rewards" data="50 -1 -20"/>',
    levels=("level0", "level1"),
    model="tiny",
)


def tiny_config(tmp_path, agent: str, seed: int, **keys):
    scene = tmp_path / "tiny.xml"
    scene.write_text(TINY)
    return load_config(
        None,
        scene=str(scene),
        ladder="grid,grid",
        seed=seed,
        agent={"name": agent},
        eval={"episodes": 1},
        **keys,
    )


def behaviour(tmp_path, agent: str, seed: int) -> list[tuple[int, int, int, int]]:
    """What a run did, sample by sample: rung, action, and the cells of state and next state (so
    two runs that differ only in where in the start cell they began count as the same)."""
    cfg, out = prepare(tiny_config(tmp_path, agent, seed, max_samples=150), tmp_path / f"s{seed}")
    execute(cfg, out, plots=False)
    grid = load_scene(cfg.scene_path()).occupancy(1.0, 0)
    out_ = []
    for s in read_samples(out / "samples.jsonl"):
        cells = grid.cells_of(np.array([s.state, s.next_state]))
        out_.append((s.rung_index, s.action, int(cells[0]), int(cells[1])))
    return out_


@pytest.mark.parametrize("agent", AGENTS)
def test_two_seeds_make_two_different_runs(tmp_path, agent):
    assert behaviour(tmp_path, agent, 0) != behaviour(tmp_path, agent, 1)


def test_start_points_lie_in_the_start_cell_and_follow_the_seed(tmp_path):
    def points(seed: int, jitter: float) -> list:
        cfg = resolve_config(tiny_config(tmp_path, "rmax", seed, start_jitter=jitter))
        ladder = Ladder.build(cfg, load_scene(cfg.scene_path()), cfg.rungs)
        agent = make_agent(cfg, ladder, cfg.rungs)
        first = agent.position.copy()
        return [first] + [agent.start_point() for _ in range(200)]

    a, b = points(0, 0.5), points(1, 0.5)
    start = np.array([-3.0, -3.0])  # the start cell's centre
    pa = np.array(a)
    assert np.abs(pa - start).max() <= 0.25 and np.abs(pa - start).max() > 0.2
    assert np.array_equal(pa, np.array(points(0, 0.5)))
    assert not np.array_equal(pa, np.array(b))
    assert all(p is None for p in points(0, 0.0)[1:])


def test_a_grid_move_from_a_start_point_reaches_the_neighbouring_centre(tmp_path):
    (tmp_path / "tiny.xml").write_text(TINY)
    rung = GridRung(load_scene(tmp_path / "tiny.xml"), level=1, noise=0.0)
    point = np.array([-3.2, -2.85])
    np.testing.assert_allclose(rung.reset(position=point), point)
    blocked = rung.step(3)  # W: out of the arena; the vehicle stays where it is
    assert blocked.info["blocked"]
    np.testing.assert_allclose(blocked.next_state, point)
    moved = rung.step(0)  # N
    np.testing.assert_allclose(moved.state, point)
    np.testing.assert_allclose(moved.next_state, [-3.0, -2.0])
    np.testing.assert_allclose(rung.reset(), [-3.0, -3.0])  # no point given: the centre
    inside_wall = rung.reset(position=np.array([2.2, 0.1]))
    assert rung.grid.is_free(rung.grid.cell_of(inside_wall))


def test_a_replayed_log_draws_the_same_start_points(tmp_path):
    cfg, out = prepare(
        tiny_config(tmp_path, "rmax", 3, max_samples=120, max_episode_steps=12), tmp_path / "r"
    )
    execute(cfg, out, plots=False)
    samples = list(read_samples(out / "samples.jsonl"))
    ends, steps = [], 0  # the samples that ended an episode
    for i, s in enumerate(samples[:-1]):
        steps += 1
        if s.done or steps == 12:
            ends.append(i)
            steps = 0
    assert len(ends) >= 3
    for k in ends[:3]:
        ladder = Ladder.build(cfg, load_scene(cfg.scene_path()), cfg.rungs)
        fresh = make_agent(cfg, ladder, cfg.rungs)
        for s in samples[: k + 1]:
            fresh.observe(s, live=False)
        np.testing.assert_array_equal(fresh.position, samples[k + 1].state)
    starts = {tuple(samples[k + 1].state) for k in ends}
    assert len(starts) == len(ends)  # a new point for every episode
