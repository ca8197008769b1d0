"""The learned transition model: a GP over the vehicle's velocity, turned into a tabular MDP.

The GP predicts the velocity ``(s' - s) / Delta_i`` (thesis eq. 4.4) from the input
``(x, y, a_x, a_y)``, measured in units of the rung's nominal speed ``cell_size / Delta_i``, so one
model serves rungs with different cells and time steps: a free move is 1 along the action's
direction on every rung, a blocked move 0. The prior mean is the commanded velocity
(``prior_mean = "commanded"``) or zero; the GP learns the residual. Variances are in the same
units (a variance of 0.01 is a standard deviation of a tenth of a move). On a rung's grid the
predicted Gaussian of the next position is integrated over each cell of a small window around its
mean, giving the transition probabilities the planner needs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from scipy.special import ndtr

from mfrl.core import ACTIONS, Rewards
from mfrl.gp import RBF, ExactGP, PosteriorCache
from mfrl.planning import TabularModel
from mfrl.world.grid import OccupancyGrid


def features(positions: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """GP inputs ``(x, y, a_x, a_y)`` for positions ``(n, 2)`` and action indices ``(n,)``."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    return np.hstack([positions, ACTIONS[np.asarray(actions, dtype=np.int64).reshape(-1)]])


class GPSettings(Protocol):
    """The GP's hyperparameters and fitting options: :class:`mfrl.config.GPConfig` (whose
    defaults are the model's; docs/config.md)."""

    length_scales: Sequence[float]
    signal_var: float
    noise_var: float
    optimize: bool
    refit: str
    restarts: int
    max_fit_points: int
    length_scale_bounds: Sequence[Sequence[float]]
    signal_var_bounds: Sequence[float]
    noise_var_bounds: Sequence[float]


class VelocityModel:
    """One GP over velocity, pooled over every rung's samples (the thesis's model).

    ``gp`` holds the hyperparameters, their bounds and the fitting options (``cfg.gp``);
    ``prior_mean`` is ``"commanded"`` or ``"zero"``.
    """

    def __init__(self, gp: GPSettings, *, prior_mean: str = "commanded", seed: int = 0):
        kernel = RBF(length_scales=list(gp.length_scales), signal_var=gp.signal_var)
        bounds = np.log([*gp.length_scale_bounds, gp.signal_var_bounds, gp.noise_var_bounds])
        self.gp = ExactGP(
            kernel=kernel,
            noise_var=gp.noise_var,
            optimize=gp.optimize,
            restarts=gp.restarts,
            seed=seed,
            refit=gp.refit,
            max_fit_points=gp.max_fit_points,
            bounds=bounds,
            maxiter=100,
        )
        self.gp.fit(np.zeros((0, 4)), np.zeros((0, 2)))
        self.prior_mean = prior_mean

    def prior(self, actions: np.ndarray) -> np.ndarray:
        """Prior mean velocity of each action in nominal-speed units: commanded, or zero."""
        actions = np.asarray(actions, dtype=np.int64).reshape(-1)
        if self.prior_mean == "zero":
            return np.zeros((len(actions), 2))
        return ACTIONS[actions]

    def add(self, state, action: int, next_state, dt: float, speed: float) -> None:
        """Record one observed transition of a rung with time step ``dt`` and nominal ``speed``."""
        v = (np.asarray(next_state, float) - np.asarray(state, float)) / (dt * speed)
        residual = v - self.prior([action])[0]
        self.gp.add(features(state, [action]), residual[None, :])

    @property
    def n(self) -> int:
        return self.gp.n_

    def variance(self, state, action: int) -> float:
        """Latent predictive variance of the velocity at ``(state, action)`` (nominal units)."""
        _, var = self.gp.predict(features(state, [action]))
        return float(var[0])


class RungModel:
    """The velocity model seen on one rung's grid: posterior over all its state-action pairs."""

    def __init__(self, model: VelocityModel, grid: OccupancyGrid, dt: float, speed: float):
        self.model = model
        self.grid = grid
        self.dt = dt
        self.speed = speed
        S = grid.n_cells
        A = len(ACTIONS)
        centres = grid.centres()
        self._centres = centres
        self._queries = features(np.repeat(centres, A, axis=0), np.tile(np.arange(A), S))
        self._prior = np.tile(model.prior(np.arange(A)), (S, 1))
        self.cache = PosteriorCache(model.gp, self._queries)

    def sync(self) -> None:
        self.cache.sync()

    @property
    def n_states(self) -> int:
        return self.grid.n_cells

    def variance(self) -> np.ndarray:
        """Latent predictive variance of every state-action (nominal units), shape ``(S, A)``."""
        return self.cache.var.reshape(self.n_states, -1)

    def velocity(self) -> np.ndarray:
        """Predicted mean velocity of every state-action in m/s, shape ``(S, A, 2)``."""
        u = self.cache.mean + self._prior
        return (u * self.speed).reshape(self.n_states, len(ACTIONS), 2)

    def tabular(self, rewards: Rewards, goal_cell: int, max_window: int = 2) -> TabularModel:
        """Transition probabilities on the grid, with the scene's known reward dynamics.

        The next position of ``(s, a)`` is Gaussian with mean ``s + v Delta`` and variance
        ``(latent + noise variance) (speed Delta)^2`` per axis. Its mass is integrated over the
        cells of a ``(2w+1)^2`` window around the mean; mass off the grid is a blocked move.
        A successor equal to ``s`` (the vehicle did not move) earns the collision reward, the goal
        earns the goal reward, any other cell the step reward.
        """
        S, A = self.n_states, len(ACTIONS)
        std = (
            np.sqrt(self.cache.var + self.model.gp.noise_var_).reshape(S, A) * self.speed * self.dt
        )
        return gaussian_tabular(
            self.grid, self.velocity() * self.dt, std, rewards, goal_cell, max_window
        )


