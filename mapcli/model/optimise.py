"""Fitting a wrench axis's hyperparameters: maximise the log marginal likelihood (eq. 4).

::

    ln p(w | theta, D) = -1/2 ln|K| - 1/2 w^T K^-1 w - N/2 ln(2 pi)

whose gradient in log-parameter space is
``d/d ln theta_j = 1/2 tr((alpha alpha^T - K^-1) dK/d ln theta_j)``, ``alpha = K^-1 w``.

How a fit works (:func:`optimise_columns`):

1. **Bounds** (log space) from the axis data and the inputs:
   :meth:`~mapcli.model.kernel.SeedKernel.bounds`.

2. **Grid screen** (the deterministic set of starts). On a fixed grid of
   ``theta1`` (two points per decade, from ``0.1 / d2_max`` to ``10 / d2_nn``)
   the correlation matrix ``C = exp(-theta1/2 d2) = U diag(lam) U^T`` is
   diagonalised once. With ``z = U^T w``, eq. 4 becomes
   ``-1/2 sum_i [ln(theta0 lam_i + sigma2) + z_i^2 / (theta0 lam_i + sigma2)] -
   N/2 ln(2 pi)``, which is evaluated exactly and cheaply on a grid of noise
   ratios ``r = sigma2 / theta0`` (four per decade) with the best ``theta0 =
   z^T (diag(lam) + r)^-1 z / N`` in closed form, clipped to the bounds. The
   eigendecompositions depend on the inputs only and are shared by the
   modelled axes of a run.

3. **Polish.** From the cells of the best ``1 + restarts`` local maxima of that
   (theta1, r) table (plus, when the best one has its noise at the floor, the
   best interior maximum along ``r`` of any ``theta1`` row: the noisy optimum
   can hide between two rows), bounded L-BFGS-B (scipy) on eq. 4 with its
   analytic gradient; the best result is kept. Each evaluation costs one
   ``exp`` over the precomputed squared distances, one Cholesky factorisation
   (LAPACK ``dpotrf``), one solve and one inverse from the factor (``dpotri``).
   No random numbers: a refit gives identical bytes.

Parallelism: the grid's eigendecompositions go through numpy's LAPACK, which
releases the GIL, and are spread over threads for runs of at least 80 steps
(below, the threads cost more than they save). The polish stays on the calling
thread: scipy's LAPACK wrappers hold the GIL. docs/performance.md has the numbers.

scipy (``scipy.linalg.lapack``, ``scipy.optimize``) is imported by the first fit, not
by this module: ``assess`` with the default feature kinds fits no GP and so never pays
the 0.3 s those imports cost a fresh process.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mapcli.errors import FitError
from mapcli.model.kernel import KERNEL, MIN_EXPONENT, squared_distances
from mapcli.model.numerics import cholesky, single_threaded_blas, thread_map

DEFAULT_RESTARTS = 2
"""Local maxima of the grid screen polished besides the best one."""

_LOG_2PI = math.log(2.0 * math.pi)
_LN10 = math.log(10.0)
_GRID_LOW, _GRID_HIGH = 1e-1, 1e1  # the screen's theta1 range over d2_max and d2_nn
_THETA1_PER_DECADE = 2
_RATIO_PER_DECADE = 4
_MAX_ITER = 500
_PARALLEL_MIN_STEPS = 80  # below, starting threads costs more than they save


class Optimum(NamedTuple):
    """The best hyperparameters found for one axis, and eq. 4 there."""

    theta0: float
    theta1: float
    sigma2: float
    log_likelihood: float
    jitter: float  # diagonal jitter K needed at the optimum (0.0 normally)


class Objective:
    """Eq. 4 and its gradient on a fixed squared-distance matrix.

    Each call costs one ``exp`` over ``d2``, one Cholesky factorisation, one
    solve and one inverse from the factor (``dpotri``, lower triangle only).
    The (N, N) work arrays are allocated once: fresh allocations of that size
    cost page faults on every call.
    """

    def __init__(self, d2: np.ndarray, w: np.ndarray) -> None:
        from scipy.linalg import lapack  # here, not at import: see the module notes

        self.dpotrf, self.dpotrs, self.dpotri = lapack.dpotrf, lapack.dpotrs, lapack.dpotri
        n = int(d2.shape[0])
        self.n = n
        self.half_d2 = np.asfortranarray(-0.5 * d2)
        # fl(min(half_d2) * theta1) is the smallest product (rounding is monotone), so when
        # it is >= -80 the clip is a no-op and is skipped.
        self.half_d2_min = float(self.half_d2.min())
        self.d2 = np.asfortranarray(d2)
        self.w = np.ascontiguousarray(w, dtype=float)
        self.kf = np.empty((n, n), order="F")
        self.kd = np.empty((n, n), order="F")
        self.k = np.empty((n, n), order="F")
        self.last_jitter = 0.0

    def __call__(self, log_params: np.ndarray) -> tuple[float, np.ndarray]:
        theta0, theta1, sigma2 = (math.exp(float(v)) for v in log_params)
        n, w, kf, kd, k = self.n, self.w, self.kf, self.kd, self.k
        diag = slice(None, None, n + 1)
        np.multiply(self.half_d2, theta1, out=kf)
        if self.half_d2_min * theta1 < MIN_EXPONENT:
            np.maximum(kf, MIN_EXPONENT, out=kf)
        np.exp(kf, out=kf)
        kf *= theta0                                       # noise-free K_f (eq. 3)
        np.copyto(k, kf)
        k.ravel(order="F")[diag] += sigma2
        factor, info = self.dpotrf(k, lower=1, clean=1, overwrite_a=1)
        jitter = 0.0
        if info != 0:
            np.copyto(k, kf)
            k.ravel(order="F")[diag] += sigma2
            factor, jitter = cholesky(k)
        self.last_jitter = jitter
        noise = sigma2 + jitter                            # K = K_f + noise I
        alpha, _ = self.dpotrs(factor, w, lower=1)
        logdet = 2.0 * float(np.sum(np.log(factor.ravel(order="F")[diag])))
        quad = float(w @ alpha)
        value = -0.5 * quad - 0.5 * logdet - 0.5 * n * _LOG_2PI                 # eq. 4
        # K^-1 on and below the diagonal, zeros above (clean=1), in place.
        k_inv, _ = self.dpotri(factor, lower=1, overwrite_c=1)
        tr_inv = float(np.sum(k_inv.ravel(order="F")[diag]))
        alpha2 = float(alpha @ alpha)
        np.multiply(kf, self.d2, out=kd)                   # dK/d ln theta1 = -theta1/2 kd
        # tr(K^-1 kd) from the lower triangle of K^-1 (diag(kd) == 0); with
        # K_f = K - noise I: alpha^T K_f alpha = w^T alpha - noise alpha^T alpha
        # and tr(K^-1 K_f) = N - noise tr(K^-1).
        tr_kd = 2.0 * float(k_inv.ravel(order="F") @ kd.ravel(order="F"))
        g0 = 0.5 * (quad - noise * alpha2 - n + noise * tr_inv)
        g1 = -0.25 * theta1 * (float(alpha @ (kd @ alpha)) - tr_kd)
        g2 = 0.5 * sigma2 * (alpha2 - tr_inv)
        return value, np.array([g0, g1, g2])


def log_marginal_likelihood(inputs: np.ndarray, w: np.ndarray,
                            log_params: np.ndarray) -> tuple[float, np.ndarray]:
    """Log marginal likelihood (eq. 4) and its analytic gradient.

    Args:
        inputs: ndarray of shape (N, 14), embedded inputs.
        w: ndarray of shape (N,), one wrench axis.
        log_params: ``(ln theta0, ln theta1, ln sigma2)``.

    Returns:
        ``(value, gradient)``, the gradient of shape (3,) with respect to
        ``(ln theta0, ln theta1, ln sigma2)``. If ``K`` needs jitter (see
        :func:`cholesky`), both are those of ``K + jitter I``.
    """
    objective = Objective(squared_distances(inputs, inputs), np.asarray(w, dtype=float))
    return objective(np.asarray(log_params, dtype=float))


# -- the grid screen -------------------------------------------------------------------------


def _theta1_grid(theta1_bounds: tuple[float, float]) -> np.ndarray:
    """ln theta1 values of the screen, 2 per decade from 0.1 / d2_max to 10 / d2_nn."""
    theta1_low, theta1_high = KERNEL.theta1_range
    low = theta1_bounds[0] + math.log(_GRID_LOW / theta1_low)
    high = theta1_bounds[1] - math.log(theta1_high / _GRID_HIGH)
    count = max(2, math.ceil((high - low) / _LN10 * _THETA1_PER_DECADE) + 1)
    return np.linspace(low, high, count)


@dataclass(frozen=True)
class Spectrum:
    """Eigendecomposition of ``C = exp(-theta1/2 d2)``, projected on wrench columns.

    Attributes:
        log_theta1: the grid value.
        eigenvalues: ndarray of shape (N,), clipped at 0.
        projections: ndarray of shape (N, m), ``U^T w`` for each column w.
    """

    log_theta1: float
    eigenvalues: np.ndarray
    projections: np.ndarray


def spectrum(d2: np.ndarray, log_theta1: float, columns: Sequence[np.ndarray]) -> Spectrum:
    corr = KERNEL.correlation(d2, math.exp(log_theta1))
    eigenvalues, vectors = np.linalg.eigh(corr)
    projections = np.column_stack([vectors.T @ w for w in columns])
    return Spectrum(log_theta1, np.maximum(eigenvalues, 0.0), projections)


def _ratio_grid(bounds: np.ndarray) -> np.ndarray:
    """Noise ratios ``r = sigma2 / theta0`` of the screen, 4 per decade over the bounds."""
    r_lo = bounds[2, 0] - bounds[0, 1]
    r_hi = bounds[2, 1] - bounds[0, 0]
    return np.exp(np.linspace(r_lo, r_hi, math.ceil((r_hi - r_lo) / _LN10
                                                    * _RATIO_PER_DECADE) + 1))


def _screen(spectra: Sequence[Spectrum], column: int, bounds: np.ndarray,
            ratios: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4 on the (theta1, ratio) grid, theta0 profiled out in closed form.

    With ``K = theta0 (C + r I)`` and ``C = U diag(lam) U^T``, ``z = U^T w``:
    ``ln|K| = N ln theta0 + sum ln(lam + r)`` and ``w^T K^-1 w = q / theta0`` with
    ``q = sum z^2 / (lam + r)``; the best ``theta0`` is ``q / N``, clipped to its
    bounds. Where ``sigma2 = r theta0`` falls outside its bounds it is clipped
    too and eq. 4 is evaluated exactly at the clipped pair.

    Returns:
        ``(table, log_params)``: ndarray of shape (G, R) and of shape (G, R, 3).
    """
    n = spectra[0].eigenvalues.shape[0]
    q = np.empty((len(spectra), len(ratios)))                               # (G, R)
    log_dets = np.empty_like(q)                                             # sum ln(lam + r)
    shifted = np.empty((len(ratios), n))  # one theta1 row at a time: (R, N) stays in cache
    work = np.empty_like(shifted)
    for row, spectrum in enumerate(spectra):
        np.add(spectrum.eigenvalues, ratios[:, None], out=shifted)
        np.divide(spectrum.projections[:, column] ** 2, shifted, out=work)
        work.sum(axis=1, out=q[row])
        np.log(shifted, out=work).sum(axis=1, out=log_dets[row])
    log_theta0 = np.clip(np.log(q / n), bounds[0, 0], bounds[0, 1])
    log_sigma2 = np.log(ratios) + log_theta0
    table = -0.5 * (n * log_theta0 + log_dets + q * np.exp(-log_theta0) + n * _LOG_2PI)
    clipped = (log_sigma2 < bounds[2, 0]) | (log_sigma2 > bounds[2, 1])
    if np.any(clipped):
        lam = np.stack([s.eigenvalues for s in spectra])                    # (G, N)
        z2 = np.stack([s.projections[:, column] for s in spectra]) ** 2
        g, r = np.nonzero(clipped)
        log_sigma2[g, r] = np.clip(log_sigma2[g, r], bounds[2, 0], bounds[2, 1])
        v = np.exp(log_theta0[g, r])[:, None] * lam[g] + np.exp(log_sigma2[g, r])[:, None]
        table[g, r] = -0.5 * (np.log(v) + z2[g] / v).sum(axis=1) - 0.5 * n * _LOG_2PI
    log_theta1 = np.array([s.log_theta1 for s in spectra])
    log_params = np.stack([log_theta0, np.broadcast_to(log_theta1[:, None], q.shape),
                           log_sigma2], axis=2)
    return table, log_params


