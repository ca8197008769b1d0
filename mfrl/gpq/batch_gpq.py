"""Batch GPQ (thesis Algorithm 2): a GP over Q-values, fitted by fitted Q iteration.

    data = collect_random(rung, 3000, rng)          # training phase: random actions
    q = BatchGPQ(cfg.gpq, sensor).fit(data)         # batch phase -> QFunction
    action = q.greedy(readings)

**Training phase** (lines 1-9): :func:`collect_random` takes random actions and records
``(s, a, r, s', crashed)`` in a :class:`Dataset`.

**Batch phase** (lines 10-26): the targets start as the rewards; then, repeatedly, the targets
become ``r + gamma * max_a' Q(s', a')`` with ``Q`` the GP's posterior mean (no bootstrap after a
crash: the episode ended there and the robot was respawned), and the GP is refitted to them,
until no target moves by more than ``tol * max(1, max |target|)`` (or ``max_iters``). Targets are
clipped to the range any return can have, ``[r_min / (1 - gamma), r_max / (1 - gamma)]`` (``r_min``
itself if it is positive, likewise ``r_max``) over the observed rewards: a GP's mean can
overshoot its targets, and with few samples the iteration can otherwise diverge. The thesis's
``findMax`` starts from 0; here it is the true maximum. Between the inputs (fixed) and the
hyperparameters (fixed within a round) only the targets change, so each iteration is a refit of
the weights: :meth:`mfrl.gp.SparseGP.set_targets`, O(n m), with ``K(s'_a, Z)`` cached. The
hyperparameters are fitted by the exact marginal likelihood (on ``max_fit_points`` random samples)
before the first round and again, ``hyper_refits`` times, on the converged targets, each time
followed by another round.

**Inputs**: readings normalised to [0, 1] (:func:`mfrl.gpq.skill.normalise`). ``model="joint"``
is one GP over ``(readings, turn)`` with ``turn`` = +1 (left), -1 (right), 0 (keep), an ARD
length scale of its own; ``model="per_action"`` is one GP per action over the readings, each on
its action's samples. Each GP is zero-mean around ``prior(s, a) + offset``, ``offset`` the mean
residual target (a constant mean), ``prior`` the Q-function of a lower rung (GPQ-MFRL) or 0.

Over 400 lines on purpose: the algorithm stays in one module with its phases numbered as the
thesis's listing, so that it can be read beside it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg import cho_solve

from mfrl.core import Transition
from mfrl.gp import RBF, ExactGP, SparseGP
from mfrl.gp._linalg import cholesky_jitter
from mfrl.gpq.config import GPQConfig, SensorConfig
from mfrl.gpq.skill import N_ACTIONS, TURN, SkillRung, normalise

__all__ = ["BatchGPQ", "Dataset", "QFunction", "collect_random"]


# --- data --------------------------------------------------------------------------------------
@dataclass
class Dataset:
    """Transitions ``(s, a, r, s', done)`` as arrays; readings as the rung returns them."""

    S: np.ndarray  # (n, B)
    A: np.ndarray  # (n,) int
    R: np.ndarray  # (n,)
    S2: np.ndarray  # (n, B)
    D: np.ndarray  # (n,) bool: crashed (terminal)

    @classmethod
    def empty(cls, n_beams: int) -> Dataset:
        z = np.zeros((0, n_beams))
        return cls(z, np.zeros(0, dtype=int), np.zeros(0), z.copy(), np.zeros(0, dtype=bool))

    @classmethod
    def of(cls, transitions: Sequence[Transition], n_beams: int) -> Dataset:
        if not transitions:
            return cls.empty(n_beams)
        return cls(
            np.array([t.state for t in transitions], dtype=np.float64),
            np.array([t.action for t in transitions], dtype=int),
            np.array([t.reward for t in transitions], dtype=np.float64),
            np.array([t.next_state for t in transitions], dtype=np.float64),
            np.array([t.done for t in transitions], dtype=bool),
        )

    def __len__(self) -> int:
        return len(self.A)

    def head(self, n: int) -> Dataset:
        """The first ``n`` transitions."""
        return Dataset(self.S[:n], self.A[:n], self.R[:n], self.S2[:n], self.D[:n])

    def __add__(self, other: Dataset) -> Dataset:
        return Dataset(
            np.vstack([self.S, other.S]),
            np.concatenate([self.A, other.A]),
            np.concatenate([self.R, other.R]),
            np.vstack([self.S2, other.S2]),
            np.concatenate([self.D, other.D]),
        )


def collect_random(rung: SkillRung, n: int, rng: np.random.Generator) -> Dataset:
    """The training phase: ``n`` uniformly random actions in ``rung``."""
    return Dataset.of([rung.step(int(rng.integers(N_ACTIONS))) for _ in range(n)], rung.n_beams)


def q_bounds(rewards: np.ndarray, gamma: float) -> tuple[float, float]:
    """The range every discounted return of rewards within ``rewards``' range lies in."""
    r_min, r_max = float(np.min(rewards)), float(np.max(rewards))
    return min(r_min, r_min / (1 - gamma)), max(r_max, r_max / (1 - gamma))


# --- GP inputs ---------------------------------------------------------------------------------
def _inputs(Sn: np.ndarray, a: np.ndarray | int, joint: bool) -> np.ndarray:
    """GP inputs of normalised readings ``Sn (n, B)`` with actions ``a`` (array or one action)."""
    if not joint:
        return Sn
    turn = TURN[np.broadcast_to(np.asarray(a), (len(Sn),))]
    return np.hstack([Sn, turn[:, None]])


class _ExactModel:
    """An exact GP with the weight/feature interface of :class:`SparseGP` (the reference)."""

    def fit_fixed(self, X: np.ndarray, y: np.ndarray, kernel: RBF, noise_var: float):
        self.kernel_, self.noise_var_ = kernel, float(noise_var)
        self._X = X
        K = kernel(X)
        K[np.diag_indices(len(X))] += noise_var
        self._L, _ = cholesky_jitter(K)
        self.set_targets(y)
        return self

    def set_targets(self, y: np.ndarray) -> None:
        self.weights_ = cho_solve((self._L, True), y, check_finite=False)

    def features(self, Xq: np.ndarray) -> np.ndarray:
        return self.kernel_(Xq, self._X)

    def predict(self, Xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Kq = self.kernel_(Xq, self._X)
        V = cho_solve((self._L, True), Kq.T, check_finite=False)
        var = self.kernel_.diag(Xq) - np.einsum("ij,ji->i", Kq, V)
        return Kq @ self.weights_, np.maximum(var, 0.0)


# --- the Q-function ----------------------------------------------------------------------------
class QFunction:
    """``Q(s, a) = prior(s, a) + offset_a + GP_a(s, a)`` for all three actions; immutable.

    ``values`` gives the posterior means ``(n, 3)``; ``variance`` the GP's latent variance divided
    by its signal variance (1: nothing known, the prior's own uncertainty is not included).
    """

    def __init__(
        self,
        models: list[Any],
        offsets: list[float],
        *,
        joint: bool,
        sensor: SensorConfig,
        prior: QFunction | None = None,
        info: dict[str, Any] | None = None,
    ):
        self.models = models
        self.offsets = offsets
        self.joint = joint
        self.sensor = sensor
        self.prior = prior
        self.info = info or {}

    def _model(self, a: int) -> tuple[Any, float]:
        i = 0 if self.joint else a
        return self.models[i], self.offsets[i]

    def values(self, S) -> np.ndarray:
        """Posterior mean Q-values ``(n, 3)`` of readings ``S (n, B)`` (or one ``(B,)``)."""
        S = np.atleast_2d(np.asarray(S, dtype=np.float64))
        Sn = normalise(S, self.sensor)
        out = np.zeros((len(S), N_ACTIONS)) if self.prior is None else self.prior.values(S)
        for a in range(N_ACTIONS):
            gp, off = self._model(a)
            if gp is None:
                out[:, a] += off
                continue
            out[:, a] += gp.features(_inputs(Sn, a, self.joint)) @ gp.weights_ + off
        return out

    def variance(self, S) -> np.ndarray:
        """Normalised latent variances ``(n, 3)`` in [0, 1]."""
        S = np.atleast_2d(np.asarray(S, dtype=np.float64))
        Sn = normalise(S, self.sensor)
        out = np.ones((len(S), N_ACTIONS))
        for a in range(N_ACTIONS):
            gp, _ = self._model(a)
            if gp is not None:
                out[:, a] = gp.predict(_inputs(Sn, a, self.joint))[1] / gp.kernel_.signal_var
        return np.clip(out, 0.0, 1.0)

    def greedy(self, s) -> int:
        """``argmax_a Q(s, a)`` for one state (ties: the lowest action index)."""
        return int(np.argmax(self.values(s)[0]))

    def hyperparameters(self) -> list[dict[str, Any]]:
        """Kernel and noise of each GP (JSON-ready)."""
        out = []
        for gp in self.models:
            if gp is None:
                out.append({})
                continue
            out.append(
                {
                    "length_scales": [float(v) for v in gp.kernel_.length_scales],
                    "signal_var": float(gp.kernel_.signal_var),
                    "noise_var": float(gp.noise_var_),
                    "m": int(getattr(gp, "m_", len(gp.weights_))),
                }
            )
        return out


# --- the batch learner -------------------------------------------------------------------------
@dataclass
class _Part:
    """One GP's share of the data: rows of the dataset, inputs, cached next-state features."""

    rows: np.ndarray
    X: np.ndarray
    gp: Any = None
    kernel: RBF | None = None
    noise_var: float = 0.0
    offset: float = 0.0
    next_inputs: list[np.ndarray] = field(default_factory=list)  # per action, GP inputs of s'
    next_features: list[np.ndarray] = field(default_factory=list)  # per action, (n, m)


class BatchGPQ:
    """Fitted Q iteration with a GP (see the module docstring).

    Args:
        cfg: discount, model layout, GP type and size, stopping rule, hyperparameter fitting.
        sensor: how readings are normalised.
        seed: seeds the hyperparameter subsets.
        prior: Q-function the GPs model the residual of (GPQ-MFRL's lower rung).
        kernels: initial ``(kernel, noise_var)`` per GP (e.g. the lower rung's); refitted unless
            ``fit_hyper`` is False.
    """

    def __init__(
        self,
        cfg: GPQConfig,
        sensor: SensorConfig,
        *,
        seed: int | None = 0,
        prior: QFunction | None = None,
        kernels: list[tuple[RBF, float]] | None = None,
        fit_hyper: bool = True,
    ):
        self.cfg = cfg
        self.sensor = sensor
        self.joint = cfg.model == "joint"
        self.prior = prior
        self.kernels = kernels
        self.fit_hyper = fit_hyper
        self._rng = np.random.default_rng(seed)

    # --- hyperparameters ---------------------------------------------------------------------
    def _initial_kernel(self, d: int, y: np.ndarray) -> tuple[RBF, float]:
        v = float(np.var(y)) if len(y) > 1 else 1.0
        v = v if v > 1e-8 else 1.0
        ls = np.full(d, 0.3)
        if self.joint:
            ls[-1] = 1.0
        return RBF(ls, v), 0.1 * v

    def _bounds(self, d: int, y: np.ndarray) -> np.ndarray:
        g = self.cfg
        v = max(float(np.var(y)), 1e-6) if len(y) > 1 else 1.0
        rows = [np.log(g.length_scale_bounds)] * d
        rows.append([math.log(1e-3 * v), math.log(1e3 * v)])
        rows.append(np.log(g.noise_var_bounds))
        return np.array(rows, dtype=np.float64)

    def _fit_hyper(self, part: _Part, y: np.ndarray) -> None:
        g = self.cfg
        n, d = part.X.shape
        kernel, noise = part.kernel, part.noise_var
        if kernel is None:
            kernel, noise = self._initial_kernel(d, y)
        if n < 2:
            part.kernel, part.noise_var = kernel, noise
            return
        idx = np.arange(n)
        if n > g.max_fit_points:
            idx = np.sort(self._rng.choice(n, g.max_fit_points, replace=False))
        bounds = self._bounds(d, y)
        theta = np.clip(np.append(kernel.theta, math.log(noise)), bounds[:, 0], bounds[:, 1])
        kernel = kernel.with_theta(theta[:-1])
        noise = float(np.exp(theta[-1]))
        gp = ExactGP(
            kernel,
            noise,
            optimize=True,
            restarts=g.restarts,
            seed=int(self._rng.integers(2**31)),
            refit="never",
            max_fit_points=len(idx),
            bounds=bounds,
            maxiter=g.maxiter,
        ).fit(part.X[idx], y[idx])
        part.kernel, part.noise_var = gp.kernel_, gp.noise_var_

    def _build(self, part: _Part, y: np.ndarray) -> None:
        """Inducing points and factor for the part's kernel; cache next-state features."""
        g = self.cfg
        if g.gp == "sparse":
            gp = SparseGP(
                part.kernel,
                part.noise_var,
                n_inducing=g.n_inducing,
                method=g.method,
                optimize=False,
                seed=int(self._rng.integers(2**31)),
            ).fit_fixed(part.X, y, part.kernel, part.noise_var)
        else:
            gp = _ExactModel().fit_fixed(part.X, y, part.kernel, part.noise_var)
        part.gp = gp
        part.next_features = []
        if g.gp == "sparse":
            part.next_features = [gp.features(X2) for X2 in part.next_inputs]

    def _next_values(self, part: _Part, a: int) -> np.ndarray:
        """The part's GP mean (plus offset) at ``(s'_i, a)`` for every sample ``i``."""
        if part.gp is None:
            return np.full(len(part.next_inputs[a]), part.offset)
        if part.next_features:
            return part.next_features[a] @ part.gp.weights_ + part.offset
        X2 = part.next_inputs[a]
        out = np.empty(len(X2))
        for s in range(0, len(X2), 2048):
            out[s : s + 2048] = part.gp.features(X2[s : s + 2048]) @ part.gp.weights_
        return out + part.offset

    # --- fitted Q iteration ----------------------------------------------------------------
    def fit(self, data: Dataset, *, warm: QFunction | None = None) -> QFunction:
        """The batch phase on ``data``; ``warm`` (a previous fit) gives the first targets."""
        t0 = time.perf_counter()
        cfg, n = self.cfg, len(data)
        if n == 0:
            raise ValueError("batch GPQ needs at least one transition")
        Sn, S2n = normalise(data.S, self.sensor), normalise(data.S2, self.sensor)
        acts = data.A.astype(int)
        prior_sa = np.zeros(n)
        prior_next = np.zeros((n, N_ACTIONS))
        if self.prior is not None:
            prior_sa = self.prior.values(data.S)[np.arange(n), acts]
            prior_next = self.prior.values(data.S2)
        if self.joint:
            nxt = [_inputs(S2n, a, True) for a in range(N_ACTIONS)]
            parts = [_Part(np.arange(n), _inputs(Sn, acts, True), next_inputs=nxt)]
        else:
            parts = [
                _Part(rows, Sn[rows], next_inputs=[S2n] * N_ACTIONS)
                for rows in (np.flatnonzero(acts == b) for b in range(N_ACTIONS))
            ]
        if self.kernels is not None:
            for part, (k, nv) in zip(parts, self.kernels, strict=True):
                part.kernel, part.noise_var = k, nv
        live = 1.0 - data.D.astype(np.float64)
        gamma = cfg.gamma
        lo, hi = q_bounds(data.R, gamma)

        if warm is not None:
            targets = np.clip(data.R + gamma * live * warm.values(data.S2).max(axis=1), lo, hi)
        else:
            targets = data.R.copy()

        def residuals(part: _Part) -> np.ndarray:
            y = targets[part.rows] - prior_sa[part.rows]
            part.offset = float(y.mean()) if len(y) else 0.0
            return y - part.offset

        history: list[float] = []
        iterations = 0
        rounds = cfg.hyper_refits + 1
        converged = False
        for _ in range(rounds):
            for part in parts:
                if not len(part.rows):
                    part.gp, part.offset = None, 0.0
                    continue
                y = residuals(part)
                if self.fit_hyper:
                    self._fit_hyper(part, y)
                elif part.kernel is None:
                    part.kernel, part.noise_var = self._initial_kernel(part.X.shape[1], y)
                self._build(part, y)
            converged = False
            for _ in range(cfg.max_iters):
                q_next = prior_next.copy()
                for a in range(N_ACTIONS):
                    part = parts[0] if self.joint else parts[a]
                    q_next[:, a] += self._next_values(part, a)
                new = np.clip(data.R + gamma * live * q_next.max(axis=1), lo, hi)
                delta = float(np.max(np.abs(new - targets)))
                targets = new
                iterations += 1
                history.append(delta)
                for part in parts:
                    if part.gp is not None:
                        part.gp.set_targets(residuals(part))
                if delta <= cfg.tol * max(1.0, float(np.max(np.abs(targets)))):
                    converged = True
                    break
        info = {
            "n": n,
            "iterations": iterations,
            "converged": converged,
            "last_delta": history[-1] if history else None,
            "seconds": time.perf_counter() - t0,
        }
        return QFunction(
            [p.gp for p in parts],
            [p.offset for p in parts],
            joint=self.joint,
            sensor=self.sensor,
            prior=self.prior,
            info=info,
        )

    @staticmethod
    def kernels_of(q: QFunction) -> list[tuple[RBF, float]]:
        """``(kernel, noise_var)`` of each GP of ``q`` (to warm-start a later fit)."""
        out = []
        for gp in q.models:
            if gp is None:
                out.append((None, 0.0))
            else:
                out.append((gp.kernel_, gp.noise_var_))
        return out
