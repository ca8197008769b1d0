"""Q-learning and batch GPQ: update rules, fitted Q iteration, learning on a tiny problem."""

from __future__ import annotations

import numpy as np
import pytest

from mfrl.core import Transition
from mfrl.gp import RBF
from mfrl.gpq.batch_gpq import BatchGPQ, Dataset, collect_random
from mfrl.gpq.config import GPQConfig, QLearningConfig, SensorConfig, TaskConfig, WorldConfig
from mfrl.gpq.qlearning import QLearner
from mfrl.gpq.rung_gpq import RungGPQ
from mfrl.gpq.sim2d import Sim2D
from mfrl.gpq.transfer import fly

SENSOR = SensorConfig(angles_deg=[45.0, 0.0, -45.0], range_max=3.0, levels=4)
TASK = TaskConfig(sensor=SENSOR)
# A 6 x 6 m walled box and nothing else: the skill is to keep turning away from the walls.
TINY = WorldConfig(half_size=3.0, n_static=0, n_boxes=0, n_moving=0, clearance=0.8)


def evaluate(policy, actions: int = 300) -> tuple[float, int]:
    """Summed reward and crashes of ``policy`` in a fixed evaluation run of the tiny problem."""
    ts = fly(Sim2D(TASK, world_cfg=TINY, seed=7), policy, actions)
    return sum(t.reward for t in ts), sum(t.done for t in ts)


def random_policy(seed: int = 0):
    rng = np.random.default_rng(seed)
    return lambda s: int(rng.integers(3))


# --- Q-learning --------------------------------------------------------------------------------
def test_q_learning_update_rule():
    ql = QLearner(QLearningConfig(alpha=0.5, gamma=0.9, bins=4), SENSOR)
    s, s2 = np.array([3.0, 3.0, 3.0]), np.array([0.0, 1.0, 3.0])
    ql.table[ql.key(s2)] = np.array([1.0, 4.0, 2.0])
    ql.update(Transition(s, 2, s2, 0.5, False))
    assert ql.values(s)[2] == pytest.approx(0.5 * (0.5 + 0.9 * 4.0))
    ql.update(Transition(s, 0, s2, -5.0, True))  # a crash: no bootstrap
    assert ql.values(s)[0] == pytest.approx(0.5 * -5.0)
    assert ql.key(np.array([0.0, 1.0, 3.0])) == (0, 1, 3)


def test_q_learning_epsilon_decays():
    ql = QLearner(QLearningConfig(epsilon_start=1.0, epsilon_end=0.1, epsilon_decay=100), SENSOR)
    assert ql.epsilon == 1.0
    ql.samples = 50
    assert ql.epsilon == pytest.approx(0.55)
    ql.samples = 1000
    assert ql.epsilon == pytest.approx(0.1)


def test_q_learning_improves_on_a_tiny_problem():
    ql = QLearner(QLearningConfig(epsilon_decay=500), SENSOR, seed=0)
    before = evaluate(ql.greedy)  # an empty table: random tie-breaking
    ql.learn(Sim2D(TASK, world_cfg=TINY, seed=1), 1000)
    after = evaluate(ql.greedy)
    assert after[0] > before[0] + 100 and after[1] < before[1] / 4


# --- fitted Q iteration ------------------------------------------------------------------------
def _two_state_data(joint: bool) -> tuple[Dataset, np.ndarray]:
    """A deterministic two-state MDP (A <-> B under every action) plus one crash, and its Q*."""
    A, B = np.zeros(3), np.full(3, 3.0)
    rA, rB, gamma = [1.0, 0.0, 0.5], [0.0, 2.0, 0.0], 0.9
    ts = [Transition(A, a, B, rA[a], False) for a in range(3)]
    ts += [Transition(B, a, A, rB[a], False) for a in range(3)]
    C = np.array([1.0, 0.0, 1.0])  # a crash state: target is its reward alone
    ts += [Transition(C, a, A, -5.0, True) for a in range(3)]
    vA = (max(rA) + gamma * max(rB)) / (1 - gamma**2)
    vB = max(rB) + gamma * vA
    q = np.array([[r + gamma * vB for r in rA], [r + gamma * vA for r in rB], [-5.0] * 3])
    return Dataset.of(ts, 3), q