def _starts(table: np.ndarray, params: np.ndarray, noise_floor: float,
            count: int) -> list[np.ndarray]:
    """Starting points for the polish, from the screen.

    Args:
        table: ndarray of shape (G, R), eq. 4 on the (theta1, ratio) grid.
        params: ndarray of shape (G, R, 3), the log parameters of each cell.
        noise_floor: the lower bound of ln sigma2.
        count: how many local maxima to return at most.

    Returns the cells of the ``count`` best local maxima of the table (a cell
    >= its eight neighbours and > those before it in raster order, so a
    plateau yields one peak), best first. If the best of them has its noise
    at the floor (a noise-free interpolation, usually a plateau in ``r``), the
    best interior peak along ``r`` of any ``theta1`` row is added: the
    noisy optimum often lies between two ``theta1`` rows and is hidden by the
    plateau on the 2-D grid.
    """
    rows, cols = table.shape
    padded = np.full((rows + 2, cols + 2), -np.inf)
    padded[1:-1, 1:-1] = table
    peak = np.ones(table.shape, dtype=bool)
    for dg in (-1, 0, 1):
        for dr in (-1, 0, 1):
            if dg == 0 and dr == 0:
                continue
            neighbour = padded[1 + dg:rows + 1 + dg, 1 + dr:cols + 1 + dr]
            earlier = dg < 0 or (dg == 0 and dr < 0)
            peak &= table > neighbour if earlier else table >= neighbour
    cells = np.flatnonzero(peak.ravel())
    order = cells[np.argsort(-table.ravel()[cells], kind="stable")]
    flat = params.reshape(-1, 3)
    starts = [flat[c] for c in order[:count]]
    if starts and starts[0][2] <= noise_floor:
        left, right = padded[1:-1, :-2], padded[1:-1, 2:]
        row_peak = (table > left) & (table >= right) & (params[:, :, 2] > noise_floor)
        row_cells = np.flatnonzero(row_peak.ravel())
        if row_cells.size:
            best = row_cells[np.argmax(table.ravel()[row_cells])]
            if best not in order[:count]:
                starts.append(flat[best])
    return starts


