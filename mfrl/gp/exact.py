"""Exact GP regression whose Cholesky factor is extended in place, one sample at a time."""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from scipy.linalg import LinAlgError, blas, cho_solve, solve_triangular
from scipy.optimize import minimize

from mfrl.gp._linalg import MIN_CAPACITY, PackedLower, cholesky_jitter, grown_capacity
from mfrl.gp.kernels import RBF

_LOG_2PI = math.log(2.0 * math.pi)
#: Default log-space bounds (low, high) of length scales, signal variance and noise variance.
DEFAULT_BOUNDS = {
    "length_scale": (math.log(1e-3), math.log(1e5)),
    "signal_var": (math.log(1e-5), math.log(1e5)),
    "noise_var": (math.log(1e-6), math.log(1e5)),
}


class ExactGP:
    """Zero-mean exact GP regression; ``m`` outputs share one kernel and one noise variance.

    The lower Cholesky factor ``L`` of ``K + noise_var * I`` lives in a preallocated packed
    buffer (row ``i`` holds ``L[i, :i+1]``, n(n+1)/2 floats; the row capacity doubles when full).
    ``add`` appends rows in O(n^2) per sample; ``beta = L^{-1} Y`` is kept alongside, so
    prediction and :class:`~mfrl.gp.PosteriorCache` need no O(n^3) work.

    Args:
        kernel: covariance function (default: isotropic ``RBF(1.0)``).
        noise_var: observation noise variance (initial value if ``optimize``).
        optimize: maximise the log marginal likelihood over ``(kernel.theta, log noise_var)``.
        restarts: extra random L-BFGS-B starts besides the current hyperparameters.
        seed: seed of the generator for subsets and restarts.
        refit: ``"doubling"`` re-optimises in :meth:`add` whenever ``n`` reaches twice the ``n`` of
            the last fit (and at least ``min_refit_points``); ``"never"`` keeps hyperparameters.
            Refits only happen when ``optimize`` is true.
        max_fit_points: optimise on a random subset of at most this many points.
        bounds: ``(p + 1, 2)`` log-space bounds of ``(theta..., log noise_var)``; default
            :data:`DEFAULT_BOUNDS`.
        min_refit_points: smallest ``n`` at which a doubling refit happens.
        maxiter: L-BFGS-B iteration limit per start.
    """

    def __init__(
        self,
        kernel: RBF | None = None,
        noise_var: float = 1e-2,
        optimize: bool = True,
        restarts: int = 2,
        seed: int | None = 0,
        refit: Literal["doubling", "never"] = "doubling",
        max_fit_points: int = 1000,
        bounds=None,
        *,
        min_refit_points: int = 8,
        maxiter: int = 200,
    ):
        if not (np.isfinite(noise_var) and noise_var > 0):
            raise ValueError(f"noise_var must be positive, got {noise_var}")
        if refit not in ("doubling", "never"):
            raise ValueError(f"refit must be 'doubling' or 'never', got {refit!r}")
        if restarts < 0 or max_fit_points < 1 or maxiter < 1:
            raise ValueError("restarts must be >= 0, max_fit_points and maxiter >= 1")
        self.kernel = kernel if kernel is not None else RBF(1.0)
        self.noise_var = float(noise_var)
        self.optimize = bool(optimize)
        self.restarts = int(restarts)
        self.seed = seed
        self.refit = refit
        self.max_fit_points = int(max_fit_points)
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=np.float64)
        self.min_refit_points = int(min_refit_points)
        self.maxiter = int(maxiter)

        self.kernel_: RBF = self.kernel
        self.noise_var_: float = self.noise_var
        self.jitter_: float = 0.0  # diagonal jitter the current factor needed (usually 0)
        self.version_: int = 0
        self.targets_version_: int = 0  # bumped by set_targets
        self.n_: int = 0
        self.fit_info_: dict[str, Any] = {}
        self._rng = np.random.default_rng(seed)
        self._d: int | None = None
        self._m: int = 1
        self._y1d: bool = True
        self._cap = 0
        self._X = np.zeros((0, 0))
        self._Y = np.zeros((0, 1))
        self._B = np.zeros((0, 1))  # beta = L^{-1} Y
        self._L = PackedLower(MIN_CAPACITY)
        self._n_last_fit = 0

    # --- data views ----------------------------------------------------------------------------
    @staticmethod
    def _ro(a: np.ndarray) -> np.ndarray:
        v = a.view()
        v.setflags(write=False)
        return v

    @property
    def X_(self) -> np.ndarray:  # noqa: N802
        """Training inputs ``(n, d)`` (read-only view; stale after the next add/fit)."""
        return self._ro(self._X[: self.n_])

    @property
    def Y_(self) -> np.ndarray:  # noqa: N802
        """Training targets ``(n, m)`` (read-only view; stale after the next add/fit)."""
        return self._ro(self._Y[: self.n_])

    @property
    def L_(self) -> np.ndarray:  # noqa: N802
        """Lower Cholesky factor ``(n, n)`` of ``K + (noise_var_ + jitter_) I`` (a dense copy)."""
        return self._L.to_dense()

    @property
    def beta_(self) -> np.ndarray:
        """Whitened targets ``L^{-1} Y`` of shape ``(n, m)`` (read-only view)."""
        return self._ro(self._B[: self.n_])

    @property
    def n_outputs_(self) -> int:
        return self._m

    @property
    def theta_(self) -> np.ndarray:
        """Current log hyperparameters ``(kernel_.theta..., log noise_var_)``."""
        return np.append(self.kernel_.theta, math.log(self.noise_var_))

    # --- buffers -------------------------------------------------------------------------------
    def _allocate(self, cap: int) -> None:
        d, m = self._d or 0, self._m
        self._cap = cap
        self._X = np.zeros((cap, d))
        self._Y = np.zeros((cap, m))
        self._B = np.zeros((cap, m))
        self._L = PackedLower(cap)

    def _ensure_capacity(self, n_needed: int) -> None:
        if n_needed <= self._cap:
            return
        cap = grown_capacity(self._cap, n_needed)
        n = self.n_
        for name in ("_X", "_Y", "_B"):
            old = getattr(self, name)
            new = np.zeros((cap, old.shape[1]))
            new[:n] = old[:n]
            setattr(self, name, new)
        self._L.reserve(cap)
        self._cap = cap

    # --- fitting -------------------------------------------------------------------------------
    def fit(self, X, Y) -> ExactGP:
        """Fit on ``X (n, d)`` and ``Y (n,)`` or ``(n, m)``; ``n == 0`` gives the prior."""
        X = np.asarray(X, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        if X.ndim != 2:
            raise ValueError(f"X must have shape (n, d), got {X.shape}")
        if Y.ndim not in (1, 2) or Y.shape[0] != X.shape[0]:
            raise ValueError(f"Y must have shape (n,) or (n, m) with n={X.shape[0]}, got {Y.shape}")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
            raise ValueError("X and Y must be finite")
        n, d = X.shape
        self.kernel._check_dims(d)
        self._d, self._y1d = d, Y.ndim == 1
        Y2 = Y[:, None] if self._y1d else Y
        self._m = Y2.shape[1]
        self._allocate(grown_capacity(0, n + 1))
        self._X[:n] = X
        self._Y[:n] = Y2
        self.n_ = n
        self.kernel_, self.noise_var_ = self.kernel, self.noise_var
        self.fit_info_ = {}
        if self.optimize and n >= 2:
            self._optimize(self.theta_)
        self._factorize()
        return self

    def _factorize(self) -> None:
        """Factorise all n points with the current hyperparameters; bumps ``version_``."""
        n = self.n_
        self.jitter_ = 0.0
        self._L.n = 0
        if n:
            A = self.kernel_(self._X[:n])
            A[np.diag_indices(n)] += self.noise_var_
            Lf, self.jitter_ = cholesky_jitter(A)
            del A
            self._L.set_dense(Lf)
            self._B[:n] = solve_triangular(Lf, self._Y[:n], lower=True, check_finite=False)
        self._n_last_fit = n
        self.version_ += 1

    def add(self, x, y) -> None:
        """Append one sample (``x (d,)``, ``y`` scalar or ``(m,)``) or a few rows ``(k, d)``.

        Extends the factor in place in O(n^2 k). With ``refit="doubling"`` (and ``optimize``),
        re-optimises and refactorises when ``n`` reaches twice the ``n`` of the last fit.
        """
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        x2 = x.reshape(1, -1) if x.ndim <= 1 else x
        if x2.ndim != 2:
            raise ValueError(f"x must have shape (d,) or (k, d), got {x.shape}")
        k = x2.shape[0]
        if self.version_ == 0:  # never fitted: start from the prior with inferred shapes
            if k == 0 or y.size % k:
                raise ValueError(f"cannot infer outputs from x {x.shape} and y {y.shape}")
            m = y.size // k
            y_shape = (0,) if y.ndim < 2 and m == 1 else (0, m)
            self.fit(np.zeros((0, x2.shape[1])), np.zeros(y_shape))
        if x2.shape[1] != self._d:
            raise ValueError(f"x must have {self._d} columns, got shape {x.shape}")
        if y.size != k * self._m:
            raise ValueError(f"y must hold {k} x {self._m} values, got shape {y.shape}")
        if k == 0:
            return
        y2 = y.reshape(k, self._m)
        if not (np.all(np.isfinite(x2)) and np.all(np.isfinite(y2))):
            raise ValueError("x and y must be finite")

        n = self.n_
        self._ensure_capacity(n + k)
        B = self._B
        Z = self.kernel_(self._X[:n], x2)  # (n, k) -> L^{-1} k(X, x)
        self._L.solve(Z)
        S = self.kernel_(x2)
        S[np.diag_indices(k)] += self.noise_var_ + self.jitter_
        S -= Z.T @ Z  # Schur complement; its eigenvalues are >= noise_var_ in exact arithmetic
        r = y2 - Z.T @ B[:n]
        rows = np.zeros((k, n + k))
        rows[:, :n] = Z.T
        if k == 1:
            dd = math.sqrt(max(S[0, 0], self.noise_var_ + self.jitter_))
            rows[0, n] = dd
            B[n] = r[0] / dd
        else:
            L22, _ = cholesky_jitter(S)
            rows[:, n:] = L22
            B[n : n + k] = solve_triangular(L22, r, lower=True, check_finite=False)
        self._L.append_rows(rows)
        self._X[n : n + k] = x2
        self._Y[n : n + k] = y2
        self.n_ = n + k
        if (
            self.refit == "doubling"
            and self.optimize
            and self.n_ >= max(self.min_refit_points, 2 * self._n_last_fit)
        ):
            self._optimize(self.theta_)
            self._factorize()

    # --- targets and hyperparameters set from outside (the autoregressive GP's rungs) ------------
    def set_targets(self, Y) -> None:
        """Replace the targets ``Y (n, m)`` of the current inputs, keeping the factor.

        ``beta`` is recomputed in O(n^2 m); ``targets_version_`` is bumped, ``version_`` is not
        (a :class:`~mfrl.gp.PosteriorCache`'s ``V`` stays valid, its ``mean`` does not)."""
        n = self.n_
        Y = np.asarray(Y, dtype=np.float64).reshape(n, self._m)
        if not np.all(np.isfinite(Y)):
            raise ValueError("Y must be finite")
        self._Y[:n] = Y
        B = np.ascontiguousarray(Y)
        self._L.solve(B)
        self._B[:n] = B
        self.targets_version_ += 1

    def set_hyperparameters(self, kernel: RBF, noise_var: float) -> None:
        """Use ``kernel`` and ``noise_var`` from now on and refactorise (O(n^3))."""
        if not (np.isfinite(noise_var) and noise_var > 0):
            raise ValueError(f"noise_var must be positive, got {noise_var}")
        self.kernel_, self.noise_var_ = kernel, float(noise_var)
        self._factorize()

    def weights(self) -> np.ndarray:
        """``alpha = (K + noise I)^{-1} Y`` of shape ``(n, m)``: the mean at ``x`` is
        ``k(x, X) alpha`` (O(n^2 m), two triangular solves with the packed factor)."""
        n = self.n_
        out = np.zeros((n, self._m))
        for j in range(self._m):
            b = np.ascontiguousarray(self._B[:n, j])
            # The packed lower factor read column-major is U = L^T: solve L^T a = beta.
            out[:, j] = blas.dtpsv(n, self._L.data, b, lower=0, trans=0) if n else b
        return out

    # --- hyperparameters -----------------------------------------------------------------------
    def _bounds_array(self) -> np.ndarray:
        p = self.kernel_.n_params
        if self.bounds is not None:
            if self.bounds.shape != (p + 1, 2):
                raise ValueError(f"bounds must have shape ({p + 1}, 2), got {self.bounds.shape}")
            return self.bounds
        rows = [DEFAULT_BOUNDS["length_scale"]] * (p - 1)
        rows += [DEFAULT_BOUNDS["signal_var"], DEFAULT_BOUNDS["noise_var"]]
        return np.array(rows)

    def _random_start(self, X: np.ndarray, Y: np.ndarray, bounds: np.ndarray) -> np.ndarray:
        """A random start in a data-scaled box (clipped to ``bounds``)."""
        span = np.ptp(X, axis=0)
        if self.kernel_.length_scales.size == 1:
            span = np.atleast_1d(span.max())
        span = np.where(span > 0, span, 1.0)
        v = float(np.mean(np.var(Y, axis=0))) if len(Y) > 1 else 1.0
        v = v if v > 0 else 1.0
        lo = np.concatenate([np.log(0.05 * span), [math.log(0.1 * v), math.log(1e-4 * v)]])
        hi = np.concatenate([np.log(2.0 * span), [math.log(10.0 * v), math.log(0.5 * v)]])
        lo = np.clip(lo, bounds[:, 0], bounds[:, 1])
        hi = np.clip(hi, bounds[:, 0], bounds[:, 1])
        return self._rng.uniform(lo, hi)

    def _optimize(self, theta0: np.ndarray) -> None:
        """L-BFGS-B on a random subset; sets ``kernel_`` and ``noise_var_`` to the best start."""
        n = self.n_
        X, Y = self._X[:n], self._Y[:n]
        if n > self.max_fit_points:
            idx = np.sort(self._rng.choice(n, self.max_fit_points, replace=False))
            X, Y = X[idx], Y[idx]
        bounds = self._bounds_array()
        starts = [np.clip(theta0, bounds[:, 0], bounds[:, 1])]
        starts += [self._random_start(X, Y, bounds) for _ in range(self.restarts)]
        best = None
        for t0 in starts:
            try:
                res = minimize(
                    self._neg_lml,
                    t0,
                    args=(X, Y),
                    jac=True,
                    method="L-BFGS-B",
                    bounds=bounds,
                    options={"maxiter": self.maxiter},
                )
            except (LinAlgError, ValueError):
                continue
            if np.isfinite(res.fun) and (best is None or res.fun < best.fun):
                best = res
        if best is None:
            return
        self.kernel_ = self.kernel_.with_theta(best.x[:-1])
        self.noise_var_ = float(np.exp(best.x[-1]))
        self.fit_info_ = {
            "lml": -float(best.fun),
            "n_fit": len(X),
            "starts": len(starts),
            "nit": int(best.nit),
            "success": bool(best.success),
        }

    def _neg_lml(self, theta: np.ndarray, X: np.ndarray, Y: np.ndarray):
        lml, grad = self._lml(theta, X, Y, True)
        if not np.isfinite(lml):
            return np.inf, np.zeros_like(theta)
        return -lml, -grad

    def _lml(self, theta: np.ndarray, X: np.ndarray, Y: np.ndarray, eval_gradient: bool):
        """Summed LML of ``Y (n, m)`` at full log hyperparameters ``theta`` (and its gradient)."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.kernel_.n_params + 1,):
            raise ValueError(f"theta must have shape ({self.kernel_.n_params + 1},)")
        kern = self.kernel_.with_theta(theta[:-1])
        noise = float(np.exp(theta[-1]))
        n, m = Y.shape
        zero = np.zeros_like(theta)
        if n == 0:
            return (0.0, zero) if eval_gradient else 0.0
        K = kern(X)
        A = K.copy()
        A[np.diag_indices(n)] += noise
        try:
            L, _ = cholesky_jitter(A)
        except LinAlgError:
            return (-np.inf, zero) if eval_gradient else -np.inf
        del A
        alpha = cho_solve((L, True), Y, check_finite=False)
        lml = -0.5 * float(np.sum(Y * alpha)) - m * float(np.log(np.diag(L)).sum())
        lml -= 0.5 * n * m * _LOG_2PI
        if not eval_gradient:
            return lml
        # dLML/dtheta_j = 0.5 * sum(W * dK_j) with W = sum_i alpha_i alpha_i^T - m K^{-1}.
        # K^{-1} by two triangular solves rather than LAPACK potri: OpenBLAS threads potri at
        # every size, and on a busy 2-core machine it was measured 10-50x slower than this.
        W = cho_solve((L, True), np.eye(n), check_finite=False)
        W *= -m
        W += np.einsum("ik,jk->ij", alpha, alpha)
        grad = np.empty_like(theta)
        grad[:-1] = 0.5 * kern.contract_gradients(X, W, K)
        grad[-1] = 0.5 * noise * float(np.trace(W))
        return lml, grad

    def log_marginal_likelihood(self, theta=None, eval_gradient: bool = False):
        """LML summed over outputs on all training points; ``theta`` ends with log noise_var.

        ``theta=None`` uses the fitted hyperparameters (read off the current factor when no
        gradient is asked for). Returns ``lml`` or ``(lml, grad)``.
        """
        n = self.n_
        if theta is None and not eval_gradient:
            if n == 0:
                return 0.0
            beta = self._B[:n]
            logdet = float(np.log(self._L.diagonal()).sum())
            quad = float(np.sum(beta * beta))
            return -0.5 * quad - self._m * logdet - 0.5 * n * self._m * _LOG_2PI
        theta = self.theta_ if theta is None else theta
        return self._lml(theta, self._X[:n], self._Y[:n], eval_gradient)

    # --- prediction ----------------------------------------------------------------------------
    def predict(self, Xq, chunk: int = 2048) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean ``(q, m)`` (``(q,)`` for 1-D targets) and latent variance ``(q,)``."""
        Xq = np.asarray(Xq, dtype=np.float64)
        if Xq.ndim != 2 or (self._d is not None and Xq.shape[1] != self._d):
            raise ValueError(f"Xq must have shape (q, {self._d}), got {Xq.shape}")
        q, n = Xq.shape[0], self.n_
        mean = np.zeros((q, self._m))
        var = self.kernel_.diag(Xq)
        if n:
            X, B = self._X[:n], self._B[:n]
            chunk = max(1, int(chunk))
            for a in range(0, q, chunk):
                e = min(a + chunk, q)
                Z = self.kernel_(X, Xq[a:e])
                self._L.solve(Z)
                mean[a:e] = Z.T @ B
                var[a:e] -= np.einsum("ij,ij->j", Z, Z)
        np.maximum(var, 0.0, out=var)
        return (mean[:, 0] if self._y1d else mean), var
