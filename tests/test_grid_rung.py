import numpy as np
import pytest

from mfrl.rungs.grid import GridRung
from mfrl.world.scene import load_scene


@pytest.fixture(scope="module")
def scene():
    return load_scene("scenes/four_walls.xml")


def test_moves_one_cell_without_noise(scene):
    rung = GridRung(scene, noise=0.0, seed=0)
    s = rung.reset()
    np.testing.assert_allclose(s, [-10, -10])
    tr = rung.step(0)  # N
    np.testing.assert_allclose(tr.next_state, [-10, -9])
    assert tr.reward == scene.rewards.step and not tr.done
    tr = rung.step(2)  # E
    np.testing.assert_allclose(tr.next_state, [-9, -9])


def test_edge_of_arena_blocks(scene):
    rung = GridRung(scene, noise=0.0)
    rung.reset()
    tr = rung.step(3)  # W out of the arena
    np.testing.assert_allclose(tr.next_state, tr.state)
    assert tr.reward == scene.rewards.collision and tr.info["blocked"]


@pytest.mark.parametrize(("level", "blocked"), [(0, False), (1, True)])
def test_level_one_wall_blocks_only_at_level_one(scene, level, blocked):
    rung = GridRung(scene, level=level, noise=0.0)
    rung.reset(position=np.array([-8.0, 3.0]))
    tr = rung.step(2)  # E into wall C at (-7, 3)
    assert tr.info["blocked"] is blocked
    assert tr.reward == (scene.rewards.collision if blocked else scene.rewards.step)


def test_goal_ends_the_episode(scene):
    rung = GridRung(scene, noise=0.0)
    rung.reset(position=np.array([9.0, 10.0]))
    tr = rung.step(2)
    assert tr.done and tr.reward == scene.rewards.goal


def test_noise_spreads_moves_and_is_seeded(scene):
    def moves(seed):
        rung = GridRung(scene, noise=0.4, seed=seed)
        out = []
        for _ in range(300):
            rung.reset(position=np.array([0.0, -5.0]))
            out.append(rung.step(0).next_state - [0.0, -5.0])
        return np.array(out)

    a, b = moves(1), moves(1)
    np.testing.assert_array_equal(a, b)
    # sigma 0.4 m: P(|N| > 0.5) = 0.21 per axis, so some moves slip sideways or fall short.
    sideways = np.mean(a[:, 0] != 0)
    assert 0.1 < sideways < 0.35
    assert np.mean(a[:, 1] == 1.0) > 0.6


@pytest.mark.parametrize("cell", [2.0, 4.0])
def test_coarse_cells(scene, cell):
    rung = GridRung(scene, cell_size=cell, noise=0.0)
    s = rung.reset()
    np.testing.assert_allclose(s, [-10, -10])
    tr = rung.step(0)
    np.testing.assert_allclose(tr.next_state, [-10, -10 + cell])
    assert rung.dt == cell  # auto Delta: one cell per second at 1 m/s


def test_noise_never_carries_the_vehicle_through_a_wall(scene):
    # level 1 of four_walls: wall C occupies (-7, y) for a run of y; from (-8, 3) a noisy move
    # east or a slip north-east must not end beyond it without crossing it
    rung = GridRung(scene, level=1, noise=0.8, seed=3)
    grid = rung.grid
    for _ in range(400):
        rung.reset(position=np.array([-8.0, 3.0]))
        tr = rung.step(2)
        if not tr.info["blocked"]:
            assert grid.segment_clear([-8.0, 3.0], tr.next_state)


def test_segment_clear_matches_dense_sampling():
    from mfrl.world.grid import OccupancyGrid

    rng = np.random.default_rng(0)
    grid = OccupancyGrid.empty((0.0, 0.0, 9.0, 9.0), 1.0)
    grid.blocked[rng.random(grid.shape) < 0.3] = True
    checked = 0
    for _ in range(3000):
        a, b = rng.uniform(0.01, 8.99, 2), rng.uniform(0.01, 8.99, 2)
        t = np.linspace(0.0, 1.0, 2001)[:, None]
        cells = {grid.cell_of(p) for p in a + t * (b - a)}
        dense = all(grid.is_free(c) for c in cells)
        assert grid.segment_clear(a, b) == dense
        checked += dense
    assert checked > 50  # both outcomes occur
