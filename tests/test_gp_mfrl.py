"""GP-MFRL on ladders of grid rungs (the learner's own behaviour; the CLI is in test_run.py)."""

import numpy as np
import pytest

from mfrl.agents import make_agent
from mfrl.config import load_config
from mfrl.ladder import Ladder, resolve_rungs
from mfrl.run import execute, prepare
from mfrl.runlog import Sample
from mfrl.world.scene import load_scene

#: Samples a test may take to get where it is going (the runs here take 20 to 180): a regression
#: fails the test instead of hanging it.
STEP_LIMIT = 2000


def build(**overrides):
    cfg = load_config(**overrides)
    scene = load_scene(cfg.scene_path())
    rcs = resolve_rungs(cfg, scene)
    return make_agent(cfg, Ladder.build(cfg, scene, rcs), rcs)


def step_until(agent, reached, limit: int = STEP_LIMIT, log: list | None = None) -> None:
    """Step ``agent`` until ``reached()``; fail after ``limit`` samples (``log`` gets them)."""
    for _ in range(limit):
        if reached():
            return
        sample = agent.step()
        if log is not None:
            log.append(sample)
    assert reached(), f"not reached in {limit} samples"


def test_coarse_to_fine_ladder_of_4_2_1_m_cells(tmp_path):
    """The original code's ladder of grids with cells of 4, 2 and 1 m learns the 1-m world."""
    rungs = [
        {"cell_size": 4.0, "level": 0, "noise": 0.3},
        {"cell_size": 2.0, "level": 1, "noise": 0.2},
        {"cell_size": 1.0, "level": 1, "noise": 0.1},
    ]
    cfg, run_dir = prepare(
        load_config(ladder="grid,grid,grid", rungs=rungs, max_samples=3000), tmp_path / "r"
    )
    s = execute(cfg, run_dir)
    assert s["converged"] and s["eval"]["success_rate"] >= 0.95
    assert all(n > 0 for n in s["samples_per_rung"])


def test_starts_at_the_bottom_and_moves_up_when_confident():
    agent = build(ladder="grid,grid", seed=1)
    assert agent.d == 0
    step_until(agent, lambda: bool(agent.switches))
    first = agent.switches[0]
    assert (first["from"], first["to"], first["reason"]) == (0, 1, "up")
    assert agent.epoch == 1 and len(agent.history) == 1  # the sample after the switch
    assert first["sample"] >= agent.cfg.agent.history


def test_steps_down_where_the_lower_rung_is_uncertain():
    agent = build(ladder="grid,grid", seed=0)
    step_until(agent, lambda: bool(agent.switches) and agent.d == 1)
    # Pretend the lower rung knows nothing about the next state-action: the agent must go down.
    agent.cfg.agent.psi = -1.0
    agent.choose()
    assert agent.d == 0 and agent.switches[-1]["reason"] == "down"


def test_no_switching_with_extreme_thresholds():
    agent = build(ladder="grid,grid", seed=0)
    agent.cfg.agent.Psi = -1.0  # never confident enough to move up
    for _ in range(150):
        agent.step()
    assert agent.switches == [] and agent.samples_per_rung == [150, 0]


def test_the_policy_avoids_a_wall_only_the_top_rung_has():
    agent = build(ladder="grid,grid", seed=0)
    step_until(agent, agent.done)
    assert agent.converged
    grid = agent.ladder.top.grid
    policy = agent.policy()
    # Roll the greedy policy out deterministically on the top rung's true grid.
    cell, steps = grid.cell_of(agent.ladder.top.scene.start), 0
    moves = ((0, 1), (0, -1), (1, 0), (-1, 0))
    goal = grid.cell_of(agent.ladder.top.scene.goal)
    while cell != goal and steps < 200:
        dx, dy = moves[policy[grid.flat_index(cell)]]
        nxt = (cell[0] + dx, cell[1] + dy)
        cell = nxt if grid.is_free(nxt) else cell
        steps += 1
    assert cell == goal
    assert steps <= 1.25 * grid.shortest_path_steps(
        grid.cell_of(agent.ladder.top.scene.start), goal
    )
    assert np.isfinite(agent.plan(agent.top).V).all()


def _blocked(i: int, xy: tuple[float, float], action: int) -> Sample:
    """A logged grid-rung sample in which ``action`` at ``xy`` did not move the vehicle."""
    return Sample(
        i=i,
        rung="grid",
        rung_index=0,
        state=list(xy),
        action=action,
        next_state=list(xy),
        reward=-20.0,
        done=False,
        variance=1.0,
        info={"blocked": True},
    )


