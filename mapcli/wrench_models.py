"""One Gaussian Process per wrench axis (seed eqs. 1-4).

Each wrench axis ``w_k`` of a run is modelled as ``w_k = f_k(D) + eps`` (eq. 1)
with a zero-mean GP prior ``f_k ~ GP(0, K_k(D))`` (eqs. 2-3) on the inputs
``D = [t, X, Q]``: time, goal-relative position and goal-relative orientation.
The seed's kernel is::

    k(d_n, d_m) = theta0 * exp(-theta1/2 * (|dt|^2 + |dx|^2 + phi)) + sigma2 [n == m]

with ``phi = 1 - <q_n, q_m>^2``. That ``phi`` equals ``0.5 * ||q_n q_n^T - q_m
q_m^T||_F^2``, so the kernel is an ordinary squared exponential on the embedded
features ``[t / t_scale, x / x_scale, vec(q q^T) / sqrt(2)]`` (:func:`embed_inputs`):
positive definite and invariant to the sign of ``q``. The scales come from the
demonstration (:meth:`InputScaling.from_demo`) and are reused for every
reproduction, so one shared ``theta1`` weighs seconds, metres and rotations alike.

The hyperparameters ``(theta0, theta1, sigma2)`` of each axis maximise the log
marginal likelihood (eq. 4)::

    ln p(w | theta, D) = -1/2 ln|K| - 1/2 w^T K^-1 w - N/2 ln(2 pi)

whose gradient in log-parameter space is
``d/d ln theta_j = 1/2 tr((alpha alpha^T - K^-1) dK/d ln theta_j)``, ``alpha = K^-1 w``.

Output side: the GP is zero-mean on the *raw* wrench (N and N m), as in the seed
(eq. 2). The mean is not subtracted and nothing is rescaled: the a-priori zero
wrench far from the demonstrated states is part of the model (seed Sec. III-A).

How a fit works (:func:`fit_axis`):

1. **Bounds** (log space), from the axis data and the inputs, with ``m2 =
   mean(w^2)`` (the second moment a zero-mean GP must explain), ``var = var(w)``:

   - ``theta0`` in ``[1e-6 m2, 1e2 m2]``;
   - ``sigma2`` in ``[max(1e-6 var, 1e-9 m2), 10 m2]``, which keeps ``K`` well
     conditioned (``cond(K) <~ N theta0 / sigma2``);
   - ``theta1`` in ``[1e-8 / d2_max, 1e2 / d2_nn]``, with ``d2_max`` the largest
     and ``d2_nn`` the median non-zero nearest-neighbour squared distance of the
     embedded inputs: from a kernel constant to 1e-8 over the whole run (the
     optimum of an axis that only carries an offset, e.g. an uncompensated
     torque, lies there) to one that decorrelates neighbouring samples
     completely.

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
   No random numbers: a refit gives identical bytes. On 96 simulated axes this
   found an optimum at least as good as scikit-learn's (same bounds, same
   number of restarts) every time, and better in 3.

Kernel exponents are clipped at -80, i.e. entries below ``1.8e-35 theta0`` are
raised to that value: far below rounding against the diagonal, and it keeps
subnormal floats (which made ``dpotrf`` 2.5x slower) out of LAPACK.

Cholesky fallback: if ``K`` is not numerically positive definite, a jitter
``mean(diag K) * 10**j`` for ``j = -10, -9, ..., -4`` is added to the diagonal;
the first that works is used (and recorded in :attr:`AxisGP.jitter` if it is
needed at the optimum); if none does, :class:`~mapcli.errors.FitError` is raised.
With the noise bounds above this practically never happens.

Parallelism (measured on the 2-core build machine): the grid's
eigendecompositions go through numpy's LAPACK, which releases the GIL, and are
spread over ``jobs`` threads (``concurrent.futures``) for runs of at least 80
steps (26 -> 16 ms at N = 150; below 80 steps the threads cost more than they
save). The polish stays on the calling thread: scipy's f2py LAPACK wrappers
(``dpotrf``, ``dpotri``) hold the GIL, and six axes on two threads were 10-40 %
slower than on one. joblib's threading backend was not used: its result loop
polls every 10 ms, which cost 10-13 ms per call, half the grid stage. BLAS is
held to one thread during a fit (:func:`single_threaded_blas`): that is fastest
for these matrix sizes and keeps results bit-identical whatever ``jobs`` is.

Constant axes: a GP cannot be fitted to an axis that never varies (a 3-axis
force sensor's torques, published as 0). :func:`live_axes` finds the axes that
carry signal (:func:`is_constant`, :data:`CONSTANT_TOLERANCE`); the station fits
a demo's live axes only (``fit_wrench_model(..., axes=...)``) and every run on
the same axes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import AbstractContextManager
from dataclasses import dataclass
from functools import cached_property
from typing import TypeVar

import numpy as np
from scipy.linalg import lapack
from scipy.optimize import minimize
from threadpoolctl import ThreadpoolController

from mapcli.errors import FitError

AXES: tuple[str, ...] = ("fx", "fy", "fz", "tx", "ty", "tz")
"""Wrench axes in column order of a wrench array: forces (N), then torques (N m)."""

N_INPUTS = 14
"""Width of an embedded input row: t (1), x (3), vec(q q^T) upper triangle (10)."""

DEFAULT_RESTARTS = 2
"""Local maxima of the grid screen polished besides the best one."""

_LOG_2PI = math.log(2.0 * math.pi)
_LN10 = math.log(10.0)
_JITTER_EXPONENTS = tuple(range(-10, -3))  # 1e-10 ... 1e-4 times mean(diag K)
_MIN_EXPONENT = -80.0  # exp(-80) = 1.8e-35: far below rounding, keeps subnormals out
_MIN_X_SCALE_M = 1e-4  # 0.1 mm: below an arm's repeatability, spread is noise
_THETA1_LOW, _THETA1_HIGH = 1e-8, 1e2  # theta1 bounds: these over d2_max and d2_nn
_GRID_LOW, _GRID_HIGH = 1e-1, 1e1      # the screen's theta1 range, likewise
_THETA1_PER_DECADE = 2
_RATIO_PER_DECADE = 4
_MAX_ITER = 500
_PARALLEL_MIN_STEPS = 80  # below, starting threads costs more than they save (measured)

CONSTANT_TOLERANCE = 1e-9
"""An axis is constant when ``max_n |w_n - w_0| <= CONSTANT_TOLERANCE * max(1, |w_0|)``:
a million times below the resolution of any F/T sensor (~1e-3 N), so only a channel
that is published as one fixed number (a 3-axis sensor's torques, a dead channel) is
caught, up to the rounding of resampling."""

_BLAS: ThreadpoolController | None = None  # see single_threaded_blas

_T = TypeVar("_T")
_R = TypeVar("_R")


@dataclass(frozen=True)
class InputScaling:
    """Constants that put time, position and orientation on comparable scales.

    Attributes:
        t_scale: seconds; time is divided by it.
        x_scale: metres; positions are divided by it.
    """

    t_scale: float
    x_scale: float

    @classmethod
    def from_demo(cls, t: np.ndarray, position: np.ndarray) -> InputScaling:
        """Derive the scales from a demonstration.

        Rule: ``t_scale`` is the time span ``max(t) - min(t)`` (1 s if the span
        is zero), so scaled time runs over an interval of length 1.
        ``x_scale`` is the RMS spread of the positions about their centroid,
        ``sqrt(mean_n |x_n - mean(x)|^2)``, floored at 0.1 mm (below an arm's
        repeatability any spread is noise), so scaled positions have unit RMS
        spread, comparable with ``phi`` in ``[0, 1]``.

        Args:
            t: ndarray of shape (n_steps,), seconds.
            position: ndarray of shape (n_steps, 3), metres, goal-relative.

        Raises:
            FitError: non-finite or mis-shaped arrays.
        """
        t = np.asarray(t, dtype=float)
        position = np.asarray(position, dtype=float)
        if t.ndim != 1 or position.shape != (t.shape[0], 3) or t.shape[0] == 0:
            raise FitError(
                f"cannot derive input scales from time of shape {t.shape} and "
                f"positions of shape {position.shape}; expected (N,) and (N, 3)"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(position))):
            raise FitError("cannot derive input scales: the demonstration has non-finite "
                           "time or position values")
        span = float(t.max() - t.min())
        centred = position - position.mean(axis=0)
        spread = math.sqrt(float(np.mean(np.sum(centred * centred, axis=1))))
        return cls(t_scale=span if span > 0.0 else 1.0, x_scale=max(spread, _MIN_X_SCALE_M))


@dataclass(frozen=True)
class AxisGP:
    """The fitted GP of one wrench axis.

    Attributes:
        axis: one of :data:`AXES`.
        theta0: signal variance (N^2 or (N m)^2).
        theta1: inverse squared length scale on the embedded inputs.
        sigma2: noise variance (N^2 or (N m)^2).
        log_likelihood: eq. 4 at the optimum.
        jitter: diagonal jitter that had to be added to ``K`` (0.0 normally).
    """

    axis: str
    theta0: float
    theta1: float
    sigma2: float
    log_likelihood: float
    jitter: float


@dataclass(frozen=True, eq=False)
class WrenchModel:
    """The wrench GPs of one run, one per modelled axis (all six, or the live ones).

    Attributes:
        scaling: the input scales the inputs were embedded with.
        inputs: ndarray of shape (n_steps, 14), embedded inputs (:func:`embed_inputs`).
        wrench: ndarray of shape (n_steps, n_axes), raw wrench of the modelled axes,
            column k belonging to ``axes[k]``.
        axes: ``n_axes`` :class:`AxisGP` (1 to 6), in :data:`AXES` order.
    """

    scaling: InputScaling
    inputs: np.ndarray
    wrench: np.ndarray
    axes: tuple[AxisGP, ...]

    @property
    def n_steps(self) -> int:
        """Number of time steps N."""
        return int(self.inputs.shape[0])

    @property
    def axis_names(self) -> tuple[str, ...]:
        """The modelled axes' names, e.g. ``("fx", "fy", "fz")``."""
        return tuple(gp.axis for gp in self.axes)

    @cached_property
    def sq_distances(self) -> np.ndarray:
        """Read-only ndarray of shape (n_steps, n_steps): :func:`squared_distances` of
        the inputs, computed once (every axis's covariance needs them)."""
        d2 = squared_distances(self.inputs, self.inputs)
        d2.flags.writeable = False
        return d2

    def covariance(self, k: int) -> np.ndarray:
        """``K_k`` of eq. 3 at the run's own inputs, noise and jitter included.

        Args:
            k: index into :attr:`axes` (equal to the :data:`AXES` index when all six
                are modelled).

        Returns:
            ndarray of shape (n_steps, n_steps); equal to ``kernel_matrix(inputs,
            inputs, theta0, theta1)`` plus ``sigma2 + jitter`` on the diagonal.
        """
        gp = self.axes[k]
        cov = gp.theta0 * _correlation(self.sq_distances, gp.theta1)
        cov[np.diag_indices_from(cov)] += gp.sigma2 + gp.jitter
        return cov


def embed_inputs(t: np.ndarray, position: np.ndarray, orientation: np.ndarray,
                 scaling: InputScaling) -> np.ndarray:
    """Embed ``D = [t, X, Q]`` so that the seed kernel is a plain SE kernel.

    Row n is ``[t_n / t_scale, x_n / x_scale, u(q_n)]`` where ``u(q)`` holds the
    upper triangle of ``q q^T``: diagonal entries ``q_i^2 / sqrt(2)`` and
    off-diagonal entries ``q_i q_j``, so that
    ``|u(q) - u(q')|^2 = 0.5 ||q q^T - q' q'^T||_F^2 = 1 - <q, q'>^2 = phi``
    for unit quaternions. Quaternions are normalised first; ``u(q) = u(-q)``.

    Args:
        t: ndarray of shape (N,), seconds.
        position: ndarray of shape (N, 3), metres, goal-relative.
        orientation: ndarray of shape (N, 4), quaternions (x, y, z, w), goal-relative.
        scaling: the demonstration's :class:`InputScaling`.

    Returns:
        ndarray of shape (N, 14).

    Raises:
        FitError: mis-shaped or non-finite arrays, or a zero quaternion.
    """
    t = np.asarray(t, dtype=float)
    position = np.asarray(position, dtype=float)
    q = np.asarray(orientation, dtype=float)
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 0 or position.shape != (n, 3) or q.shape != (n, 4):
        raise FitError(
            f"inputs of shapes {t.shape}, {position.shape}, {q.shape} do not match; "
            "expected time (N,), position (N, 3) and orientation (N, 4)"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(position)) and np.all(np.isfinite(q))):
        raise FitError("the run has non-finite time, position or orientation values")
    norm = np.linalg.norm(q, axis=1)
    if np.any(norm < 1e-12):
        raise FitError(f"orientation sample {int(np.argmin(norm))} is a zero quaternion")
    q = q / norm[:, None]
    i, j = np.triu_indices(4)
    weight = np.where(i == j, 1.0 / math.sqrt(2.0), 1.0)
    out = np.empty((n, N_INPUTS))
    out[:, 0] = t / scaling.t_scale
    out[:, 1:4] = position / scaling.x_scale
    out[:, 4:] = q[:, i] * q[:, j] * weight
    return out


