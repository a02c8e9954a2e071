"""Similarity features between a demonstration's and a run's wrench GPs (seed eqs. 5-6).

The kinds, one value per modelled wrench axis k: all six of
:data:`~mapcli.model.axes.AXES`, or the demo's live axes when some are constant
in the demo (a 3-axis force sensor: ``fx fy fz``); the sums below run over the
modelled axes only.

``paper`` (the seed, eqs. 5-6)
    The Hellinger distance between the two zero-mean GPs, i.e. between
    ``N(0, K1)`` and ``N(0, K2)`` with ``K1 = K_k^demo`` (demo inputs, demo
    hyperparameters, noise included) and ``K2 = K_k^rep`` (run inputs, run
    hyperparameters), both N x N::

        h_k = sqrt(1 - BC_k),    BC_k = |K1|^(1/4) |K2|^(1/4) / |(K1 + K2) / 2|^(1/2)   (eq. 5)
        m_k = h_k / sum_j h_j                                                         (eq. 6)

    The seed prints ``sqrt(1/2 |K1 + K2|)`` in the denominator; for N x N
    matrices the Hellinger distance needs ``|(K1 + K2)/2|^(1/2)`` (otherwise
    it is not bounded by 1), which is what is computed. If every ``h_k`` is 0
    (a model against itself), ``m_k = 1/n`` for ``n`` modelled axes.

``bhattacharyya``
    The unnormalised Bhattacharyya distance of the same two Gaussians,
    ``-ln BC_k = -ln(1 - h_k^2)``. Unlike ``h_k`` it does not saturate at 1
    when N is large.

``predictive``
    The Bhattacharyya distance between the two GPs' posterior predictive
    distributions of the latent ``f_k`` at the demo's inputs ``X_d``, each GP
    conditioned on its own data::

        mu1 = K_dd^1 (K^1)^-1 w^demo,   S1 = K_dd^1 - K_dd^1 (K^1)^-1 K_dd^1
        mu2 = K_rd^2^T (K^2)^-1 w^rep,  S2 = K_dd^2 - K_rd^2^T (K^2)^-1 K_rd^2

    (``K^i`` with noise at the model's own inputs, ``K_dd^i`` and ``K_rd^2``
    noise-free kernels of model i at the demo inputs and between run and demo
    inputs), then with ``S1' = S1 + eps I``, ``S2' = S2 + eps I``,
    ``S = (S1' + S2') / 2``::

        D_B = 1/8 (mu1 - mu2)^T S^-1 (mu1 - mu2) + 1/2 ln(|S| / sqrt(|S1'| |S2'|))

    The posterior covariances are near-singular: ``S1``'s eigenvalues are
    ``lam sigma2 / (lam + sigma2) < sigma2`` (demo noise) and many are tiny.
    The jitter ``eps_k = max(sigma2_k^demo, 1e-10 (theta0_k^demo +
    theta0_k^rep))`` floors them at the demo's noise variance: mean
    differences below the sensor noise do not count, ``cond(S1') <= 2``, and
    the rounding error of ``K - V^T V`` (about ``1e-14 theta0``) stays far
    below it (docs/performance.md compares a smaller floor). ``eps`` depends on
    the demo only (up to the floor), so all runs compared with one demo share it.

    The posteriors are :meth:`~mapcli.model.gp.WrenchModel.predict` with
    ``return_cov=True``.

``residual``
    Where the force went, against the demo GP followed along the run's OWN
    goal-relative inputs ``D_r`` (the envelope check done on the pose, not the
    clock). With ``mu_k(D_r)`` the demo GP's posterior mean at the run's
    inputs (:meth:`~mapcli.model.gp.WrenchModel.predict`)::

        r_k = (1/N) sum_n (w_nk^rep - mu_k(d_n^rep))^2            mean squared residual
        P_k = (1/N) sum_n (w_nk^demo)^2 + sigma2_k^demo            the demo's wrench power
        f_k = 1/2 ln(r_k / P_k)                                    relative RMS residual, log

    The log makes the feature close to normal per class (residual energies
    are heavy-tailed), which Naive Bayes assumes; dividing by the demo's own
    power (no labels) puts demos of different force levels on one scale (measured on
    the tuning seed: docs/method.md).

``transient``
    The ``residual`` kind's ``f_k`` and, beside it, what the GPs cannot see: their
    inputs are the run's N step means, and averaging a 250 Hz wrench over 40 ms steps
    erases a snap-fit's click (a drop of a few newtons between two samples). From the
    log's wrench samples ``w_i`` in the run's window (:func:`mapcli.runs.wrench_transients`),
    with ``R_k`` the mean of the 5 largest rises ``w_(i+1)k - w_ik`` and ``D_k`` of the
    5 largest drops (:data:`~mapcli.runs.TRANSIENT_TOP`)::

        features = [f_k for each axis] + [ln R_k for each axis] + [ln D_k for each axis]

    (3 n_axes values; ``ln`` of at least 1e-9). Naive Bayes treats the three per axis as
    independent like any other features. A weak click (a hook that caught only its
    edge) or an extra, stiffer one (a hook engaging late) moves ``D_k`` / ``R_k`` of the
    force axes by a factor of 2 where the step means barely change; it is the default
    kind (measured on the tuning seed: docs/method.md). The sample-to-sample change
    depends on the sensor's rate, so a station's demo and runs must be logged at one rate.

``band``
    The ``residual`` kind's residual, standardised by the spread of the TRAINING
    SUCCESSES' residuals step by step rather than by the demo's power; see
    :mod:`mapcli.band` (it needs the labels, so :func:`similarity_features` does not
    compute it).

All log-determinants come from Cholesky factors (:func:`log_det`), so nothing
over- or underflows at N = 200 and beyond, and the features are computed from
``ln BC`` directly rather than from ``h``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mapcli.errors import FitError, UnknownFeatureKind
from mapcli.model.axes import axis_columns
from mapcli.model.gp import RunOnAxes, WrenchModel
from mapcli.model.numerics import cholesky, log_det, single_threaded_blas, solve_lower

LABEL_FREE_KINDS: tuple[str, ...] = ("paper", "bhattacharyya", "predictive", "residual",
                                     "transient")
"""Feature kinds :func:`similarity_features` computes: a run against the demo alone."""

RUN_GP_KINDS: tuple[str, ...] = ("paper", "bhattacharyya", "predictive")
"""The kinds that compare the run's own fitted GPs with the demo's; the others follow the
demo's GP along the run's inputs and need no fit of the run (:class:`RunOnAxes`)."""

FEATURE_KINDS: tuple[str, ...] = (*LABEL_FREE_KINDS, "band")
"""Every feature kind ``train`` and ``evaluate`` know. ``band`` (:mod:`mapcli.band`) also
needs the training successes, so it is computed there, not by :func:`similarity_features`."""

DEFAULT_FEATURE_KIND = "transient"
"""The kind ``train --features auto`` (the default) keeps unless the station's own runs
say clearly otherwise (:mod:`mapcli.decision`). Chosen on the tuning seed only
(``mapcli simulate --seed 1``): see the module notes for ``transient``."""

TRANSIENT_FLOOR = 1e-9
"""``ln`` of a transient is taken of at least this (newtons or N·m per sample)."""

PREDICTIVE_JITTER = 1.0
"""``eps_k`` of the predictive feature, as a fraction of the demo's noise variance."""

