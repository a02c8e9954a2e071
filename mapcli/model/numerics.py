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

Only numpy's LAPACK is used (no scipy.linalg): ``mapcli assess`` imports nothing
heavier than numpy for its linear algebra (importing scipy.linalg alone costs about
0.15 s of a fresh process; docs/performance.md section 3).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import AbstractContextManager
from typing import TypeVar

import numpy as np
from threadpoolctl import ThreadpoolController

from mapcli.errors import FitError

JITTER_EXPONENTS = tuple(range(-10, -3))
"""Jitters tried by :func:`cholesky`, as powers of ten of ``mean(diag K)``."""

_BLAS: ThreadpoolController | None = None  # see single_threaded_blas
_BLAS_SEES_SCIPY = False  # whether _BLAS was made after scipy's own BLAS was loaded

_T = TypeVar("_T")
_R = TypeVar("_R")


def cholesky(matrix: np.ndarray) -> tuple[np.ndarray, float]:
    """Lower Cholesky factor with the escalating-jitter fallback.

    Args:
        matrix: symmetric ndarray of shape (N, N); only its lower triangle is read;
            not modified.

    Returns:
        ``(factor, jitter)``: the factor, ndarray of shape (N, N) with L in its lower
        triangle and zeros above, and the jitter that was added to the diagonal (0.0
        if none).

    Raises:
        FitError: not positive definite even with ``1e-4 * mean(diag)`` jitter.
    """
    try:
        return np.linalg.cholesky(matrix), 0.0
    except np.linalg.LinAlgError:
        pass
    scale = float(np.mean(np.diag(matrix)))
    if not math.isfinite(scale) or scale <= 0.0:
        raise FitError("the covariance matrix is not positive definite: its diagonal is "
                       "not positive and finite")
    for exponent in JITTER_EXPONENTS:
        jitter = scale * 10.0**exponent
        shifted = np.array(matrix)
        shifted[np.diag_indices_from(shifted)] += jitter
        try:
            return np.linalg.cholesky(shifted), jitter
        except np.linalg.LinAlgError:
            continue
    raise FitError(
        "the covariance matrix is not positive definite even with a jitter of "
        f"{scale * 10.0**JITTER_EXPONENTS[-1]:.3g} on its diagonal"
    )


def solve_lower(factor: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``L^-1 b`` for a lower Cholesky factor from :func:`cholesky`.

    numpy has no triangular solve; LAPACK's LU solve (``dgesv``) on the factor costs
    O(N^3) instead of O(N^2 M), which at the N of a run (a few hundred steps at most)
    is well under a millisecond, and is backward stable like the triangular solve.

    Args:
        factor: ndarray of shape (N, N), lower triangular, positive diagonal.
        b: ndarray of shape (N,) or (N, M).

    Returns:
        ndarray of the shape of ``b``.
    """
    return np.linalg.solve(factor, b)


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
    on each call), and again once scipy, which ships its own BLAS, has been imported
    (the fit and assess paths use numpy's only; other callers may load scipy's).
    """
    global _BLAS, _BLAS_SEES_SCIPY
    if _BLAS is None or (not _BLAS_SEES_SCIPY and "scipy.linalg" in sys.modules):
        _BLAS_SEES_SCIPY = "scipy.linalg" in sys.modules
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
