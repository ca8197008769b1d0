"""Exact Gaussian-process regression with fast incremental updates.

:class:`ExactGP` extends its Cholesky factor in place as samples arrive; :class:`PosteriorCache`
keeps the posterior over a fixed query set (e.g. every state-action of a rung) up to date in
O(nQ + n^2) per sample. :class:`AutoregressiveGP` stacks exact GPs into a multi-fidelity model.
"""

from mfrl.gp.autoregressive import AutoregressiveGP
from mfrl.gp.exact import ExactGP
from mfrl.gp.kernels import RBF
from mfrl.gp.posterior import PosteriorCache
from mfrl.gp.sparse import SparseGP

__all__ = ["RBF", "AutoregressiveGP", "ExactGP", "PosteriorCache", "SparseGP"]
