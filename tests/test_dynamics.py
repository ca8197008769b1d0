import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mfrl.config import GPConfig
from mfrl.core import ACTIONS, Rewards
from mfrl.dynamics import RungModel, VelocityModel, features
from mfrl.world.grid import OccupancyGrid

GRID = OccupancyGrid.empty((-3.5, -3.5, 3.5, 3.5), 1.0)  # 7 x 7 cells, centres -3..3


def model(**kw) -> VelocityModel:
    kw.setdefault("optimize", False)
    return VelocityModel(GPConfig(**kw))


def test_features_are_position_and_action_direction():
    f = features(np.array([[1.0, 2.0], [3.0, 4.0]]), [0, 2])
    np.testing.assert_array_equal(f, [[1, 2, 0, 1], [3, 4, 1, 0]])


def test_prior_predicts_the_commanded_move():
    view = RungModel(model(), GRID, dt=1.0, speed=1.0)
    view.sync()
    tab = view.tabular(Rewards(), goal_cell=GRID.flat_index((6, 6)))
    s = GRID.flat_index((3, 3))
    for a, (dx, dy) in enumerate(((0, 1), (0, -1), (1, 0), (-1, 0))):
        best = tab.succ[s, a][np.argmax(tab.prob[s, a])]
        assert best == GRID.flat_index((3 + dx, 3 + dy))


def test_a_blocked_move_is_learned_and_costs_the_collision_reward():
    m = model(noise_var=1e-3)
    view = RungModel(m, GRID, dt=1.0, speed=1.0)
    for _ in range(3):
        m.add([0.0, 0.0], 2, [0.0, 0.0], dt=1.0, speed=1.0)  # E is blocked at (0, 0)
    view.sync()
    rewards = Rewards()
    tab = view.tabular(rewards, goal_cell=GRID.flat_index((6, 6)))
    s = GRID.flat_index((3, 3))
    p_stay = tab.prob[s, 2][tab.succ[s, 2] == s].sum()
    assert p_stay > 0.9
    expected = np.sum(tab.prob[s, 2] * tab.reward[s, 2])
    assert expected < 0.9 * rewards.collision
    # ... while the other actions at that cell still move (actions are barely correlated).
    assert tab.prob[s, 0][tab.succ[s, 0] == s].sum() < 0.2


def test_velocity_is_learned_in_units_of_the_nominal_speed():
    """A rung with 2-m cells and 2 s per move: a free move is velocity 1 m/s = 1 nominal."""
    m = model(noise_var=1e-4)
    coarse = OccupancyGrid.empty((-4, -4, 4, 4), 2.0)
    view = RungModel(m, coarse, dt=2.0, speed=1.0)
    m.add([1.0, 1.0], 0, [1.0, 2.0], dt=2.0, speed=1.0)  # moved half the commanded distance
    view.sync()
    v = view.velocity()[coarse.cells_of(np.array([1.0, 1.0]))[0], 0]
    assert v[1] == pytest.approx(0.5, abs=0.05)


def test_variance_is_lowest_where_samples_were_taken():
    m = model()
    view = RungModel(m, GRID, dt=1.0, speed=1.0)
    m.add([0.0, 0.0], 0, [0.0, 1.0], dt=1.0, speed=1.0)
    view.sync()
    var = view.variance()
    s = GRID.flat_index((3, 3))
    assert var[s, 0] == var.min()
    assert m.variance([0.0, 0.0], 0) == pytest.approx(var[s, 0])
    assert var[GRID.flat_index((0, 0)), 0] == pytest.approx(m.gp.kernel_.signal_var, rel=1e-3)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 6),
            st.integers(0, 6),
            st.integers(0, 3),
            st.floats(-1.5, 1.5),
            st.floats(-1.5, 1.5),
        ),
        max_size=12,
    ),
    st.sampled_from([1.0, 0.5, 2.0]),
)
def test_transition_rows_are_distributions(samples, noise_scale):
    m = model(noise_var=0.01 * noise_scale)
    view = RungModel(m, GRID, dt=1.0, speed=1.0)
    for ix, iy, a, dx, dy in samples:
        s = GRID.centre((ix, iy))
        m.add(s, a, s + ACTIONS[a] + [dx, dy], dt=1.0, speed=1.0)
    view.sync()
    tab = view.tabular(Rewards(), goal_cell=0)
    np.testing.assert_allclose(tab.prob.sum(axis=-1), 1.0, atol=1e-9)
    assert (tab.prob >= 0).all()
    assert ((tab.succ >= 0) & (tab.succ < GRID.n_cells)).all()