def squared_distances(inputs_a: np.ndarray, inputs_b: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances, summed from differences (no cancellation).

    Args:
        inputs_a: ndarray of shape (Na, d).
        inputs_b: ndarray of shape (Nb, d).

    Returns:
        ndarray of shape (Na, Nb); exactly 0 between identical rows.
    """
    a = np.asarray(inputs_a, dtype=float)
    b = np.asarray(inputs_b, dtype=float)
    d2 = np.zeros((a.shape[0], b.shape[0]))
    for col in range(a.shape[1]):
        diff = a[:, col, None] - b[None, :, col]
        d2 += diff * diff
    return d2


def kernel_matrix(inputs_a: np.ndarray, inputs_b: np.ndarray, theta0: float,
                  theta1: float) -> np.ndarray:
    """Noise-free kernel ``theta0 * exp(-theta1/2 * |a_n - b_m|^2)`` (eq. 3).

    Args:
        inputs_a: ndarray of shape (Na, 14).
        inputs_b: ndarray of shape (Nb, 14).
        theta0: signal variance.
        theta1: inverse squared length scale.

    Returns:
        ndarray of shape (Na, Nb).
    """
    return theta0 * _correlation(squared_distances(inputs_a, inputs_b), theta1)


def _correlation(d2: np.ndarray, theta1: float) -> np.ndarray:
    """``exp(-theta1/2 d2)`` with the exponent clipped at -80 (see the module notes)."""
    arg = np.multiply(d2, -0.5 * theta1, order="F")
    np.maximum(arg, _MIN_EXPONENT, out=arg)
    return np.exp(arg, out=arg)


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
    for exponent in _JITTER_EXPONENTS:
        jitter = scale * 10.0**exponent
        shifted = np.array(matrix, order="F")
        shifted[np.diag_indices_from(shifted)] += jitter
        factor, info = lapack.dpotrf(shifted, lower=1, clean=1, overwrite_a=1)
        if info == 0:
            return factor, jitter
    raise FitError(
        "the covariance matrix is not positive definite even with a jitter of "
        f"{scale * 10.0**_JITTER_EXPONENTS[-1]:.3g} on its diagonal"
    )


def log_det(factor: np.ndarray) -> float:
    """``ln|A|`` from the lower Cholesky factor of A (no over- or underflow)."""
    return 2.0 * float(np.sum(np.log(np.diag(factor))))


class _Objective:
    """Eq. 4 and its gradient on a fixed squared-distance matrix.

    Each call costs one ``exp`` over ``d2``, one Cholesky factorisation, one
    solve and one inverse from the factor (``dpotri``, lower triangle only).
    The (N, N) work arrays are allocated once: fresh allocations of that size
    cost page faults that were a third of an evaluation.
    """

    def __init__(self, d2: np.ndarray, w: np.ndarray) -> None:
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
        if self.half_d2_min * theta1 < _MIN_EXPONENT:
            np.maximum(kf, _MIN_EXPONENT, out=kf)
        np.exp(kf, out=kf)
        kf *= theta0                                       # noise-free K_f (eq. 3)
        np.copyto(k, kf)
        k.ravel(order="F")[diag] += sigma2
        factor, info = lapack.dpotrf(k, lower=1, clean=1, overwrite_a=1)
        jitter = 0.0
        if info != 0:
            np.copyto(k, kf)
            k.ravel(order="F")[diag] += sigma2
            factor, jitter = cholesky(k)
        self.last_jitter = jitter
        noise = sigma2 + jitter                            # K = K_f + noise I
        alpha, _ = lapack.dpotrs(factor, w, lower=1)
        logdet = 2.0 * float(np.sum(np.log(factor.ravel(order="F")[diag])))
        quad = float(w @ alpha)
        value = -0.5 * quad - 0.5 * logdet - 0.5 * n * _LOG_2PI                 # eq. 4
        # K^-1 on and below the diagonal, zeros above (clean=1), in place.
        k_inv, _ = lapack.dpotri(factor, lower=1, overwrite_c=1)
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
    objective = _Objective(squared_distances(inputs, inputs), np.asarray(w, dtype=float))
    return objective(np.asarray(log_params, dtype=float))


# -- bounds and the grid screen ------------------------------------------------------------


def _theta1_bounds(d2: np.ndarray) -> tuple[float, float]:
    """``(ln theta1_min, ln theta1_max)`` from the inputs' squared distances (N, N)."""
    off = np.where(np.eye(d2.shape[0], dtype=bool), np.inf, d2)
    positive = np.where(off > 0.0, off, np.inf)
    nearest = positive.min(axis=1)
    d2_nn = float(np.median(nearest[np.isfinite(nearest)]))
    return math.log(_THETA1_LOW / float(d2.max())), math.log(_THETA1_HIGH / d2_nn)


def _axis_bounds(w: np.ndarray, theta1_bounds: tuple[float, float]) -> np.ndarray:
    """Log-space bounds of ``(theta0, theta1, sigma2)``, shape (3, 2)."""
    m2 = float(np.mean(w * w))
    var = float(np.var(w))
    return np.array([
        [math.log(1e-6 * m2), math.log(1e2 * m2)],
        list(theta1_bounds),
        [math.log(max(1e-6 * var, 1e-9 * m2)), math.log(10.0 * m2)],
    ])


def _theta1_grid(theta1_bounds: tuple[float, float]) -> np.ndarray:
    """ln theta1 values of the screen, 2 per decade from 0.1 / d2_max to 10 / d2_nn."""
    low = theta1_bounds[0] + math.log(_GRID_LOW / _THETA1_LOW)
    high = theta1_bounds[1] - math.log(_THETA1_HIGH / _GRID_HIGH)
    count = max(2, math.ceil((high - low) / _LN10 * _THETA1_PER_DECADE) + 1)
    return np.linspace(low, high, count)


@dataclass(frozen=True)
class _Spectrum:
    """Eigendecomposition of ``C = exp(-theta1/2 d2)``, projected on wrench columns.

    Attributes:
        log_theta1: the grid value.
        eigenvalues: ndarray of shape (N,), clipped at 0.
        projections: ndarray of shape (N, m), ``U^T w`` for each column w.
    """

    log_theta1: float
    eigenvalues: np.ndarray
    projections: np.ndarray


def _spectrum(d2: np.ndarray, log_theta1: float, columns: Sequence[np.ndarray]) -> _Spectrum:
    corr = _correlation(d2, math.exp(log_theta1))
    eigenvalues, vectors = np.linalg.eigh(corr)
    projections = np.column_stack([vectors.T @ w for w in columns])
    return _Spectrum(log_theta1, np.maximum(eigenvalues, 0.0), projections)


def _ratio_grid(bounds: np.ndarray) -> np.ndarray:
    """Noise ratios ``r = sigma2 / theta0`` of the screen, 4 per decade over the bounds."""
    r_lo = bounds[2, 0] - bounds[0, 1]
    r_hi = bounds[2, 1] - bounds[0, 0]
    return np.exp(np.linspace(r_lo, r_hi, math.ceil((r_hi - r_lo) / _LN10
                                                    * _RATIO_PER_DECADE) + 1))


def _screen(spectra: Sequence[_Spectrum], column: int, bounds: np.ndarray,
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


def _check_axis(inputs: np.ndarray, w: np.ndarray, axis: str) -> None:
    if inputs.ndim != 2 or w.shape != (inputs.shape[0],):
        raise FitError(f"wrench axis {axis}: values of shape {w.shape} for inputs of "
                       f"shape {inputs.shape}")
    if inputs.shape[0] < 3:
        raise FitError(f"wrench axis {axis}: {inputs.shape[0]} time steps are too few to "
                       "fit a wrench model; record at least 3")
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(inputs))):
        raise FitError(f"wrench axis {axis} has non-finite values; check the F/T stream")
    if is_constant(w):
        raise FitError(
            f"wrench axis {axis} is constant ({float(w[0]):g}) over all {w.shape[0]} steps, "
            "so no wrench model can be fitted; check that the F/T sensor was streaming"
        )