_PREDICTIVE_FLOOR = 1e-10  # eps_k >= this times theta0^demo + theta0^rep


def check_feature_kind(kind: str, known: tuple[str, ...] = FEATURE_KINDS) -> str:
    """``kind`` if it is one of ``known`` (:data:`FEATURE_KINDS`).

    Raises:
        UnknownFeatureKind: any other kind.
    """
    if kind not in known:
        raise UnknownFeatureKind(kind, known)
    return kind


def log_affinity(k1: np.ndarray, k2: np.ndarray) -> float:
    """``ln BC`` of ``N(0, K1)`` and ``N(0, K2)`` (the log of eq. 5's ratio).

    ``ln BC = 1/4 ln|K1| + 1/4 ln|K2| - 1/2 ln|(K1 + K2) / 2|``, from Cholesky
    log-determinants; it is <= 0 and 0 exactly for identical matrices.

    Args:
        k1: symmetric positive definite ndarray of shape (N, N).
        k2: symmetric positive definite ndarray of shape (N, N).

    Raises:
        FitError: mismatched shapes or a matrix that is not positive definite.
    """
    k1 = np.asarray(k1, dtype=float)
    k2 = np.asarray(k2, dtype=float)
    if k1.ndim != 2 or k1.shape != k2.shape or k1.shape[0] != k1.shape[1]:
        raise FitError(f"cannot compare covariances of shapes {k1.shape} and {k2.shape}")
    with single_threaded_blas():
        return _log_affinity(k1, k2)


