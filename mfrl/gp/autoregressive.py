"""Kennedy-O'Hagan autoregressive multi-fidelity GP in the recursive form of Le Gratiet & Garnier.

``f_0 ~ GP(0, k_0)``; ``f_i(x) = rho_i f_{i-1}(x) + delta_i(x)`` with ``delta_i ~ GP(0, k_i)``
independent of ``f_{i-1}``. Rung ``i``'s discrepancy is an :class:`~mfrl.gp.ExactGP` of rung
``i``'s own samples with the targets ``y - rho_i mu_{i-1}(X_i)``, where ``mu_{i-1}`` is the
posterior mean of the rung below; the predictive mean and variance are

    mu_i(x) = rho_i mu_{i-1}(x) + mu_delta_i(x),   var_i(x) = rho_i^2 var_{i-1}(x) + var_delta_i(x).

Per rung ``i >= 1``, ``(rho_i, log length scales, log signal variance, log noise variance)``
maximise that rung's log marginal likelihood (:mod:`mfrl.gp.ar_lml`) by L-BFGS-B within bounds;
rung 0 fits its kernel and noise alone. With a discrepancy whose signal-variance lower bound is
small, a lower rung that agrees everywhere is trusted (the top rung's variance where only lower
samples exist becomes small), and one that is contradicted is not.

Refits happen on the doubling schedule of :class:`~mfrl.gp.ExactGP` (rung ``i`` refits when its
``n`` reaches twice the ``n`` of its last fit), on a surprising sample if ``surprise`` is set (a
standardised residual above it; ``surprise_restarts`` and ``surprise_growth`` make those refits
cheaper and rarer), and whenever :meth:`AutoregressiveGP.fit_rung` is called. When a
rung learns or refits, the targets of the rungs above are recomputed lazily, before they are next
used (the factor is kept: only ``beta = L^{-1} T`` changes, O(n^2)).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from scipy.linalg import LinAlgError
from scipy.optimize import minimize

from mfrl.gp.ar_lml import join_params, rung_lml, split_params
from mfrl.gp.exact import ExactGP
from mfrl.gp.kernels import RBF

Backend = Literal["numpy", "jax"]


def _lml_function(backend: Backend):
    if backend == "numpy":
        return rung_lml
    if backend == "jax":
        from mfrl.gp.ar_lml_jax import rung_lml_jax

        return rung_lml_jax
    raise ValueError(f"backend must be 'numpy' or 'jax', got {backend!r}")


class AutoregressiveGP:
    """The nested autoregressive GP over ``n_rungs`` fidelities; ``m`` outputs share each rung's
    kernel (see the module docstring).

    Args:
        kernels: initial kernel per rung (``RBF`` with ``d`` length scales).
        noise_vars: initial noise variance per rung.
        bounds: per rung, ``(d + 2, 2)`` log-space bounds of ``(log l..., log s, log noise)``.
        rho: initial ``rho_i`` of rungs ``i >= 1`` (rung 0 has none).
        rho_bounds: bounds of every ``rho_i``.
        optimize: fit hyperparameters at all (refits on schedule and on surprise).
        refit: ``"doubling"`` (the schedule above) or ``"never"`` (only on surprise or asked).
        min_refit_points: smallest ``n`` at which a rung's doubling refit happens.
        max_fit_points: fit on a random subset of at most this many of a rung's points.
        restarts: extra random L-BFGS-B starts besides the current parameters.
        maxiter: L-BFGS-B iteration limit per start.
        surprise: refit a rung when a new sample's standardised residual (largest over the
            outputs, against ``var_i + noise_i``) exceeds this; ``None``: never.
        surprise_restarts: random starts of a surprise refit (besides the current parameters);
            ``None``: ``restarts``.
        surprise_growth: a surprise refits rung ``i`` only once its ``n`` exceeds its ``n`` at
            its last fit by more than this fraction (0: any new sample).
        backend: ``"numpy"`` (analytic gradient) or ``"jax"`` (autodiff) for the likelihood.
        seed: seed of the subsets and restarts.
    """

    def __init__(
        self,
        kernels: Sequence[RBF],
        noise_vars: Sequence[float],
        bounds: Sequence[np.ndarray],
        *,
        d: int,
        m: int,
        rho: float = 1.0,
        rho_bounds: tuple[float, float] = (0.0, 1.5),
        optimize: bool = True,
        refit: Literal["doubling", "never"] = "doubling",
        min_refit_points: int = 8,
        max_fit_points: int = 400,
        restarts: int = 1,
        maxiter: int = 100,
        surprise: float | None = None,
        surprise_restarts: int | None = None,
        surprise_growth: float = 0.0,
        backend: Backend = "numpy",
        seed: int | None = 0,
    ):
        if not (len(kernels) == len(noise_vars) == len(bounds) >= 1):
            raise ValueError("kernels, noise_vars and bounds need one entry per rung")
        if not rho_bounds[0] <= rho <= rho_bounds[1]:
            raise ValueError(f"rho {rho} outside rho_bounds {rho_bounds}")
        self.d, self.m = int(d), int(m)
        self.n_rungs = len(kernels)
        self.bounds = [np.asarray(b, dtype=np.float64).reshape(self.d + 2, 2) for b in bounds]
        self.rho_bounds = (float(rho_bounds[0]), float(rho_bounds[1]))
        if refit not in ("doubling", "never"):
            raise ValueError(f"refit must be 'doubling' or 'never', got {refit!r}")
        self.optimize = bool(optimize)
        self.refit = refit
        self.min_refit_points = int(min_refit_points)
        self.max_fit_points = int(max_fit_points)
        self.restarts = int(restarts)
        self.maxiter = int(maxiter)
        self.surprise = surprise
        self.surprise_restarts = restarts if surprise_restarts is None else int(surprise_restarts)
        self.surprise_growth = float(surprise_growth)
        self.backend: Backend = backend
        self._lml = _lml_function(backend)
        self._rng = np.random.default_rng(seed)
        self.gps: list[ExactGP] = []
        for k, nv in zip(kernels, noise_vars, strict=True):
            gp = ExactGP(kernel=k, noise_var=nv, optimize=False, refit="never")
            gp.fit(np.zeros((0, self.d)), np.zeros((0, self.m)))
            self.gps.append(gp)
        self._rho = [0.0] + [float(rho)] * (self.n_rungs - 1)
        self._raw = [np.zeros((0, self.m)) for _ in range(self.n_rungs)]  # observed targets
        self._stale = [False] * self.n_rungs  # targets to recompute (a lower rung changed)
        self._n_last_fit = [0] * self.n_rungs
        self._alpha: list[tuple[tuple[int, int, int], np.ndarray] | None] = [None] * self.n_rungs
        self.fit_info: list[dict[str, Any]] = [{} for _ in range(self.n_rungs)]

    # --- state ---------------------------------------------------------------------------------
    def n(self, i: int) -> int:
        """Number of samples of rung ``i``."""
        return self.gps[i].n_

    def rho(self, i: int) -> float:
        """``rho_i`` (0 for rung 0, which has no rung below)."""
        return self._rho[i]

    def noise_var(self, i: int) -> float:
        return self.gps[i].noise_var_

    def kernel(self, i: int) -> RBF:
        return self.gps[i].kernel_

    def params(self, i: int) -> np.ndarray:
        """Rung ``i``'s ``(rho, log l..., log s, log noise)``."""
        return join_params(self._rho[i], self.kernel(i), self.noise_var(i), self.d)

    def discrepancy(self, i: int) -> ExactGP:
        """Rung ``i``'s GP (``delta_i``; ``f_0`` for rung 0), its targets brought up to date."""
        self.retarget(i)
        return self.gps[i]

    def summary(self) -> list[dict[str, Any]]:
        """The fitted hyperparameters per rung (JSON-ready)."""
        out = []
        for i, gp in enumerate(self.gps):
            out.append(
                {
                    "n": gp.n_,
                    "rho": None if i == 0 else self._rho[i],
                    "length_scales": gp.kernel_.length_scales.tolist(),
                    "signal_var": gp.kernel_.signal_var,
                    "noise_var": gp.noise_var_,
                    "n_last_fit": self._n_last_fit[i],
                    "lml": self.fit_info[i].get("lml"),
                }
            )
        return out

    # --- prediction ----------------------------------------------------------------------------
    def _weights(self, i: int) -> np.ndarray:
        gp = self.gps[i]
        key = (gp.version_, gp.targets_version_, gp.n_)
        cached = self._alpha[i]
        if cached is None or cached[0] != key:
            cached = (key, gp.weights())
            self._alpha[i] = cached
        return cached[1]

    def mean(self, i: int, X) -> np.ndarray:
        """Posterior mean ``mu_i`` at ``X (q, d)``, shape ``(q, m)``: O(q n) per rung."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, self.d)
        self.retarget(i)
        out = np.zeros((len(X), self.m))
        for j in range(i + 1):
            out *= self._rho[j]
            gp = self.gps[j]
            if gp.n_:
                out += gp.kernel_(X, gp.X_) @ self._weights(j)
        return out

    def predict(self, i: int, X) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean ``(q, m)`` and latent variance ``(q,)`` of ``f_i`` at ``X (q, d)``."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, self.d)
        self.retarget(i)
        mean = np.zeros((len(X), self.m))
        var = np.zeros(len(X))
        for j in range(i + 1):
            mu, v = self.gps[j].predict(X)
            r = self._rho[j]
            mean = r * mean + mu
            var = r * r * var + v
        return mean, var

    # --- learning ------------------------------------------------------------------------------
    def retarget(self, i: int) -> None:
        """Recompute the targets of rungs ``1..i`` whose lower rungs changed since."""
        for j in range(1, i + 1):
            if not self._stale[j]:
                continue
            gp = self.gps[j]
            if gp.n_:
                gp.set_targets(self._raw[j] - self._rho[j] * self.mean(j - 1, gp.X_))
            self._stale[j] = False
            self._mark_above(j)

    def _mark_above(self, i: int) -> None:
        for k in range(i + 1, self.n_rungs):
            if self.gps[k].n_:
                self._stale[k] = True

    def add(self, i: int, x, y) -> None:
        """Add rung ``i``'s samples ``x (d,)`` or ``(k, d)`` with targets ``y (m,)`` or ``(k, m)``;
        refit on schedule or surprise."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.d)
        y = np.asarray(y, dtype=np.float64).reshape(-1, self.m)
        if len(x) != len(y):
            raise ValueError(f"{len(x)} inputs but {len(y)} targets")
        if not len(x):
            return
        self.retarget(i)
        below = self.mean(i - 1, x) if i else np.zeros_like(y)
        surprised = False
        fresh = self.gps[i].n_ + len(x) > (1.0 + self.surprise_growth) * self._n_last_fit[i]
        if self.optimize and self.surprise is not None and fresh:
            mu, var = self.predict(i, x)
            z2 = (y - mu) ** 2 / (var + self.noise_var(i))[:, None]
            surprised = bool(np.max(z2) > self.surprise**2)
        gp = self.gps[i]
        gp.add(x, y - self._rho[i] * below)
        self._raw[i] = np.vstack([self._raw[i], y])
        self._mark_above(i)
        n = gp.n_
        due = self.refit == "doubling" and n >= max(self.min_refit_points, 2 * self._n_last_fit[i])
        if self.optimize and (due or surprised):
            self.fit_rung(i, restarts=None if due else self.surprise_restarts)

    def fit_rung(self, i: int, restarts: int | None = None) -> None:
        """Maximise rung ``i``'s log marginal likelihood over its parameters (and refactorise),
        from the current parameters and ``restarts`` random starts (default ``self.restarts``)."""
        self.retarget(i)
        gp = self.gps[i]
        n = gp.n_
        self._n_last_fit[i] = n
        if n < 2:
            return
        X, Y = np.array(gp.X_), self._raw[i]
        M = self.mean(i - 1, X) if i else np.zeros_like(Y)
        if n > self.max_fit_points:
            idx = np.sort(self._rng.choice(n, self.max_fit_points, replace=False))
            X, Y, M = X[idx], Y[idx], M[idx]
        best = self._optimise(i, X, Y, M, self.restarts if restarts is None else restarts)
        if best is None:
            return
        p, lml, nit, ok = best
        rho, kern, noise = split_params(p, self.d)
        self._rho[i] = rho if i else 0.0
        gp.set_hyperparameters(kern, noise)
        if i:
            gp.set_targets(self._raw[i] - rho * self.mean(i - 1, gp.X_))
        self._mark_above(i)
        self.fit_info[i] = {"lml": lml, "n_fit": len(X), "nit": nit, "success": ok}

    def _param_bounds(self, i: int) -> np.ndarray:
        rho = self.rho_bounds if i else (0.0, 0.0)
        return np.vstack([rho, self.bounds[i]])

    def _optimise(self, i: int, X, Y, M, restarts: int):
        """Best ``(params, lml, nit, success)`` over the starts, or None if every start failed."""
        bounds = self._param_bounds(i)
        free = slice(1, None) if i == 0 else slice(None)  # rung 0 has no rho
        b = bounds[free]
        fixed = self.params(i)
        starts = [np.clip(fixed[free], b[:, 0], b[:, 1])]
        starts += [self._random_start(b, X, Y) for _ in range(restarts)]

        def objective(q):
            p = fixed.copy()
            p[free] = q
            val, grad = self._lml(p, X, Y, M)
            if not np.isfinite(val):
                return np.inf, np.zeros_like(q)
            return -val, -grad[free]

        best = None
        for q0 in starts:
            try:
                res = minimize(
                    objective,
                    q0,
                    jac=True,
                    method="L-BFGS-B",
                    bounds=b,
                    options={"maxiter": self.maxiter},
                )
            except (LinAlgError, ValueError):
                continue
            if np.isfinite(res.fun) and (best is None or res.fun < best.fun):
                best = res
        if best is None:
            return None
        p = fixed.copy()
        p[free] = best.x
        return p, -float(best.fun), int(best.nit), bool(best.success)

    def _random_start(self, b: np.ndarray, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """A uniform start in the bounds, length scales within a data-scaled box."""
        lo, hi = b[:, 0].copy(), b[:, 1].copy()
        k = len(b) - (self.d + 2)  # 1 if rho is free
        span = np.ptp(X, axis=0)
        span = np.where(span > 0, span, 1.0)
        ls = slice(k, k + self.d)
        lo[ls] = np.clip(np.log(0.05 * span), lo[ls], hi[ls])
        hi[ls] = np.clip(np.log(2.0 * span), lo[ls], hi[ls])
        v = float(np.mean(np.var(Y, axis=0))) if len(Y) > 1 else 1.0
        if v > 0:
            hi[-1] = np.clip(math.log(0.5 * v), lo[-1], hi[-1])
        return self._rng.uniform(lo, hi)
