import numpy as np
import pytest

from mfrl.world.grid import OccupancyGrid

BOUNDS = (-10.5, -10.5, 10.5, 10.5)


@pytest.mark.parametrize(("cell", "n"), [(1.0, 21), (2.0, 11), (4.0, 6)])
def test_grid_is_centred_on_the_arena(cell, n):
    g = OccupancyGrid.empty(BOUNDS, cell)
    assert g.shape == (n, n)
    np.testing.assert_allclose(g.snap([-10.0, -10.0]), [-10.0, -10.0])
    np.testing.assert_allclose(g.snap([10.0, 10.0]), [10.0, 10.0])
    assert not g.blocked.any()


def test_cells_outside_the_arena_are_blocked():
    g = OccupancyGrid.empty((0.0, 0.0, 5.0, 1.0), 2.0)  # 3 x 1 cells over 6 m: centres 0.5..4.5
    assert g.shape == (3, 1)
    assert not g.blocked.any()
    g = OccupancyGrid.empty((0.0, 0.0, 5.0, 1.0), 4.0)  # 2 cells, centres 0.5 and 4.5
    assert g.shape == (2, 1)


def test_indexing_round_trips():
    g = OccupancyGrid.empty(BOUNDS, 1.0)
    c = g.centres()
    for k in (0, 5, 220, 440):
        assert g.cells_of(c[k])[0] == k
        assert g.flat_index(g.unflat(k)) == k
    assert g.cell_of([-100, 100]) == (0, 20)  # clipped


def test_shortest_path_goes_round_a_wall():
    g = OccupancyGrid.empty((0, 0, 5, 5), 1.0)
    blocked = g.blocked.copy()
    blocked[2, 0:4] = True  # a wall with a gap at the top
    g = OccupancyGrid(g.origin, g.cell_size, blocked)
    assert g.shortest_path_steps((0, 0), (4, 0)) == 4 + 2 * 4
    blocked[2, 4] = True
    g = OccupancyGrid(g.origin, g.cell_size, blocked)
    assert g.shortest_path_steps((0, 0), (4, 0)) is None
