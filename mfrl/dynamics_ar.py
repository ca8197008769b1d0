"""The autoregressive multi-fidelity velocity model (:class:`mfrl.gp.AutoregressiveGP`) for the
planner: rung ``i``'s velocity is ``rho_i`` times rung ``i - 1``'s plus a discrepancy GP.

As in :class:`mfrl.dynamics.VelocityModel`, the GP's input is ``(x, y, a_x, a_y)``, its output
the velocity in nominal-move units minus the prior mean (the commanded velocity, or zero). So
``rho_i`` scales what the lower rung learned beyond the prior (walls, drift): ``rho_i = 0`` takes
nothing from it, ``rho_i = 1`` all of it. :class:`ARVelocityModels` takes every rung's samples;
:class:`ARRungModel` is rung ``i``'s posterior over its grid's state-actions, kept current sample
by sample (one :class:`~mfrl.gp.PosteriorCache` per rung ``0..i`` on the grid's queries; when a
rung's targets change, its cached mean is recomputed from the kept ``V``, O(nQ)).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mfrl.core import ACTIONS, Rewards
from mfrl.dynamics import GPSettings, features, gaussian_tabular
from mfrl.gp import RBF, AutoregressiveGP, PosteriorCache
from mfrl.gp.autoregressive import Backend
from mfrl.planning import TabularModel
from mfrl.world.grid import OccupancyGrid

#: Default lower bound of a discrepancy's signal variance: small, so that a lower rung that
#: agrees everywhere is trusted (a standard deviation of a hundredth of a move).
DELTA_SIGNAL_VAR_MIN = 1e-4


class ARVelocityModels:
    """The autoregressive velocity model over ``n_rungs`` rungs (rung 0 cheapest).

    ``gp`` gives the initial kernel, the bounds and the fitting options (``cfg.gp``); rung 0 uses
    them as they are, the discrepancies of rungs ``i >= 1`` the same except their signal
    variance: initially ``delta_signal_var`` (default ``gp.signal_var``), bounded below by
    ``delta_signal_var_min``. ``rho_i`` starts at ``rho`` within ``rho_bounds``. With
    ``gp.optimize`` false nothing is fitted; ``refit = "never"`` fits only when :meth:`refit`
    or a surprising sample (``surprise``, ``surprise_restarts``, ``surprise_growth``: see
    :class:`~mfrl.gp.AutoregressiveGP`) asks.
    """

    def __init__(
        self,
        gp: GPSettings,
        n_rungs: int,
        *,
        prior_mean: str = "commanded",
        seed: int = 0,
        rho: float = 1.0,
        rho_bounds: tuple[float, float] = (0.0, 1.5),
        delta_signal_var: float | None = None,
        delta_signal_var_min: float = DELTA_SIGNAL_VAR_MIN,
        surprise: float | None = None,
        surprise_restarts: int | None = None,
        surprise_growth: float = 0.0,
        backend: Backend = "numpy",
    ):
        if prior_mean not in ("commanded", "zero"):
            raise ValueError(f"prior_mean must be 'commanded' or 'zero', got {prior_mean!r}")
        base = np.log([*gp.length_scale_bounds, gp.signal_var_bounds, gp.noise_var_bounds])
        delta = base.copy()
        delta[-2] = np.log([delta_signal_var_min, gp.signal_var_bounds[1]])
        s0 = gp.signal_var if delta_signal_var is None else delta_signal_var
        kernels = [RBF(list(gp.length_scales), gp.signal_var)]
        kernels += [RBF(list(gp.length_scales), s0) for _ in range(n_rungs - 1)]
        self.model = AutoregressiveGP(
            kernels,
            [gp.noise_var] * n_rungs,
            [base] + [delta] * (n_rungs - 1),
            d=4,
            m=2,
            rho=rho,
            rho_bounds=rho_bounds,
            optimize=gp.optimize,
            refit=gp.refit,
            max_fit_points=gp.max_fit_points,
            restarts=gp.restarts,
            maxiter=100,
            surprise=surprise,
            surprise_restarts=surprise_restarts,
            surprise_growth=surprise_growth,
            backend=backend,
            seed=seed,
        )
        self.prior_mean = prior_mean
        self.n_rungs = n_rungs

    def prior(self, actions: np.ndarray) -> np.ndarray:
        """Prior mean velocity of each action in nominal-speed units: commanded, or zero."""
        actions = np.asarray(actions, dtype=np.int64).reshape(-1)
        if self.prior_mean == "zero":
            return np.zeros((len(actions), 2))
        return ACTIONS[actions]

    def add(self, i: int, state, action: int, next_state, dt: float, speed: float) -> None:
        """Record one transition of rung ``i`` (time step ``dt``, nominal ``speed``)."""
        v = (np.asarray(next_state, float) - np.asarray(state, float)) / (dt * speed)
        self.model.add(i, features(state, [action]), v - self.prior([action])[0])

    def n(self, i: int) -> int:
        return self.model.n(i)

    def variance(self, i: int, state, action: int) -> float:
        """Latent predictive variance of rung ``i``'s velocity at ``(state, action)``."""
        return float(self.model.predict(i, features(state, [action]))[1][0])

    def velocity(self, i: int, state, action: int) -> np.ndarray:
        """Predicted mean velocity of rung ``i`` at ``(state, action)`` in nominal units."""
        return self.model.mean(i, features(state, [action]))[0] + self.prior([action])[0]

    def noise_var(self, i: int) -> float:
        return self.model.noise_var(i)

    def rho(self, i: int) -> float:
        return self.model.rho(i)

    def refit(self, i: int | None = None) -> None:
        """Refit rung ``i``'s hyperparameters now (every rung, bottom up, if ``None``)."""
        for j in range(self.n_rungs) if i is None else [i]:
            self.model.fit_rung(j)

    def summary(self) -> dict[str, Any]:
        """Fitted hyperparameters per rung: ``{"rungs": [{n, rho, length_scales, ...}, ...]}``."""
        return {"backend": self.model.backend, "rungs": self.model.summary()}


