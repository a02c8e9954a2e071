"""The ``band`` feature kind: a run's GP residual against the spread of the training successes.

The demo GP predicts, at the RUN's own goal-relative inputs ``d_n`` (the run
DTW-aligned onto the demo's N steps), the wrench a run should measure there:
``mu_k(d_n)`` and the predictive variance of a new measurement ``v_nk = var
f_k(d_n) + sigma2_k`` (noise included; :meth:`~mapcli.model.gp.WrenchModel.predict`
with ``noise=True``). The run's residual is ``r_nk = w_nk - mu_k(d_n)``
(:func:`residuals`).

The training successes say how far a good run's residual legitimately strays,
step by step: over the successes ``s`` of the training set (:func:`fit_band`)::

    m_nk = mean_s r_snk,    V_nk = var_s r_snk   (ddof 1; 0 for a single success)

and a run's feature per axis is the log mean square of its residual standardised by
that band (:func:`band_features`)::

    z_nk = (r_nk - m_nk) / sqrt(V_nk + v_nk),    f_k = ln(1/N sum_n z_nk^2 + 1e-6)

(the 1e-6 keeps a run exactly on the band finite; ``mean z^2`` is about 1 for a
good run). ``v_nk`` keeps the band at least as wide as the demo GP's own
predictive spread, so a band of two successes (whose leave-one-out bands are a
single run, ``V = 0``) still has width.

The features depend on the labels, so they are computed honestly
(:func:`training_band_features`): a training success is scored against the band
of the OTHER training successes (leave-one-success-out), a training failure
against the band of all of them, and a new run against the band of all of them.
With no other success to learn from (a cross-validation split holding a single
success), a success is scored against the demo alone (``m = 0``, ``V = 0``).

Arrays of runs stack along a first axis: ``r_all``, ``v_all`` of shape
(n_runs, N, n_axes). :func:`band_predict` is a
:data:`~mapcli.validation.Predict` over such stacks, for cross-validation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapcli.errors import FitError, ModelError
from mapcli.labels import SUCCESS
from mapcli.model.axes import axis_columns
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import embed_inputs
from mapcli.model.numerics import single_threaded_blas
from mapcli.runs import Run

LOG_FLOOR = 1e-6
"""Added to ``mean z^2`` before the log (module notes)."""


@dataclass(frozen=True)
class SuccessBand:
    """The training successes' residual band, per step and axis.

    Attributes:
        mean: ndarray of shape (N, n_axes), ``m``: the successes' mean residual.
        var: ndarray of shape (N, n_axes), ``V`` >= 0: their residual variance (ddof 1;
            zeros for a single success or none).
        n_success: how many successes it was learned from.
    """

    mean: np.ndarray
    var: np.ndarray
    n_success: int

    def to_dict(self) -> dict[str, Any]:
        """Plain arrays and an int: model data the restricted joblib loader accepts."""
        return {"mean": np.asarray(self.mean, dtype=float),
                "var": np.asarray(self.var, dtype=float), "n_success": int(self.n_success)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SuccessBand:
        """Inverse of :meth:`to_dict`.

        Raises:
            ModelError: missing keys, wrong shapes, negative or non-finite values.
        """
        try:
            band = cls(mean=np.asarray(data["mean"], dtype=float),
                       var=np.asarray(data["var"], dtype=float),
                       n_success=int(data["n_success"]))
        except (KeyError, TypeError, ValueError) as error:
            raise ModelError(f"the success band is damaged ({error!r}); retrain the model"
                             ) from None
        if (band.mean.ndim != 2 or band.var.shape != band.mean.shape or band.mean.size == 0
                or not np.all(np.isfinite(band.mean)) or not np.all(np.isfinite(band.var))
                or np.any(band.var < 0.0) or band.n_success < 1):
            raise ModelError("the success band is damaged (wrong shapes or values); "
                             "retrain the model")
        return band


def residuals(demo: WrenchModel, run: Run) -> tuple[np.ndarray, np.ndarray]:
    """The run's residual against the demo GP at the run's own inputs.

    Args:
        demo: the demonstration's wrench model (its axes are the columns).
        run: the run, DTW-aligned onto the demo's N steps (``t`` (N,), ``position``
            (N, 3), ``orientation`` (N, 4), ``wrench`` (N, 6)).

    Returns:
        ``(r, v)``, each of shape (N, n_axes): ``w - mu`` and the predictive variance
        of a measurement (noise included), in ``demo.axis_names`` order.

    Raises:
        FitError: the run has another number of steps than the demo.
    """
    if run.n_steps != demo.n_steps:
        raise FitError(f"the run has {run.n_steps} time steps and the demonstration "
                       f"{demo.n_steps}; align the run onto the demonstration with DTW first")
    inputs = embed_inputs(run.t, run.position, run.orientation, demo.scaling)
    wrench = np.asarray(run.wrench, dtype=float)[:, list(axis_columns(demo.axis_names))]
    r = np.empty_like(wrench)
    v = np.empty_like(wrench)
    with single_threaded_blas():  # reproducible bits, as every feature
        for k in range(len(demo.axes)):
            mu, sd = demo.predict(inputs, k, return_std=True, noise=True)
            r[:, k] = wrench[:, k] - mu
            v[:, k] = sd ** 2
    return r, v


def fit_band(success_residuals: np.ndarray) -> SuccessBand:
    """The band of the successes' residuals ``(n_success, N, n_axes)``; none (n = 0) is
    the demo's own band (zeros), one has no spread (``var`` zeros)."""
    pool = np.asarray(success_residuals, dtype=float)
    if pool.ndim != 3:
        raise FitError(f"success residuals of shape {pool.shape}: expected (n, N, n_axes)")
    n = pool.shape[0]
    mean = pool.mean(axis=0) if n else np.zeros(pool.shape[1:])
    var = pool.var(axis=0, ddof=1) if n > 1 else np.zeros(pool.shape[1:])
    return SuccessBand(mean, var, n)


