"""Linear-algebra helpers of the GP code: Cholesky with jitter, log-determinant, threads.

Cholesky fallback: if a covariance is not numerically positive definite, a jitter
``mean(diag K) * 10**j`` for ``j = -10, -9, ..., -4`` is added to its diagonal; the
first that works is used and returned; if none does, :class:`~mapcli.errors.FitError`
is raised. With the noise bounds of :mod:`mapcli.model.kernel` this practically
never happens.

Threads: BLAS is held to one thread while fitting and comparing models
(:func:`single_threaded_blas`): that is fastest for matrices of a few hundred rows
and keeps every result bit-identical whatever the thread count. Parallel work
that does pay (the grid screen's eigendecompositions, which release the GIL) goes
through :func:`thread_map`. docs/performance.md has the measurements.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import AbstractContextManager
from typing import TypeVar

import numpy as np
from scipy.linalg import lapack
from threadpoolctl import ThreadpoolController

from mapcli.errors import FitError

JITTER_EXPONENTS = tuple(range(-10, -3))
"""Jitters tried by :func:`cholesky`, as powers of ten of ``mean(diag K)``."""

_BLAS: ThreadpoolController | None = None  # see single_threaded_blas

_T = TypeVar("_T")
_R = TypeVar("_R")


def cholesky(matrix: np.ndarray) -> tuple[np.ndarray, float]:
    """Lower Cholesky factor with the escalating-jitter fallback.

    Args:
        matrix: symmetric ndarray of shape (N, N); not modified.

    Returns:
        ``(factor, jitter)``: the factor, ndarray of shape (N, N) in Fortran
        order with L in its lower triangle and zeros above, and the jitter that
        was added to the diagonal (0.0 if none).

    Raises:
        FitError: not positive definite even with ``1e-4 * mean(diag)`` jitter.
    """
    factor, info = lapack.dpotrf(matrix.T, lower=1, clean=1, overwrite_a=0)
    if info == 0:
        return factor, 0.0
    scale = float(np.mean(np.diag(matrix)))
    if not math.isfinite(scale) or scale <= 0.0:
        raise FitError("the covariance matrix is not positive definite: its diagonal is "
                       "not positive and finite")
    for exponent in JITTER_EXPONENTS:
        jitter = scale * 10.0**exponent
        shifted = np.array(matrix, order="F")
        shifted[np.diag_indices_from(shifted)] += jitter
        factor, info = lapack.dpotrf(shifted, lower=1, clean=1, overwrite_a=1)
        if info == 0:
            return factor, jitter
    raise FitError(
        "the covariance matrix is not positive definite even with a jitter of "
        f"{scale * 10.0**JITTER_EXPONENTS[-1]:.3g} on its diagonal"
    )


def log_det(factor: np.ndarray) -> float:
    """``ln|A|`` from the lower Cholesky factor (N, N) of A (no over- or underflow)."""
    return 2.0 * float(np.sum(np.log(np.diag(factor))))


def job_count(jobs: int | None) -> int:
    """``jobs`` as given, or the number of cores for None (the ``--jobs`` default)."""
    return (os.cpu_count() or 1) if jobs is None else jobs


def single_threaded_blas() -> AbstractContextManager[object]:
    """Context manager holding BLAS/LAPACK to one thread.

    For matrices of a few hundred rows OpenBLAS's own threads are slower, and
    their reduction order could change the last bits of a result. The libraries
    are looked up once (a fresh ``threadpool_limits`` scans every loaded library
    on each call); numpy's and scipy's BLAS are loaded by this module's imports.
    """
    global _BLAS
    if _BLAS is None:
        _BLAS = ThreadpoolController()
    return _BLAS.limit(limits=1, user_api="blas")


def thread_map(jobs: int, func: Callable[[_T], _R], items: Sequence[_T]) -> list[_R]:
    """``[func(x) for x in items]`` on ``jobs`` threads, results in order.

    Plain ``concurrent.futures``: joblib's threading backend polls its results
    and costs more than the work at these sizes.
    """
    if jobs == 1 or len(items) < 2:
        return [func(x) for x in items]
    with ThreadPoolExecutor(max_workers=min(jobs, len(items))) as pool:
        return list(pool.map(func, items))