def _log_affinity(k1: np.ndarray, k2: np.ndarray) -> float:
    ld1 = log_det(cholesky(k1)[0])
    ld2 = log_det(cholesky(k2)[0])
    ld_mean = log_det(cholesky(0.5 * (k1 + k2))[0])
    return min(0.25 * ld1 + 0.25 * ld2 - 0.5 * ld_mean, 0.0)


def hellinger(k1: np.ndarray, k2: np.ndarray) -> float:
    """Hellinger distance ``h = sqrt(1 - BC)`` of ``N(0, K1)`` and ``N(0, K2)`` (eq. 5).

    Args:
        k1: symmetric positive definite ndarray of shape (N, N).
        k2: symmetric positive definite ndarray of shape (N, N).

    Returns:
        A float in ``[0, 1]``.
    """
    return _hellinger_from_log_affinity(log_affinity(k1, k2))


def _hellinger_from_log_affinity(log_bc: float) -> float:
    return min(max(math.sqrt(max(-math.expm1(log_bc), 0.0)), 0.0), 1.0)


def feature_names(kind: str, axes: Sequence[str]) -> tuple[str, ...]:
    """The name of each feature of ``kind`` for the modelled ``axes``: the axes
    themselves, and for ``transient`` also ``"<axis> rise"`` and ``"<axis> drop"``; for
    ``outcome`` (the transfer classifier's, :mod:`mapcli.outcome`) ``"end"`` then
    ``"<axis> final"``."""
    if kind == "outcome":
        return ("end", *(f"{a} final" for a in axes))
    if kind != "transient":
        return tuple(axes)
    return (*axes, *(f"{a} rise" for a in axes), *(f"{a} drop" for a in axes))


def feature_width(kind: str, n_axes: int) -> int:
    """How many features ``kind`` gives a run of ``n_axes`` modelled axes
    (:func:`feature_names`'s count)."""
    return len(feature_names(kind, [str(k) for k in range(n_axes)]))