@pytest.mark.parametrize("model", ["joint", "per_action"])
@pytest.mark.parametrize("gp", ["exact", "sparse"])
def test_fitted_q_iteration_finds_q_star_of_a_known_mdp(model, gp):
    data, q_star = _two_state_data(model == "joint")
    d = 4 if model == "joint" else 3
    kernel = RBF(np.full(d, 0.05), 10.0)  # no correlation between the three states
    cfg = GPQConfig(model=model, gp=gp, gamma=0.9, max_iters=1000, tol=1e-10, hyper_refits=0)
    n_gps = 1 if model == "joint" else 3
    learner = BatchGPQ(cfg, SENSOR, kernels=[(kernel, 1e-9)] * n_gps, fit_hyper=False)
    q = learner.fit(data)
    assert q.info["converged"]
    states = np.array([[0.0, 0.0, 0.0], [3.0, 3.0, 3.0], [1.0, 0.0, 1.0]])
    assert q.values(states) == pytest.approx(q_star, abs=1e-4)
    assert q.variance(states) == pytest.approx(np.zeros((3, 3)), abs=1e-6)
    assert q.variance(np.array([[2.0, 2.0, 2.0]])) == pytest.approx(np.ones((1, 3)), abs=1e-6)


def test_sparse_fqi_equals_exact_with_every_point_inducing():
    data = collect_random(Sim2D(TASK, world_cfg=TINY, seed=1), 150, np.random.default_rng(0))
    n_unique = len(np.unique(np.hstack([data.S, data.A[:, None]]), axis=0))
    kernel = RBF([0.4, 0.4, 0.4, 0.8], 5.0)
    base = dict(gamma=0.9, max_iters=200, tol=1e-9, hyper_refits=0)
    exact = BatchGPQ(
        GPQConfig(gp="exact", **base), SENSOR, kernels=[(kernel, 0.3)], fit_hyper=False
    )
    sparse = BatchGPQ(
        GPQConfig(gp="sparse", n_inducing=n_unique + 10, **base),
        SENSOR,
        kernels=[(kernel, 0.3)],
        fit_hyper=False,
    )
    qe, qs = exact.fit(data), sparse.fit(data)
    grid = np.array(np.meshgrid(*[np.arange(4.0)] * 3)).reshape(3, -1).T
    assert qs.values(grid) == pytest.approx(qe.values(grid), abs=1e-5)
    assert qs.variance(grid) == pytest.approx(qe.variance(grid), abs=1e-6)
    assert qs.models[0].m_ == n_unique  # the greedy rule stops once everything is explained


@pytest.mark.parametrize("model", ["joint", "per_action"])
def test_gpq_improves_on_a_tiny_problem(model):
    data = collect_random(Sim2D(TASK, world_cfg=TINY, seed=1), 150, np.random.default_rng(0))
    q = BatchGPQ(GPQConfig(model=model, n_inducing=60), SENSOR, seed=0).fit(data)
    before, after = evaluate(random_policy()), evaluate(q.greedy)
    assert after[0] > before[0] + 100 and after[1] < before[1] / 4
    assert all(v > 0 for h in q.hyperparameters() for v in h["length_scales"])


def test_rung_gpq_starts_from_its_prior_and_learns_the_residual():
    data, q_star = _two_state_data(True)
    cfg = GPQConfig(gp="exact", gamma=0.9, max_iters=1000, tol=1e-10, hyper_refits=0)
    kernels = [(RBF(np.full(4, 0.05), 10.0), 1e-9)]
    low = BatchGPQ(cfg, SENSOR, kernels=kernels, fit_hyper=False).fit(data)
    rung = RungGPQ(cfg, SENSOR, 3, prior=low, kernels=BatchGPQ.kernels_of(low))
    states = np.array([[0.0, 0.0, 0.0], [3.0, 3.0, 3.0], [1.0, 0.0, 1.0]])
    assert rung.values(states) == pytest.approx(low.values(states))
    assert rung.variance(states) == pytest.approx(np.ones((3, 3)))
    # The rung above pays 1 more per step: Q* rises by 1 / (1 - gamma), the crash's by 1.
    rung.extend(Dataset(data.S, data.A, data.R + 1.0, data.S2, data.D))
    q = rung.refit()
    assert q is not None and q.prior is low
    shift = np.array([[10.0] * 3, [10.0] * 3, [1.0] * 3])
    assert q.values(states) == pytest.approx(q_star + shift, abs=1e-4)
    assert rung.variance(states) == pytest.approx(np.zeros((3, 3)), abs=1e-6)