def is_constant(w: np.ndarray) -> bool:
    """True if the values (N,) do not vary beyond :data:`CONSTANT_TOLERANCE`.

    Non-finite values are not constant (they are reported as non-finite elsewhere).
    """
    w = np.asarray(w, dtype=float)
    if w.size == 0:
        return True
    x0 = float(w[0])
    return bool(np.max(np.abs(w - x0)) <= CONSTANT_TOLERANCE * max(1.0, abs(x0)))


def live_axes(wrench: np.ndarray) -> tuple[str, ...]:
    """The axes of a wrench (N, 6) that carry signal, i.e. are not :func:`is_constant`.

    Raises:
        FitError: mis-shaped wrench, or every axis constant.
    """
    wrench = np.asarray(wrench, dtype=float)
    if wrench.ndim != 2 or wrench.shape[1] != len(AXES):
        raise FitError(f"wrench of shape {wrench.shape}; expected (N, 6)")
    live = tuple(axis for k, axis in enumerate(AXES) if not is_constant(wrench[:, k]))
    if not live:
        values = " ".join(f"{axis} {constant_text(float(wrench[0, k]))}"
                          for k, axis in enumerate(AXES)) if wrench.shape[0] else ""
        raise FitError(f"every wrench axis is constant ({values}) over all {wrench.shape[0]} "
                       "steps, so no wrench model can be fitted; check that the F/T "
                       "sensor was streaming")
    return live


