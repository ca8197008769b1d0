"""The shared definitions of a move: actions, outcome, goal test, the safety layer's geometry."""

import math

import numpy as np
import pytest

from mfrl.core import ACTION_NAMES, ACTIONS, MOVES, Rewards, outcome
from mfrl.rungs.grid import GridRung
from mfrl.rungs.moves import (
    FLOOR_RETURN,
    arena_mask,
    beam_toward,
    in_arena,
    is_floor_return,
    neighbour,
    obstacle_ahead,
)
from mfrl.world.scene import load_scene

N, S, E, W = (ACTION_NAMES.index(a) for a in "NSEW")
R = Rewards(goal=10.0, step=-1.0, collision=-5.0)


def test_actions_are_the_moves_as_unit_vectors():
    assert np.array_equal(ACTIONS, np.array(MOVES, dtype=float))
    assert not ACTIONS.flags.writeable
    assert MOVES[N] == (0, 1) and MOVES[E] == (1, 0)
    assert neighbour((3, 4), W) == (2, 4) and neighbour((3, 4), S) == (3, 3)


@pytest.mark.parametrize(
    ("kw", "expected"),
    [
        ({"at_goal": False}, (-1.0, False)),
        ({"at_goal": True}, (10.0, True)),
        ({"at_goal": True, "blocked": True}, (-5.0, False)),
        ({"at_goal": True, "crashed": True}, (-5.0, True)),
    ],
)
def test_outcome(kw, expected):
    assert outcome(R, **kw) == expected


def test_rung_goal_test_and_transition():
    rung = GridRung(load_scene("scenes/four_walls.xml"), noise=0.0)
    goal = rung.scene.goal
    assert rung.at_goal(goal) and not rung.at_goal(rung.scene.start)
    t = rung.transition(rung.scene.start, N, np.asarray(goal), {})
    assert t.done and t.reward == rung.scene.rewards.goal
    t = rung.transition(goal, N, np.asarray(goal), {}, blocked=True)
    assert not t.done and t.reward == rung.scene.rewards.collision


@pytest.mark.parametrize(
    ("yaw_deg", "action", "beam"), [(0, E, 0), (0, N, 2), (90, N, 0), (45, E, 7)]
)
def test_beam_toward_the_move(yaw_deg, action, beam):
    assert beam_toward(action, math.radians(yaw_deg)) == beam


def test_obstacle_ahead_keeps_the_safety_distance_at_the_target():
    level = (1.0, 0.0, 0.0)  # a level beam along +x, 1 m above the floor
    here, target, east = (0.0, 0.0), (1.0, 0.0), (1.0, 0.0)
    # 1 m still to go and 0.35 m to keep: a wall nearer than 1.35 m is too near.
    assert obstacle_ahead(1.3, level, 1.0, here, target, east, 0.35)
    assert not obstacle_ahead(1.4, level, 1.0, here, target, east, 0.35)
    # Past the target nothing is left to go: only the safety distance counts.
    assert not obstacle_ahead(0.4, level, 1.0, (1.2, 0.0), target, east, 0.35)
    # A tilted beam that hits the floor sees no obstacle.
    down = (math.cos(0.5), 0.0, -math.sin(0.5))
    r = 1.0 / math.sin(0.5)
    assert is_floor_return(r, down[2], 1.0) and FLOOR_RETURN > 0
    assert not obstacle_ahead(r, down, 1.0, here, target, east, 0.35)


def test_arena_mask_and_off_grid_targets():
    scene = load_scene("scenes/four_walls.xml")
    rung = GridRung(scene, cell_size=2.0)
    outside = arena_mask(scene, 2.0)
    assert outside.shape == rung.grid.shape and not outside.any()  # obstacles are not outside
    nx, ny = outside.shape
    assert in_arena(rung.grid, outside, (0, 0)) and in_arena(rung.grid, outside, (nx - 1, 0))
    assert not in_arena(rung.grid, outside, (-1, 0))
    assert not in_arena(rung.grid, outside, (nx, ny - 1))