class _RungCache:
    """A :class:`PosteriorCache` of one rung's GP whose mean follows retargeting."""

    def __init__(self, gp, queries: np.ndarray):
        self.gp = gp
        self.cache = PosteriorCache(gp, queries)
        self._targets = gp.targets_version_

    def sync(self) -> None:
        self.cache.sync()
        gp = self.gp
        if self._targets != gp.targets_version_:
            n = gp.n_
            self.cache.mean[:] = self.cache.V_.T @ gp.beta_ if n else 0.0
            self._targets = gp.targets_version_


class ARRungModel:
    """Rung ``i`` of :class:`ARVelocityModels` seen on its grid: the planner's view, with the
    interface of :class:`mfrl.dynamics.RungModel`."""

    def __init__(self, models: ARVelocityModels, i: int, grid: OccupancyGrid, dt: float, speed):
        self.models = models
        self.i = i
        self.grid = grid
        self.dt = dt
        self.speed = speed
        S, A = grid.n_cells, len(ACTIONS)
        self._queries = features(np.repeat(grid.centres(), A, axis=0), np.tile(np.arange(A), S))
        self._prior = np.tile(models.prior(np.arange(A)), (S, 1))
        self._caches = [_RungCache(models.model.gps[j], self._queries) for j in range(i + 1)]
        self._mean = np.zeros((S * A, 2))
        self._var = np.zeros(S * A)
        self.sync()

    @property
    def n_states(self) -> int:
        return self.grid.n_cells

    def sync(self) -> None:
        """Bring the posterior over the grid up to date (retargets the rungs below first)."""
        model = self.models.model
        model.retarget(self.i)
        self._mean[:] = 0.0
        self._var[:] = 0.0
        for j, c in enumerate(self._caches):
            c.sync()
            r = model.rho(j)
            self._mean *= r
            self._mean += c.cache.mean
            self._var *= r * r
            self._var += c.cache.var

    def variance(self) -> np.ndarray:
        """Latent predictive variance of every state-action (nominal units), shape ``(S, A)``."""
        return self._var.reshape(self.n_states, -1)

    def velocity(self) -> np.ndarray:
        """Predicted mean velocity of every state-action in m/s, shape ``(S, A, 2)``."""
        u = self._mean + self._prior
        return (u * self.speed).reshape(self.n_states, len(ACTIONS), 2)

    def tabular(self, rewards: Rewards, goal_cell: int, max_window: int = 2) -> TabularModel:
        """Transition probabilities as :meth:`mfrl.dynamics.RungModel.tabular`, with rung ``i``'s
        noise variance."""
        noise = self.models.noise_var(self.i)
        std = np.sqrt(self.variance() + noise) * self.speed * self.dt
        return gaussian_tabular(
            self.grid, self.velocity() * self.dt, std, rewards, goal_cell, max_window
        )