def constant_text(x: float) -> str:
    """A constant axis's value for a message: ``0.0``, ``-1.5``, ``3.14159``."""
    return repr(float(f"{x:.6g}"))


def _prepare(inputs: np.ndarray) -> tuple[np.ndarray, tuple[float, float], np.ndarray]:
    """Squared distances, theta1 bounds and the theta1 grid of a run's inputs."""
    d2 = squared_distances(inputs, inputs)
    if float(d2.max()) == 0.0:
        raise FitError(f"all {inputs.shape[0]} input poses and times are identical, so no "
                       "wrench model can be fitted")
    theta1_bounds = _theta1_bounds(d2)
    return d2, theta1_bounds, _theta1_grid(theta1_bounds)


def _fit_from_spectra(d2: np.ndarray, theta1_bounds: tuple[float, float],
                      spectra: Sequence[_Spectrum], column: int, w: np.ndarray, axis: str,
                      restarts: int) -> AxisGP:
    bounds = _axis_bounds(w, theta1_bounds)
    ratios = _ratio_grid(bounds)
    table, params = _screen(spectra, column, bounds, ratios)
    objective = _Objective(d2, w)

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
    return AxisGP(axis=axis, theta0=theta0, theta1=theta1, sigma2=sigma2,
                  log_likelihood=cached[0], jitter=cached[1])


