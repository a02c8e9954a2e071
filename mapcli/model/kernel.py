"""The seed's kernel (eq. 3) and the input embedding it is a plain SE kernel on.

The GP inputs are ``D = [t, X, Q]``: time, goal-relative position and
goal-relative orientation. The seed's kernel is::

    k(d_n, d_m) = theta0 * exp(-theta1/2 * (|dt|^2 + |dx|^2 + phi)) + sigma2 [n == m]

with ``phi = 1 - <q_n, q_m>^2``. That ``phi`` equals ``0.5 * ||q_n q_n^T - q_m
q_m^T||_F^2``, so the kernel is an ordinary squared exponential on the embedded
features ``[t / t_scale, x / x_scale, vec(q q^T) / sqrt(2)]`` (:func:`embed_inputs`):
positive definite and invariant to the sign of ``q``. The scales come from the
demonstration (:meth:`InputScaling.from_demo`) and are reused for every
reproduction, so one shared ``theta1`` weighs seconds, metres and rotations alike.

:data:`KERNEL` is the one kernel object: it evaluates ``k``, knows its
hyperparameters' names and their bounds on an axis, and names itself
(:attr:`SeedKernel.name`, the text stored in model files).

Kernel exponents are clipped at -80, i.e. entries below ``1.8e-35 theta0`` are
raised to that value: far below rounding against the diagonal, and it keeps
subnormal floats (slow in LAPACK) out of the factorisations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mapcli.errors import FitError

N_INPUTS = 14
"""Width of an embedded input row: t (1), x (3), vec(q q^T) upper triangle (10)."""

MIN_EXPONENT = -80.0
"""Kernel exponents are clipped here: exp(-80) = 1.8e-35 is far below rounding."""

_MIN_X_SCALE_M = 1e-4  # 0.1 mm: below an arm's repeatability, spread is noise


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


@dataclass(frozen=True)
class SeedKernel:
    """The seed's kernel (eq. 3) on embedded inputs, in the manner of scikit-learn's.

    Calling it gives the noise-free part ``theta0 * exp(-theta1/2 |a - b|^2)``; the
    noise ``sigma2`` is added on the diagonal of a model's own covariance
    (:meth:`~mapcli.model.gp.WrenchModel.covariance`).

    Class attributes:
        name: the kernel written out; stored as ``"kernel"`` in every
            ``wrench_model.joblib`` and manifest entry (byte-identical since v1).
        hyperparameter_names: ``("theta0", "theta1", "sigma2")``, the order of
            every parameter vector and of :meth:`bounds`' rows.
        theta1_range: ``theta1`` bounds as multiples of ``1 / d2_max`` and
            ``1 / d2_nn`` (see :meth:`theta1_bounds`).
    """

    name: ClassVar[str] = "theta0*exp(-theta1/2*(|dt|^2+|dx|^2+1-<q,q'>^2)) + sigma2*I"
    hyperparameter_names: ClassVar[tuple[str, ...]] = ("theta0", "theta1", "sigma2")
    theta1_range: ClassVar[tuple[float, float]] = (1e-8, 1e2)

    def __str__(self) -> str:
        return self.name

    def __call__(self, inputs_a: np.ndarray, inputs_b: np.ndarray, theta0: float,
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
        return theta0 * self.correlation(squared_distances(inputs_a, inputs_b), theta1)

    @staticmethod
    def correlation(d2: np.ndarray, theta1: float) -> np.ndarray:
        """``exp(-theta1/2 d2)`` (same shape as ``d2``, Fortran order), the exponent
        clipped at :data:`MIN_EXPONENT`."""
        arg = np.multiply(d2, -0.5 * theta1, order="F")
        np.maximum(arg, MIN_EXPONENT, out=arg)
        return np.exp(arg, out=arg)

    def theta1_bounds(self, d2: np.ndarray) -> tuple[float, float]:
        """``(ln theta1_min, ln theta1_max)`` from the inputs' squared distances (N, N).

        From ``1e-8 / d2_max`` (a kernel constant to 1e-8 over the whole run: the
        optimum of an axis that only carries an offset lies there) to ``1e2 /
        d2_nn`` (neighbouring samples decorrelated completely), with ``d2_max``
        the largest and ``d2_nn`` the median non-zero nearest-neighbour distance.
        """
        off = np.where(np.eye(d2.shape[0], dtype=bool), np.inf, d2)
        positive = np.where(off > 0.0, off, np.inf)
        nearest = positive.min(axis=1)
        d2_nn = float(np.median(nearest[np.isfinite(nearest)]))
        low, high = self.theta1_range
        return math.log(low / float(d2.max())), math.log(high / d2_nn)

    def bounds(self, w: np.ndarray, theta1_bounds: tuple[float, float]) -> np.ndarray:
        """Log-space bounds of the hyperparameters on one axis, shape (3, 2).

        With ``m2 = mean(w^2)`` (the second moment a zero-mean GP must explain)
        and ``var = var(w)``: ``theta0`` in ``[1e-6 m2, 1e2 m2]``; ``theta1`` in
        ``theta1_bounds``; ``sigma2`` in ``[max(1e-6 var, 1e-9 m2), 10 m2]``,
        which keeps ``K`` well conditioned (``cond(K) <~ N theta0 / sigma2``).

        Args:
            w: ndarray of shape (N,), the axis's raw wrench.
            theta1_bounds: from :meth:`theta1_bounds`.
        """
        m2 = float(np.mean(w * w))
        var = float(np.var(w))
        return np.array([
            [math.log(1e-6 * m2), math.log(1e2 * m2)],
            list(theta1_bounds),
            [math.log(max(1e-6 * var, 1e-9 * m2)), math.log(10.0 * m2)],
        ])


KERNEL = SeedKernel()
"""The kernel every wrench GP uses."""
