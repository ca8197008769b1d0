"""BLAS threads: one per process, whether numpy was imported before mfrl or not."""

import json
import os
import subprocess
import sys

import pytest

PROBE = (
    "import json, numpy; {first}import mfrl; from threadpoolctl import threadpool_info; "
    "print(json.dumps([i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas']))"
)


def _blas_threads(first: str, **env: str) -> list[int]:
    clean = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(first=first)],
        env={**clean, **env},
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return json.loads(out.stdout)


@pytest.mark.parametrize("first", ["", "import scipy.linalg; "])
def test_numpy_imported_first_still_gets_one_blas_thread(first):
    threads = _blas_threads(first)
    assert threads, "no BLAS library found"
    assert set(threads) == {1}


def test_a_users_own_thread_count_is_kept():
    assert set(_blas_threads("", OPENBLAS_NUM_THREADS="2")) == {2}