def similarity_features(demo: WrenchModel, run: WrenchModel | RunOnAxes, kind: str,
                        transients: np.ndarray | None = None) -> np.ndarray:
    """The similarity features of a run against the demonstration, one per modelled axis
    (three for ``transient``).

    Args:
        demo: the demonstration's wrench model.
        run: the run's wrench model, DTW-aligned onto the demo's N steps, of the
            same axes (:attr:`~mapcli.model.gp.WrenchModel.axis_names`); for the
            kinds not in :data:`RUN_GP_KINDS` its inputs and wrench are enough
            (:class:`~mapcli.model.gp.RunOnAxes`).
        kind: one of :data:`LABEL_FREE_KINDS` (see the module notes).
        transients: (2, 6) the run's :attr:`~mapcli.runs.Run.transients`; needed
            for ``transient`` only.

    Returns:
        ndarray of shape (n_axes,), in ``demo.axis_names`` order (all six
        :data:`~mapcli.model.axes.AXES` for a six-axis demo): ``m_k`` (eq. 6)
        for ``paper``, ``-ln BC_k`` for ``bhattacharyya``, ``D_B`` of the
        posteriors for ``predictive``; (3 n_axes,) for ``transient``, named by
        :func:`feature_names`.

    Raises:
        UnknownFeatureKind: unknown ``kind``, or ``band`` (which needs a band).
        FitError: the two models have different numbers of steps or different axes;
            ``transient`` without ``transients`` (a run file from an older mapcli).
        TypeError: a kind of :data:`RUN_GP_KINDS` given a run with no fitted GPs.
    """
    check_feature_kind(kind, LABEL_FREE_KINDS)
    if kind in RUN_GP_KINDS and not isinstance(run, WrenchModel):
        raise TypeError(f"the {kind} features compare the run's fitted GPs; fit them first")
    if kind == "transient":
        if transients is None:
            raise FitError("the run was ingested without its wrench transients (a run file "
                           "of an older mapcli); ingest the log again")
        columns = list(axis_columns(demo.axis_names))
        rises_drops = np.asarray(transients, dtype=float)[:, columns]
        return np.concatenate([similarity_features(demo, run, "residual"),
                               np.log(np.maximum(rises_drops, TRANSIENT_FLOOR)).ravel()])
    if demo.n_steps != run.n_steps:
        raise FitError(f"the run has {run.n_steps} time steps and the demonstration "
                       f"{demo.n_steps}; align the run onto the demonstration with DTW first")
    if demo.axis_names != run.axis_names:
        raise FitError(f"the run models wrench axes {' '.join(run.axis_names)} and the "
                       f"demonstration {' '.join(demo.axis_names)}; fit the run on the "
                       "demonstration's axes")
    n_axes = len(demo.axes)
    with single_threaded_blas():
        if kind == "residual":
            return np.array([_log_relative_residual(demo, run, k) for k in range(n_axes)])
        assert isinstance(run, WrenchModel)  # RUN_GP_KINDS, checked above
        if kind == "predictive":
            return np.array([_predictive_distance(demo, run, k) for k in range(n_axes)])
        log_bc = np.array([_log_affinity(demo.covariance(k), run.covariance(k))
                           for k in range(n_axes)])
    if kind == "bhattacharyya":
        return np.maximum(-log_bc, 0.0)
    h = np.array([_hellinger_from_log_affinity(float(v)) for v in log_bc])   # eq. 5
    total = float(h.sum())
    if total == 0.0:
        return np.full(n_axes, 1.0 / n_axes)
    return h / total                                                         # eq. 6


def _predictive_distance(demo: WrenchModel, run: WrenchModel, k: int) -> float:
    """Bhattacharyya distance of the two posteriors at the demo inputs (module notes)."""
    mu1, s1 = demo.predict(demo.inputs, k, return_cov=True)
    mu2, s2 = run.predict(demo.inputs, k, return_cov=True)
    eps = max(PREDICTIVE_JITTER * demo.axes[k].sigma2,
              _PREDICTIVE_FLOOR * (demo.axes[k].theta0 + run.axes[k].theta0))
    diag = np.diag_indices_from(s1)
    s1[diag] += eps
    s2[diag] += eps
    s = 0.5 * (s1 + s2)
    factor = cholesky(s)[0]
    delta = solve_lower(factor, mu1 - mu2)
    mahalanobis = float(delta @ delta)
    log_ratio = log_det(factor) - 0.5 * (log_det(cholesky(s1)[0]) + log_det(cholesky(s2)[0]))
    return max(0.125 * mahalanobis + 0.5 * log_ratio, 0.0)


def _log_relative_residual(demo: WrenchModel, run: WrenchModel | RunOnAxes, k: int) -> float:
    """``f_k`` of the residual kind (module notes): the run's wrench against the demo
    GP's mean at the run's own inputs, relative to the demo's wrench power, log."""
    mean = demo.predict(run.inputs, k)
    residual = float(np.mean((run.wrench[:, k] - mean) ** 2))
    power = float(np.mean(demo.wrench[:, k] ** 2)) + demo.axes[k].sigma2
    # floor: a run on the demo's mean exactly would give ln 0; 1e-12 of the power is
    # far below any sensor's resolution
    return 0.5 * math.log(max(residual, 1e-12 * power) / power)