def band_features(band: SuccessBand, r: np.ndarray, v_pred: np.ndarray) -> np.ndarray:
    """``f_k = ln(mean_n z_nk^2 + 1e-6)`` of one run (module notes).

    Args:
        band: the success band, (N, n_axes).
        r: ndarray of shape (N, n_axes), the run's residual (:func:`residuals`).
        v_pred: ndarray of shape (N, n_axes), > 0, the demo's predictive variance there.

    Returns:
        ndarray of shape (n_axes,).

    Raises:
        FitError: the run's steps or axes are not the band's.
    """
    r = np.asarray(r, dtype=float)
    if r.shape != band.mean.shape or np.shape(v_pred) != r.shape:
        raise FitError(f"a residual of shape {r.shape} cannot be judged against a success "
                       f"band of shape {band.mean.shape} (steps, axes); retrain against "
                       "this demonstration")
    z = (r - band.mean) / np.sqrt(band.var + np.asarray(v_pred, dtype=float))
    return np.log(np.mean(z ** 2, axis=0) + LOG_FLOOR)


def training_band_features(r_all: np.ndarray, v_all: np.ndarray, labels: Sequence[str]
                           ) -> np.ndarray:
    """Features of the training runs, honestly: each success against the band of the
    other successes, each failure against the band of all of them.

    Args:
        r_all: ndarray of shape (n, N, n_axes), the runs' residuals.
        v_all: ndarray of shape (n, N, n_axes), their predictive variances.
        labels: (n,) ``"success"`` / ``"failure"``.

    Returns:
        ndarray of shape (n, n_axes).
    """
    r_all = np.asarray(r_all, dtype=float)
    good = np.array([label == SUCCESS for label in labels], dtype=bool)
    full = fit_band(r_all[good])
    rows = []
    for i in range(len(r_all)):
        if good[i]:
            others = good.copy()
            others[i] = False
            rows.append(band_features(fit_band(r_all[others]), r_all[i], v_all[i]))
        else:
            rows.append(band_features(full, r_all[i], v_all[i]))
    return np.vstack(rows) if rows else np.zeros((0, r_all.shape[-1]))


def stack(r_all: np.ndarray, v_all: np.ndarray) -> np.ndarray:
    """Residuals and variances side by side, (n, N, 2 n_axes): one row per run, so a
    cross-validation can split them like any other input (:func:`band_predict`)."""
    return np.concatenate([np.asarray(r_all, dtype=float), np.asarray(v_all, dtype=float)],
                          axis=-1)


def _unstack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    half = x.shape[-1] // 2
    return x[..., :half], x[..., half:]


def band_predict(train_x: np.ndarray, train_y: Sequence[str], test_x: np.ndarray
                 ) -> np.ndarray:
    """p(success) of each test run from the station's classifier on band features: the
    band refitted on the training successes only (:func:`training_band_features` for the
    training rows, the full training band for the test rows).

    Args:
        train_x: ndarray of shape (n, N, 2 n_axes), :func:`stack` of the training runs.
        train_y: (n,) their labels.
        test_x: ndarray of shape (m, N, 2 n_axes), :func:`stack` of the runs to judge.

    Returns:
        ndarray of shape (m,).
    """
    from mapcli.validation import nb_predictor

    r_train, v_train = _unstack(train_x)
    r_test, v_test = _unstack(test_x)
    features = training_band_features(r_train, v_train, train_y)
    full = fit_band(r_train[[label == SUCCESS for label in train_y]])
    test = np.vstack([band_features(full, r, v) for r, v in zip(r_test, v_test, strict=True)])
    return nb_predictor("band")(features, train_y, test)