def fit_axis(inputs: np.ndarray, w: np.ndarray, axis: str, *,
             restarts: int = DEFAULT_RESTARTS) -> AxisGP:
    """Fit one axis's hyperparameters by maximising eq. 4.

    Args:
        inputs: ndarray of shape (N, 14), embedded inputs.
        w: ndarray of shape (N,), raw wrench values of ``axis``.
        axis: one of :data:`AXES` (used in the result and in messages).
        restarts: local maxima of the grid screen polished besides the best
            (``1 + restarts`` local optimisations at most).

    Returns:
        The :class:`AxisGP` with the highest log marginal likelihood found.

    Raises:
        FitError: constant or non-finite wrench, too few steps, inputs that do
            not vary, or a covariance that stays singular.
    """
    inputs = np.asarray(inputs, dtype=float)
    w = np.ascontiguousarray(w, dtype=float)
    _check_axis(inputs, w, axis)
    _check_restarts(restarts)
    with single_threaded_blas():
        d2, theta1_bounds, grid = _prepare(inputs)
        spectra = [_spectrum(d2, float(g), [w]) for g in grid]
        return _fit_from_spectra(d2, theta1_bounds, spectra, 0, w, axis, restarts)


def fit_wrench_model(t: np.ndarray, position: np.ndarray, orientation: np.ndarray,
                     wrench: np.ndarray, scaling: InputScaling, *, jobs: int | None = None,
                     restarts: int = DEFAULT_RESTARTS,
                     axes: Sequence[str] | None = None) -> WrenchModel:
    """Fit the wrench GPs of one run (eqs. 1-4), one per axis in ``axes``.

    Args:
        t: ndarray of shape (N,), seconds.
        position: ndarray of shape (N, 3), metres, goal-relative.
        orientation: ndarray of shape (N, 4), quaternions (x, y, z, w), goal-relative.
        wrench: ndarray of shape (N, 6), raw wrench (N, N m) in :data:`AXES` order.
        scaling: the demonstration's :class:`InputScaling`.
        jobs: threads to use; None means ``os.cpu_count()``. Results do not
            depend on it.
        restarts: see :func:`fit_axis`.
        axes: the axes to model, a non-empty subsequence of :data:`AXES` (e.g. the
            demo's :func:`live_axes`); None means all six. The others are ignored.
            Each axis's fit depends on its own column only, so a model of fewer
            axes has bit-identical GPs for the axes it keeps.

    Returns:
        The fitted :class:`WrenchModel`; its ``axes[j]`` for axis ``a = axes[j]`` at
        column ``k = AXES.index(a)`` equals ``fit_axis(inputs, wrench[:, k], a,
        restarts=restarts)``.

    Raises:
        FitError: see :func:`embed_inputs` and :func:`fit_axis`; unknown or
            out-of-order axis names.
    """
    inputs = embed_inputs(t, position, orientation, scaling)
    wrench = np.asarray(wrench, dtype=float)
    if wrench.shape != (inputs.shape[0], len(AXES)):
        raise FitError(f"wrench of shape {wrench.shape} does not match {inputs.shape[0]} "
                       "time steps; expected (N, 6)")
    names = AXES if axes is None else tuple(axes)
    index = axis_columns(names)
    for k, axis in zip(index, names, strict=True):  # fail fast, before any work
        _check_axis(inputs, wrench[:, k], axis)
    _check_restarts(restarts)
    n_jobs = job_count(jobs)
    if n_jobs < 1:
        raise FitError(f"jobs must be at least 1, not {jobs}")
    columns = [np.ascontiguousarray(wrench[:, k]) for k in index]
    with single_threaded_blas():
        d2, theta1_bounds, grid = _prepare(inputs)
        threads = n_jobs if inputs.shape[0] >= _PARALLEL_MIN_STEPS else 1
        spectra = _map(threads, lambda g: _spectrum(d2, float(g), columns), list(grid))
        gps = [_fit_from_spectra(d2, theta1_bounds, spectra, j, columns[j], names[j], restarts)
               for j in range(len(names))]
    kept = wrench if names == AXES else wrench[:, list(index)]
    model = WrenchModel(scaling=scaling, inputs=inputs, wrench=kept, axes=tuple(gps))
    d2.flags.writeable = False
    vars(model)["sq_distances"] = d2  # what the cached property would compute
    return model