@pytest.mark.timeout(900)  # up to 1500 GP samples: over 300 s with a load of 16 on 2 cores
@pytest.mark.parametrize("explore", [0.0, 3.0])
def test_explores_when_a_wrong_confident_model_puts_the_goal_out_of_reach(explore):
    """Two noisy blocked moves into the goal (it is in the corner at (10, 10)) make the mean model
    sure that the goal cannot be entered. The thesis's greedy agent then loops for ever; with
    ``explore`` it samples where the model is uncertain until the goal is in reach again."""
    agent = build(ladder="grid,grid", seed=0, agent={"explore": explore})
    log = [_blocked(0, (9.0, 10.0), 2), _blocked(1, (10.0, 9.0), 0)]  # east, north into the goal
    for s in log:
        agent.observe(s, live=False)
    step_until(agent, lambda: agent.done() or agent.n_samples >= 1500, log=log)
    if explore:
        assert agent.converged and agent.goals_per_rung[1] > 0
        marked = [s for s in log if s.info.get("exploring")]
        assert len(marked) == agent.exploring_steps > 0
        # A resumed run rebuilds the same state from the log.
        replayed = build(ladder="grid,grid", seed=0, agent={"explore": explore})
        for s in log:
            replayed.observe(s, live=False)
        assert replayed.exploring_steps == agent.exploring_steps and replayed.converged
    else:
        assert not agent.converged and agent.goals_per_rung == [0, 0]


def test_converges_only_at_a_goal_reached_from_the_start():
    agent = build(ladder="grid,grid", seed=0, agent={"verified_path": False})
    step_until(agent, lambda: agent.d == agent.top)
    agent.V0 = (agent.top, agent.plan(agent.top, fresh=True).V.copy())  # values have settled
    agent.from_start = False  # this episode began where the step up put the agent
    agent.on_goal()
    assert not agent.converged
    agent.from_start = True
    agent.on_goal()
    assert agent.converged


def test_converges_only_when_the_greedy_path_was_sampled_in_the_top_rung():
    agent = build(ladder="grid,grid", seed=0, agent={"verified_path": True})
    step_until(agent, lambda: agent.d == agent.top)
    agent.V0 = (agent.top, agent.plan(agent.top, fresh=True).V.copy())  # values have settled
    agent.top_sampled[:] = False  # the greedy path is all untried in the top rung
    agent.from_start = True
    agent.on_goal()
    assert not agent.converged and not agent.path_is_verified()
    rung, policy = agent.ladder.top, agent.policy()
    tab = agent.views[agent.top].tabular(rung.scene.rewards, rung.goal_cell)
    cell, path = rung.start_cell, []
    while cell != rung.goal_cell:  # the plan's most likely path
        assert len(path) < rung.grid.n_cells, "the most likely path goes round in a loop"
        a = int(policy[cell])
        path.append((cell, a))
        cell = int(tab.succ[cell, a, tab.prob[cell, a].argmax()])
    for c, a in path[:-1]:
        agent.top_sampled[c, a] = True
    assert not agent.path_is_verified()  # one untried state-action is enough to keep learning
    agent.top_sampled[path[-1]] = True
    agent.on_goal()
    assert agent.converged


def test_a_top_rung_run_converges_on_a_policy_that_reaches_the_goal(tmp_path):
    agent = {"name": "gp-single", "verified_path": True}
    cfg, run_dir = prepare(load_config(ladder="grid,grid", agent=agent), tmp_path)
    s = execute(cfg, run_dir, plots=False)
    assert s["converged"] and s["eval"]["success_rate"] >= 0.95 and s["verified_path"]


def test_verified_path_prefers_a_flown_action_among_near_equal_ones():
    agent = build(ladder="grid,grid", seed=0, agent={"verified_path": True})
    step_until(agent, lambda: agent.d == agent.top)
    plan = agent.plan(agent.top, fresh=True)
    agent.top_sampled[:] = False
    assert np.array_equal(agent.policy(), plan.policy)  # nothing flown: the plan's own choice
    q = plan.Q
    near = (q >= plan.V[:, None] - 0.5) & (q < plan.V[:, None])  # near-equal, not the best
    cell = int(np.flatnonzero(near.any(axis=1))[0])
    a = int(np.flatnonzero(near[cell])[0])
    agent.top_sampled[cell, a] = True
    assert agent.policy()[cell] == a  # flown and within half a step of the best
    far = np.flatnonzero(q[cell] < plan.V[cell] - 0.5)
    if far.size:
        agent.top_sampled[cell] = False
        agent.top_sampled[cell, far[0]] = True
        assert agent.policy()[cell] == plan.policy[cell]  # too much worse: not preferred
