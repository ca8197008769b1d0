"""The rung likelihood of :mod:`mfrl.gp.ar_lml` in JAX: ``jax.value_and_grad`` under ``jit``.

JAX is optional (the ``test`` extra). Float64 is switched on only inside :func:`rung_lml_jax`
(``jax.enable_x64``), so neither numpy nor other JAX users are affected. Inputs are padded
into buffers whose capacity is a power of two (at least 64) with a mask: padded rows get a unit
diagonal and no coupling, adding nothing to the likelihood, so a growing ``n`` compiles once per
capacity, not once per ``n``.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from mfrl.gp._linalg import grown_capacity

_LOG_2PI = math.log(2.0 * math.pi)


def capacity(n: int) -> int:
    """The padded buffer size for ``n`` rows: a power of two, at least 64."""
    return grown_capacity(0, n)


@cache
def _compiled():
    """The jitted ``value_and_grad`` of the masked rung LML (built on first use)."""
    import jax
    import jax.numpy as jnp
    from jax.scipy.linalg import solve_triangular

    def lml(p, X, Y, M, mask):
        d, m = X.shape[1], Y.shape[1]
        rho, ls, s, noise = p[0], jnp.exp(p[1 : d + 1]), jnp.exp(p[d + 1]), jnp.exp(p[-1])
        n = jnp.sum(mask)
        ref = jnp.sum(X * mask[:, None], axis=0) / jnp.maximum(n, 1.0)
        Z = (X - ref) / ls
        z2 = jnp.sum(Z * Z, axis=1)
        sq = jnp.maximum(z2[:, None] + z2[None, :] - 2.0 * (Z @ Z.T), 0.0)
        eye = jnp.eye(X.shape[0], dtype=X.dtype)
        sq = sq * (1.0 - eye)  # exact zeros on the diagonal, as the numpy kernel
        K = s * jnp.exp(-0.5 * sq)
        A = K * (mask[:, None] * mask[None, :]) + jnp.diag(noise * mask + (1.0 - mask))
        L = jnp.linalg.cholesky(A)
        T = (Y - rho * M) * mask[:, None]
        H = solve_triangular(L, T, lower=True)
        logdet = jnp.sum(jnp.log(jnp.diag(L)))
        return -0.5 * jnp.sum(H * H) - m * logdet - 0.5 * n * m * _LOG_2PI

    return jax.jit(jax.value_and_grad(lml))


def pad(X, Y, M, cap: int | None = None):
    """``(X, Y, M, mask)`` zero-padded to ``cap`` rows (default :func:`capacity` of ``n``)."""
    n = X.shape[0]
    cap = capacity(n) if cap is None else cap
    if cap < n:
        raise ValueError(f"capacity {cap} < n = {n}")
    out = []
    for a in (X, Y, M):
        b = np.zeros((cap, a.shape[1]))
        b[:n] = a
        out.append(b)
    mask = np.zeros(cap)
    mask[:n] = 1.0
    return (*out, mask)


def rung_lml_jax(p, X, Y, M, mask=None, eval_gradient: bool = True):
    """:func:`mfrl.gp.ar_lml.rung_lml` in JAX; unpadded inputs are padded here.

    With ``mask`` the arrays are taken as already padded. A failed Cholesky gives ``-inf``."""
    import jax

    if mask is None:
        X, Y, M, mask = pad(
            np.asarray(X, np.float64), np.asarray(Y, np.float64), np.asarray(M, np.float64)
        )
    with jax.enable_x64(True):
        val, grad = _compiled()(
            np.asarray(p, np.float64),
            np.asarray(X, np.float64),
            np.asarray(Y, np.float64),
            np.asarray(M, np.float64),
            np.asarray(mask, np.float64),
        )
        val, grad = float(val), np.asarray(grad, dtype=np.float64)
    if not (np.isfinite(val) and np.all(np.isfinite(grad))):
        val, grad = -np.inf, np.zeros_like(grad)
    return (val, grad) if eval_gradient else val
