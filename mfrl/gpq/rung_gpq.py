"""GPQ inside one rung: the rung's samples, its Q-GP over a prior, and when to refit.

Used to keep learning in the MuJoCo rungs after the transfer (:mod:`mfrl.gpq.runner`) and for each
rung of GPQ-MFRL (:mod:`mfrl.gpq.mfrl_q`). The Q-GP models the residual of ``prior`` (the lower
rung's Q-function, or none); with no samples yet the rung's Q-function *is* the prior and its
normalised variance is 1 everywhere. Hyperparameters start as ``kernels`` (the lower rung's) and
are refitted by marginal likelihood once the rung holds ``min_hyper_samples`` samples, and again
whenever its sample count has doubled since the last fit; in between, refits keep them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mfrl.core import Transition
from mfrl.gp import RBF
from mfrl.gpq.batch_gpq import BatchGPQ, Dataset, QFunction
from mfrl.gpq.config import GPQConfig, SensorConfig
from mfrl.gpq.skill import N_ACTIONS

__all__ = ["RungGPQ"]


class RungGPQ:
    """Samples and Q-GP of one rung (see the module docstring)."""

    def __init__(
        self,
        cfg: GPQConfig,
        sensor: SensorConfig,
        n_beams: int,
        *,
        prior: QFunction | None = None,
        kernels: list[tuple[RBF, float]] | None = None,
        min_hyper_samples: int = 200,
        seed: int | None = 0,
    ):
        self.cfg = cfg
        self.sensor = sensor
        self.prior = prior
        self.kernels = kernels
        self.min_hyper_samples = int(min_hyper_samples)
        self.data = Dataset.empty(n_beams)
        self._pending: list[Transition] = []
        self.q: QFunction | None = None
        self.fits = 0
        self._n_hyper = 0
        self._rng = np.random.default_rng(seed)

    @property
    def n(self) -> int:
        return len(self.data) + len(self._pending)

    def add(self, t: Transition) -> None:
        self._pending.append(t)

    def extend(self, data: Dataset) -> None:
        self._flush()
        self.data = self.data + data

    def _flush(self) -> None:
        if self._pending:
            self.data = self.data + Dataset.of(self._pending, self.data.S.shape[1])
            self._pending = []

    def set_prior(self, prior: QFunction | None, kernels: list[tuple[RBF, float]] | None) -> None:
        """A new prior (the lower rung's current Q-function); takes effect at the next refit."""
        self.prior = prior
        if kernels is not None and self._n_hyper == 0:
            self.kernels = kernels

    def refit(self) -> QFunction | None:
        """Batch GPQ on all the rung's samples over the prior; returns the new Q-function."""
        self._flush()
        n = len(self.data)
        if n == 0:
            return self.q
        hyper = n >= self.min_hyper_samples and n >= 2 * self._n_hyper
        kernels = self.kernels
        if self.q is not None and any(gp is not None for gp in self.q.models):
            kernels = BatchGPQ.kernels_of(self.q)  # this rung's own, even under a new prior
        if kernels is not None and len(kernels) != (1 if self.cfg.model == "joint" else 3):
            kernels = None
        learner = BatchGPQ(
            self.cfg,
            self.sensor,
            seed=int(self._rng.integers(2**31)),
            prior=self.prior,
            kernels=kernels,
            fit_hyper=hyper or kernels is None,
        )
        warm = self.q if self.q is not None and self.q.prior is self.prior else self.prior
        self.q = learner.fit(self.data, warm=warm)
        if hyper or kernels is None:
            self._n_hyper = n
        self.fits += 1
        return self.q

    # --- the rung's Q-function -----------------------------------------------------------------
    def values(self, s) -> np.ndarray:
        if self.q is not None:
            return self.q.values(s)
        if self.prior is not None:
            return self.prior.values(s)
        return np.zeros((np.atleast_2d(s).shape[0], N_ACTIONS))

    def variance(self, s) -> np.ndarray:
        """Normalised variance ``(n, 3)`` of this rung's Q-GP (1 where it has learned nothing)."""
        if self.q is None:
            return np.ones((np.atleast_2d(s).shape[0], N_ACTIONS))
        return self.q.variance(s)

    def greedy(self, s) -> int:
        return int(np.argmax(self.values(s)[0]))

    def function(self) -> QFunction | None:
        """The current Q-function (None before any sample and without a prior)."""
        return self.q if self.q is not None else self.prior

    def summary(self) -> dict[str, Any]:
        q = self.q
        return {
            "samples": self.n,
            "fits": self.fits,
            "gp": None if q is None else q.hyperparameters(),
            "last_fit": None if q is None else q.info,
        }