# -- the polish ------------------------------------------------------------------------------


def prepare(inputs: np.ndarray) -> tuple[np.ndarray, tuple[float, float], np.ndarray]:
    """Squared distances (N, N), ln theta1 bounds and the ln theta1 grid of a run's
    inputs (N, 14)."""
    d2 = squared_distances(inputs, inputs)
    if float(d2.max()) == 0.0:
        raise FitError(f"all {inputs.shape[0]} input poses and times are identical, so no "
                       "wrench model can be fitted")
    theta1_bounds = KERNEL.theta1_bounds(d2)
    return d2, theta1_bounds, _theta1_grid(theta1_bounds)


def polish(d2: np.ndarray, theta1_bounds: tuple[float, float], spectra: Sequence[Spectrum],
           column: int, w: np.ndarray, axis: str, restarts: int) -> Optimum:
    """Screen one axis on the shared spectra and polish its best starts (module notes).

    Args:
        d2: ndarray of shape (N, N), squared distances of the inputs.
        theta1_bounds: from :func:`prepare`.
        spectra: the grid's :class:`Spectrum` list, projected on the wrench columns.
        column: which projected column is this axis.
        w: ndarray of shape (N,), the axis's raw wrench.
        axis: its name, for messages.
        restarts: local maxima polished besides the best.
    """
    from scipy.optimize import minimize  # here, not at import: see the module notes

    bounds = KERNEL.bounds(w, theta1_bounds)
    ratios = _ratio_grid(bounds)
    table, params = _screen(spectra, column, bounds, ratios)
    objective = Objective(d2, w)

    # Eq. 4 and the jitter at each point L-BFGS-B evaluated, so the optimum's need
    # not be computed again (its result.x is the last point it evaluated).
    seen: dict[bytes, tuple[float, float]] = {}

    def negative(log_params: np.ndarray) -> tuple[float, np.ndarray]:
        value, grad = objective(log_params)
        seen[log_params.tobytes()] = (value, objective.last_jitter)
        return -value, -grad

    best: tuple[float, np.ndarray] | None = None
    box = [(float(lo), float(hi)) for lo, hi in bounds]
    for start in _starts(table, params, float(bounds[2, 0]), 1 + restarts):
        result = minimize(negative, start, jac=True, method="L-BFGS-B", bounds=box,
                          options={"maxiter": _MAX_ITER})
        if np.isfinite(result.fun) and (best is None or result.fun < best[0]):
            best = (float(result.fun), np.asarray(result.x, dtype=float))
    if best is None:
        raise FitError(f"wrench axis {axis}: the likelihood could not be optimised")
    cached = seen.get(best[1].tobytes())
    if cached is None:
        value, _ = objective(best[1])  # also records the jitter at the optimum
        cached = (value, objective.last_jitter)
    theta0, theta1, sigma2 = (math.exp(float(v)) for v in best[1])
    return Optimum(theta0, theta1, sigma2, cached[0], cached[1])