class SelectedRungModel:
    """One GP per rung, seen on rung ``i``'s grid (the GP-VI-MFRL model choice): each
    state-action takes the model of the highest rung whose latent variance there is below
    ``psi``, and rung ``i``'s own model where none is. ``source()`` says which rung that was."""

    def __init__(self, views: list[RungModel], own: int, psi: float):
        self.views = views
        self.own = own
        self.psi = psi
        self.grid = views[0].grid
        self.dt = views[0].dt
        self.speed = views[0].speed

    def sync(self) -> None:
        for v in self.views:
            v.sync()

    @property
    def n_states(self) -> int:
        return self.grid.n_cells

    def source(self) -> np.ndarray:
        """The rung whose model each state-action uses, shape ``(S, A)``."""
        src = np.full((self.n_states, len(ACTIONS)), self.own)
        chosen = np.zeros(src.shape, dtype=bool)
        for j in range(len(self.views) - 1, -1, -1):
            ok = ~chosen & (self.views[j].variance() < self.psi)
            src[ok] = j
            chosen |= ok
        return src

    def _pick(self, arrays: list[np.ndarray], src: np.ndarray) -> np.ndarray:
        out = np.array(arrays[self.own], copy=True)
        for j, arr in enumerate(arrays):
            out[src == j] = arr[src == j]
        return out

    def variance(self) -> np.ndarray:
        return self._pick([v.variance() for v in self.views], self.source())

    def velocity(self) -> np.ndarray:
        return self._pick([v.velocity() for v in self.views], self.source())

    def tabular(self, rewards: Rewards, goal_cell: int, max_window: int = 2) -> TabularModel:
        src = self.source()
        var = [v.variance() + v.model.gp.noise_var_ for v in self.views]
        std = np.sqrt(self._pick(var, src)) * self.speed * self.dt
        vel = self._pick([v.velocity() for v in self.views], src)
        return gaussian_tabular(self.grid, vel * self.dt, std, rewards, goal_cell, max_window)


class DiscrepancyModels:
    """The autoregressive multi-fidelity GP (Kennedy & O'Hagan, with rho = 1): the velocity of
    rung ``i`` is ``f_i = f_{i-1} + delta_i``; ``delta_0`` is rung 0's GP, and ``delta_i`` a GP
    of rung ``i``'s samples with the targets ``y - mean(f_{i-1})(x)``, so the rung below supplies
    the prior mean of the rung above. Variances add (independent GPs). When a lower rung learns,
    the targets of the rungs above are recomputed before they are used (the factor does not
    change: only ``L^{-1} Y``)."""

    def __init__(self, models: list[VelocityModel]):
        self.models = models
        self.raw = [np.zeros((0, 2)) for _ in models]  # residuals from the prior, per rung
        self.stale = [False] * len(models)
        self.version = [0] * len(models)  # bumped when a rung's targets are recomputed

    def mean(self, i: int, X: np.ndarray) -> np.ndarray:
        """Posterior mean of ``f_i`` (residual from the prior) at inputs ``X``."""
        self.retarget(i)
        out = np.zeros((len(X), 2))
        for m in self.models[: i + 1]:
            out += m.gp.predict(X)[0]
        return out

    def variance(self, i: int, state, action: int) -> float:
        self.retarget(i)
        x = features(state, [action])
        return float(sum(m.gp.predict(x)[1][0] for m in self.models[: i + 1]))

    def add(self, i: int, state, action: int, next_state, dt: float, speed: float) -> None:
        model = self.models[i]
        v = (np.asarray(next_state, float) - np.asarray(state, float)) / (dt * speed)
        y = v - model.prior([action])[0]
        x = features(state, [action])
        below = self.mean(i - 1, x)[0] if i > 0 else np.zeros(2)
        self.retarget(i)
        model.gp.add(x, (y - below)[None, :])
        self.raw[i] = np.vstack([self.raw[i], y])
        for j in range(i + 1, len(self.models)):
            self.stale[j] = True

    def retarget(self, i: int) -> None:
        """Recompute the targets of rungs ``1..i`` whose lower rungs learned since."""
        for j in range(1, i + 1):
            if not self.stale[j]:
                continue
            gp = self.models[j].gp
            n = gp.n_
            if n:
                T = self.raw[j] - self.mean(j - 1, gp.X_)
                gp._Y[:n] = T
                B = np.ascontiguousarray(T)
                gp._L.solve(B)
                gp._B[:n] = B
            self.stale[j] = False
            self.version[j] += 1
            for k in range(j + 1, len(self.models)):
                self.stale[k] = True


