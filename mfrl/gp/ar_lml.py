"""Log marginal likelihood of one rung of the autoregressive GP, with its analytic gradient.

Rung ``i`` sees targets ``Y (n, m)`` at inputs ``X (n, d)`` and the lower rung's posterior mean
``M (n, m)`` there; its discrepancy ``delta_i ~ GP(0, k)`` explains ``T = Y - rho M``:

    lml = -1/2 tr(T^T A^{-1} T) - m/2 log|A| - n m/2 log(2 pi),   A = K + noise I.

The parameters are ``p = (rho, log l_1..l_d, log s, log noise)``. With ``alpha = A^{-1} T`` and
``W = alpha alpha^T - m A^{-1}``: ``d lml / d theta_j = 1/2 sum(W * dA/d theta_j)`` (as in
:class:`~mfrl.gp.ExactGP`) and, since only ``T`` depends on ``rho``,
``d lml / d rho = sum(M * alpha)``. Rung 0 is the same with ``rho = 0`` and ``M = 0``.
:mod:`mfrl.gp.ar_lml_jax` computes the same by automatic differentiation.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import LinAlgError, cho_solve, lapack

from mfrl.gp._linalg import cholesky_jitter
from mfrl.gp.kernels import RBF

_LOG_2PI = math.log(2.0 * math.pi)


def split_params(p: np.ndarray, d: int) -> tuple[float, RBF, float]:
    """``(rho, kernel, noise_var)`` of parameters ``p = (rho, log l (d), log s, log noise)``."""
    p = np.asarray(p, dtype=np.float64)
    if p.shape != (d + 3,):
        raise ValueError(f"params must have shape ({d + 3},), got {p.shape}")
    return float(p[0]), RBF(np.exp(p[1 : d + 1]), float(np.exp(p[d + 1]))), float(np.exp(p[-1]))


def join_params(rho: float, kernel: RBF, noise_var: float, d: int) -> np.ndarray:
    """Inverse of :func:`split_params` (a shared length scale is repeated ``d`` times)."""
    ls = np.broadcast_to(kernel.length_scales, (d,))
    return np.concatenate([[rho], np.log(ls), [math.log(kernel.signal_var), math.log(noise_var)]])


def rung_lml(p, X, Y, M, eval_gradient: bool = True):
    """The rung's log marginal likelihood at ``p`` and, if asked, its gradient ``(d + 3,)``.

    A matrix that is not positive definite even with jitter gives ``-inf`` (and a zero
    gradient)."""
    X = np.asarray(X, dtype=np.float64)
    Y = np.asarray(Y, dtype=np.float64)
    M = np.asarray(M, dtype=np.float64)
    n, d = X.shape
    m = Y.shape[1]
    rho, kern, noise = split_params(p, d)
    zero = np.zeros(d + 3)
    if n == 0:
        return (0.0, zero) if eval_gradient else 0.0
    T = Y - rho * M
    K = kern(X)
    A = K.copy()
    A[np.diag_indices(n)] += noise
    try:
        L, _ = cholesky_jitter(A)
    except LinAlgError:
        return (-np.inf, zero) if eval_gradient else -np.inf
    del A
    alpha = cho_solve((L, True), T, check_finite=False)
    lml = -0.5 * float(np.sum(T * alpha)) - m * float(np.log(np.diag(L)).sum())
    lml -= 0.5 * n * m * _LOG_2PI
    if not eval_gradient:
        return lml
    # A^{-1} from the factor by LAPACK potri: a third of the flops of two triangular solves,
    # and single-threaded here (mfrl limits BLAS to one thread on import).
    W, info = lapack.dpotri(L, lower=1)
    if info:
        W = cho_solve((L, True), np.eye(n), check_finite=False)
    else:
        W = np.tril(W)
        W += np.tril(W, -1).T
    W *= -m
    W += alpha @ alpha.T
    grad = np.empty(d + 3)
    grad[0] = float(np.sum(M * alpha))
    grad[1:-1] = 0.5 * kern.contract_gradients(X, W, K)
    grad[-1] = 0.5 * noise * float(np.trace(W))
    return lml, grad
