"""mfrl: multi-fidelity reinforcement learning for UAV navigation."""

import os as _os

# The GP's matrices are small to medium (n in the hundreds to a few thousand) and sweeps run one
# process per core: a multi-threaded BLAS only spins and contends here (a 128 x 128 Cholesky took
# 0.2 s with two threads on a loaded 2-core machine, 0.2 ms with one). Set one of these variables
# yourself before importing mfrl to choose otherwise.
_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _limit_blas_threads() -> None:
    """One BLAS/OpenMP thread, unless the user chose a number: the variables cover libraries
    loaded later, threadpoolctl those already loaded (``import numpy; import mfrl``)."""
    if any(var in _os.environ for var in _THREAD_VARS):
        return
    for var in _THREAD_VARS:
        _os.environ[var] = "1"
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


_limit_blas_threads()

__version__ = "0.1.0"