def single_threaded_fit() -> AbstractContextManager[object]:
    """:func:`~mapcli.model.numerics.single_threaded_blas` for a fit: scipy's LAPACK (the
    polish's, a BLAS of its own) is loaded first, so that it is held to one thread too.

    Entered before scipy was loaded, the limit would not reach scipy's BLAS and the
    first fit of a process would factor on every core: other last bits than every later
    fit of the same inputs (and than the same fit on a machine with another core count).
    """
    from scipy.linalg import lapack  # noqa: F401 - loaded before the limit is set

    return single_threaded_blas()


def optimise_columns(inputs: np.ndarray, columns: Sequence[np.ndarray], names: Sequence[str],
                     restarts: int, jobs: int) -> tuple[np.ndarray, list[Optimum]]:
    """Fit every wrench column on one run's inputs, sharing the grid's spectra.

    Call with BLAS held to one thread (:func:`single_threaded_fit`).

    Args:
        inputs: ndarray of shape (N, 14), embedded inputs.
        columns: ``m`` contiguous ndarrays of shape (N,), the axes' raw wrench.
        names: the ``m`` axes' names, for messages.
        restarts: see :func:`polish`.
        jobs: threads for the eigendecompositions (used from 80 steps on).

    Returns:
        ``(d2, optima)``: the squared distances (N, N) and one :class:`Optimum` per column.
    """
    d2, theta1_bounds, grid = prepare(inputs)
    threads = jobs if inputs.shape[0] >= _PARALLEL_MIN_STEPS else 1
    spectra = thread_map(threads, lambda g: spectrum(d2, float(g), columns), list(grid))
    return d2, [polish(d2, theta1_bounds, spectra, j, columns[j], names[j], restarts)
                for j in range(len(columns))]