class DiscrepancyRungModel:
    """:class:`DiscrepancyModels`' ``f_i`` seen on a rung's grid (the planner's view)."""

    def __init__(self, dm: DiscrepancyModels, i: int, grid: OccupancyGrid, dt: float, speed):
        self.dm = dm
        self.i = i
        self.grid = grid
        self.dt = dt
        self.speed = speed
        self.views = [RungModel(m, grid, dt, speed) for m in dm.models[: i + 1]]
        self._seen = [-1] * (i + 1)

    @property
    def n_states(self) -> int:
        return self.grid.n_cells

    def sync(self) -> None:
        self.dm.retarget(self.i)
        for j, v in enumerate(self.views):
            v.sync()
            if self._seen[j] != self.dm.version[j]:  # targets changed: mean = V^T L^{-1} Y
                gp = v.model.gp
                v.cache.mean[:] = v.cache.V_.T @ gp._B[: gp.n_] if gp.n_ else 0.0
                self._seen[j] = self.dm.version[j]

    def variance(self) -> np.ndarray:
        return np.sum([v.variance() for v in self.views], axis=0)

    def velocity(self) -> np.ndarray:
        out = self.views[0].velocity().copy()
        for v in self.views[1:]:
            out += (v.cache.mean * self.speed).reshape(out.shape)
        return out

    def tabular(self, rewards: Rewards, goal_cell: int, max_window: int = 2) -> TabularModel:
        noise = self.views[-1].model.gp.noise_var_
        std = np.sqrt(self.variance() + noise) * self.speed * self.dt
        return gaussian_tabular(
            self.grid, self.velocity() * self.dt, std, rewards, goal_cell, max_window
        )


def gaussian_tabular(
    grid: OccupancyGrid,
    move: np.ndarray,
    std: np.ndarray,
    rewards: Rewards,
    goal_cell: int,
    max_window: int = 2,
) -> TabularModel:
    """The tabular MDP of Gaussian moves: mean displacement ``move (S, A, 2)`` in metres and
    standard deviation ``std (S, A)`` in metres per axis, integrated over the grid's cells (see
    :meth:`RungModel.tabular`)."""
    S, A = std.shape
    nx, ny = grid.shape
    c = grid.cell_size
    mean_next = grid.centres()[:, None, :] + move  # (S, A, 2)
    w = int(np.clip(np.ceil(3.0 * std.max() / c - 0.5), 1, max_window))
    offs = np.arange(-w, w + 1)
    x0, y0 = grid.origin
    # Index of the cell containing the mean, then the window's cells per axis.
    cx = np.floor((mean_next[..., 0] - x0) / c).astype(np.int64)
    cy = np.floor((mean_next[..., 1] - y0) / c).astype(np.int64)
    ix = cx[..., None] + offs  # (S, A, K)
    iy = cy[..., None] + offs
    px = _interval_mass(x0 + ix * c, c, mean_next[..., 0, None], std[..., None])
    py = _interval_mass(y0 + iy * c, c, mean_next[..., 1, None], std[..., None])
    inside_x = (ix >= 0) & (ix < nx)
    inside_y = (iy >= 0) & (iy < ny)
    prob = (px * inside_x)[..., :, None] * (py * inside_y)[..., None, :]  # (S, A, K, K)
    K = len(offs)
    succ = np.clip(ix, 0, nx - 1)[..., :, None] * ny + np.clip(iy, 0, ny - 1)[..., None, :]
    prob = prob.reshape(S, A, K * K)
    succ = succ.reshape(S, A, K * K)
    # Mass outside the window's in-grid cells: the move is blocked, the vehicle stays.
    stay = np.clip(1.0 - prob.sum(axis=-1, keepdims=True), 0.0, 1.0)
    here = np.broadcast_to(np.arange(S)[:, None, None], (S, A, 1))
    prob = np.concatenate([prob, stay], axis=-1)
    succ = np.concatenate([succ, here], axis=-1)
    prob /= prob.sum(axis=-1, keepdims=True)
    reward = np.full(succ.shape, rewards.step)
    reward[succ == here] = rewards.collision
    reward[succ == goal_cell] = rewards.goal
    terminal = np.zeros(S, dtype=bool)
    terminal[goal_cell] = True
    return TabularModel(succ=succ, prob=prob, reward=reward, terminal=terminal)


def _interval_mass(lo: np.ndarray, width: float, mu: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Gaussian mass of the intervals ``[lo, lo + width)``."""
    std = np.maximum(std, 1e-9)
    return ndtr((lo + width - mu) / std) - ndtr((lo - mu) / std)
