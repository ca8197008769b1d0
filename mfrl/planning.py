"""Value iteration on a rung's grid.

The model is a sparse tabular MDP: from each state-action pair a handful of successor cells
(``succ``), their probabilities (``prob``) and the reward of each successor (``reward``). The goal
cells are absorbing with value 0. Each sweep is one sparse matrix-vector product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True, eq=False)
class TabularModel:
    """A sparse MDP: ``prob[s, a, w]`` of moving to ``succ[s, a, w]`` with ``reward[s, a, w]``."""

    succ: np.ndarray  # int64 (S, A, W)
    prob: np.ndarray  # float (S, A, W), rows sum to 1
    reward: np.ndarray  # float (S, A, W)
    terminal: np.ndarray  # bool (S,): absorbing states with value 0

    @property
    def n_states(self) -> int:
        return self.succ.shape[0]

    @property
    def n_actions(self) -> int:
        return self.succ.shape[1]


@dataclass(frozen=True, eq=False)
class Plan:
    """The planner's output: state values, action values and the greedy policy."""

    V: np.ndarray  # (S,)
    Q: np.ndarray  # (S, A)
    policy: np.ndarray  # (S,) int
    sweeps: int
    residual: float


def value_iteration(
    model: TabularModel,
    gamma: float = 0.99,
    tol: float = 1e-3,
    max_sweeps: int = 10_000,
    V0: np.ndarray | None = None,
    priority: np.ndarray | None = None,
) -> Plan:
    """Iterate the Bellman optimality operator until ``max |V_k+1 - V_k| <= tol``.

    ``V0`` warm-starts the iteration (for example with the last plan's values). ``priority``
    (S, A) breaks ties: among actions within ``tol`` of the best, the policy takes the one of
    highest priority (without it, the first).
    """
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"discount gamma must be in [0, 1), got {gamma}")
    S, A, W = model.succ.shape
    live = ~model.terminal
    # Expected immediate reward and the transition matrix of the live states only.
    expected_r = np.einsum("saw,saw->sa", model.prob, model.reward)
    expected_r[model.terminal] = 0.0
    rows = np.repeat(np.arange(S * A), W)
    P = sp.csr_matrix((model.prob.ravel(), (rows, model.succ.ravel())), shape=(S * A, S))
    gP = gamma * P
    V = np.zeros(S) if V0 is None else np.array(V0, dtype=float, copy=True)
    V[~live] = 0.0
    residual = np.inf
    sweeps = 0
    while sweeps < max_sweeps:
        Q = expected_r + (gP @ V).reshape(S, A)
        V_new = Q.max(axis=1)
        V_new[~live] = 0.0
        residual = float(np.max(np.abs(V_new - V)))
        V = V_new
        sweeps += 1
        if residual <= tol:
            break
    Q = expected_r + (gP @ V).reshape(S, A)
    Q[~live] = 0.0
    return Plan(V=V, Q=Q, policy=greedy(Q, tol, priority), sweeps=sweeps, residual=residual)


def greedy(Q: np.ndarray, tol: float = 0.0, priority: np.ndarray | None = None) -> np.ndarray:
    """The greedy action of every state; ties (within ``tol`` of the best) go to the action of
    highest ``priority`` (S, A), or to the first without one."""
    if priority is None:
        return Q.argmax(axis=1)
    ties = Q.max(axis=1, keepdims=True) - tol <= Q
    return np.where(ties, priority, -np.inf).argmax(axis=1)