def axis_columns(names: Sequence[str]) -> tuple[int, ...]:
    """Column of each named axis in a (N, 6) wrench, e.g. ``("fx", "tz") -> (0, 5)``.

    Raises:
        FitError: no names, or names that are not a subsequence of :data:`AXES`.
    """
    index = tuple(AXES.index(a) if a in AXES else -1 for a in names)
    if not index or -1 in index or list(index) != sorted(set(index)):
        raise FitError(f"wrench axes {' '.join(map(str, names)) or '(none)'} are not a "
                       f"non-empty subsequence of {' '.join(AXES)}")
    return index


def job_count(jobs: int | None) -> int:
    """``jobs`` as given, or the number of cores for None (the ``--jobs`` default)."""
    return (os.cpu_count() or 1) if jobs is None else jobs


def single_threaded_blas() -> AbstractContextManager[object]:
    """Context manager holding BLAS/LAPACK to one thread.

    For matrices of a few hundred rows, OpenBLAS's own threads are slower here
    (a 150 x 150 Cholesky took 175 us on two threads, 75 us on one) and their
    reduction order could change the last bits of a result. The libraries are
    looked up once (a fresh ``threadpool_limits`` scans every loaded library,
    0.4 ms a call); numpy's and scipy's BLAS are loaded by this module's imports.
    """
    global _BLAS
    if _BLAS is None:
        _BLAS = ThreadpoolController()
    return _BLAS.limit(limits=1, user_api="blas")


def _check_restarts(restarts: int) -> None:
    if restarts < 0:
        raise FitError(f"restarts must be at least 0, not {restarts}")


def _map(jobs: int, func: Callable[[_T], _R], items: Sequence[_T]) -> list[_R]:
    """``[func(x) for x in items]`` on ``jobs`` threads, results in order."""
    if jobs == 1 or len(items) < 2:
        return [func(x) for x in items]
    with ThreadPoolExecutor(max_workers=min(jobs, len(items))) as pool:
        return list(pool.map(func, items))
