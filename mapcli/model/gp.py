"""One Gaussian Process per wrench axis (seed eqs. 1-4): the fitted records and predict.

Each wrench axis ``w_k`` of a run is modelled as ``w_k = f_k(D) + eps`` (eq. 1)
with a zero-mean GP prior ``f_k ~ GP(0, K_k(D))`` (eqs. 2-3) on the embedded
inputs ``D`` (:mod:`mapcli.model.kernel`); the hyperparameters of each axis
maximise the log marginal likelihood (eq. 4, :mod:`mapcli.model.optimise`).

Output side: the GP is zero-mean on the *raw* wrench (N and N m), as in the seed
(eq. 2). The mean is not subtracted and nothing is rescaled: the a-priori zero
wrench far from the demonstrated states is part of the model (seed Sec. III-A).

:meth:`WrenchModel.fit` fits a run; :meth:`WrenchModel.predict` gives an axis's
posterior at new inputs; :meth:`WrenchModel.to_dict` / :meth:`WrenchModel.from_dict`
are the ``wrench_model.joblib`` payload (the GPs only: the inputs and wrench are
rebuilt from the stored run).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from functools import cached_property
from typing import Any, Literal, overload

import numpy as np

from mapcli.errors import FitError, MapcliError, ModelError
from mapcli.model.axes import AXES, axis_columns, is_constant
from mapcli.model.kernel import KERNEL, InputScaling, embed_inputs, squared_distances
from mapcli.model.numerics import cholesky, job_count, solve_lower
from mapcli.model.optimise import DEFAULT_RESTARTS, optimise_columns, single_threaded_fit


@dataclass(frozen=True)
class AxisGP:
    """The fitted GP of one wrench axis.

    Attributes:
        axis: one of :data:`~mapcli.model.axes.AXES`.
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
class RunOnAxes:
    """A run's embedded inputs and raw wrench on a demo's axes, with no GPs fitted: all
    that the features following the demo's GP along the run (``residual``,
    ``transient``) read of the run, so ``assess`` with those kinds fits nothing.

    Attributes:
        inputs: ndarray of shape (n_steps, 14), embedded inputs (:func:`embed_inputs`).
        wrench: ndarray of shape (n_steps, n_axes), raw wrench of ``axis_names``.
        axis_names: the axes, a subsequence of :data:`AXES`.
    """

    inputs: np.ndarray
    wrench: np.ndarray
    axis_names: tuple[str, ...]

    @classmethod
    def embed(cls, t: np.ndarray, position: np.ndarray, orientation: np.ndarray,
              wrench: np.ndarray, scaling: InputScaling, *,
              axes: Sequence[str] | None = None) -> RunOnAxes:
        """The run's inputs embedded exactly as :meth:`WrenchModel.fit` embeds them
        (same arguments), and its wrench columns of ``axes`` (None: all six).

        Raises:
            FitError: see :func:`embed_inputs`; a wrench not of shape (N, 6), or
                non-finite on a kept axis; unknown or out-of-order axis names.
        """
        inputs = embed_inputs(t, position, orientation, scaling)
        wrench = np.asarray(wrench, dtype=float)
        if wrench.shape != (inputs.shape[0], len(AXES)):
            raise FitError(f"wrench of shape {wrench.shape} does not match {inputs.shape[0]} "
                           "time steps; expected (N, 6)")
        names = AXES if axes is None else tuple(axes)
        kept = wrench[:, list(axis_columns(names))]
        if not np.all(np.isfinite(kept)):
            raise FitError("the wrench has non-finite values; check the F/T stream")
        return cls(inputs=inputs, wrench=kept, axis_names=names)

    @property
    def n_steps(self) -> int:
        """Number of time steps N."""
        return int(self.inputs.shape[0])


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

    @classmethod
    def fit(cls, t: np.ndarray, position: np.ndarray, orientation: np.ndarray,
            wrench: np.ndarray, scaling: InputScaling, *, jobs: int | None = None,
            restarts: int = DEFAULT_RESTARTS, axes: Sequence[str] | None = None
            ) -> WrenchModel:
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
                demo's :func:`~mapcli.model.axes.live_axes`); None means all six. The
                others are ignored. Each axis's fit depends on its own column only, so
                a model of fewer axes has bit-identical GPs for the axes it keeps.

        Returns:
            The fitted model; its ``axes[j]`` for axis ``a = axes[j]`` at column ``k =
            AXES.index(a)`` equals ``fit_axis(inputs, wrench[:, k], a, restarts=restarts)``.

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
        with single_threaded_fit():
            d2, optima = optimise_columns(inputs, columns, names, restarts, n_jobs)
        gps = tuple(AxisGP(name, *optimum) for name, optimum in zip(names, optima, strict=True))
        kept = wrench if names == AXES else wrench[:, list(index)]
        model = cls(scaling=scaling, inputs=inputs, wrench=kept, axes=gps)
        d2.flags.writeable = False
        vars(model)["sq_distances"] = d2  # what the cached property would compute
        return model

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
            ndarray of shape (n_steps, n_steps); equal to ``KERNEL(inputs, inputs,
            theta0, theta1)`` plus ``sigma2 + jitter`` on the diagonal.
        """
        gp = self.axes[k]
        cov = gp.theta0 * KERNEL.correlation(self.sq_distances, gp.theta1)
        cov[np.diag_indices_from(cov)] += gp.sigma2 + gp.jitter
        return cov

    @overload
    def predict(self, inputs: np.ndarray, k: int, *, return_std: Literal[False] = ...,
                return_cov: Literal[False] = ..., noise: bool = ...) -> np.ndarray: ...

    @overload
    def predict(self, inputs: np.ndarray, k: int, *, return_std: Literal[True],
                return_cov: Literal[False] = ..., noise: bool = ...
                ) -> tuple[np.ndarray, np.ndarray]: ...

    @overload
    def predict(self, inputs: np.ndarray, k: int, *, return_std: Literal[False] = ...,
                return_cov: Literal[True], noise: bool = ...
                ) -> tuple[np.ndarray, np.ndarray]: ...

    def predict(self, inputs: np.ndarray, k: int, *, return_std: bool = False,
                return_cov: bool = False, noise: bool = False
                ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Posterior of axis k's latent ``f_k`` at new inputs, given the run's data.

        Standard GP regression on the model of eqs. 1-3, with ``K = K_k`` (noise
        included), ``K_*`` the noise-free kernel between the run's and the new
        inputs and ``K_**`` among the new inputs::

            mean = K_*^T K^-1 w_k,    cov = K_** - K_*^T K^-1 K_*

        computed from the Cholesky factor ``K = L L^T`` as ``V = L^-1 K_*``,
        ``mean = V^T L^-1 w_k``, ``cov = K_** - V^T V`` (symmetrised); ``L^-1`` and
        ``L^-1 w_k`` are computed once per axis and kept (a demo predicts at every
        run it judges). Call it with BLAS held to one thread
        (:func:`single_threaded_blas`) for reproducible bits.

        Args:
            inputs: ndarray of shape (M, 14), embedded inputs (:func:`embed_inputs`).
            k: index into :attr:`axes`.
            return_std: also return the standard deviation, shape (M,), from the
                diagonal only (variance floored at 0).
            return_cov: also return the covariance, shape (M, M).
            noise: add ``sigma2_k`` to the variance: the spread of a new measurement
                ``w = f + eps`` rather than of ``f``.

        Returns:
            ``mean`` of shape (M,), or ``(mean, std)`` or ``(mean, cov)``.

        Raises:
            ValueError: both ``return_std`` and ``return_cov``.
            FitError: ``K`` not positive definite even with jitter.
        """
        if return_std and return_cov:
            raise ValueError("at most one of return_std and return_cov can be requested")
        gp = self.axes[k]
        beta = self._solved(k)[1]
        v = self._projected(inputs, k)                                          # (N, M)
        mean = v.T @ beta
        if return_cov:
            cov = KERNEL(inputs, inputs, gp.theta0, gp.theta1) - v.T @ v
            cov = 0.5 * (cov + cov.T)
            if noise:
                cov[np.diag_indices_from(cov)] += gp.sigma2
            return mean, cov
        if return_std:
            latent = np.maximum(gp.theta0 - np.sum(v * v, axis=0), 0.0)  # K_** diag: theta0
            return mean, np.sqrt(latent + gp.sigma2 if noise else latent)
        return mean

    def _cross_distances(self, inputs: np.ndarray) -> np.ndarray:
        """:func:`squared_distances` (N, M) of the model's inputs to ``inputs`` (M, 14),
        kept for the last ``inputs`` seen: every axis, and the features and the reasons
        of one run, predict at the same inputs."""
        last = vars(self).get("_last_cross")
        if last is not None and last[0].shape == inputs.shape and np.array_equal(last[0], inputs):
            return last[1]
        d2 = squared_distances(self.inputs, inputs)
        d2.flags.writeable = False
        vars(self)["_last_cross"] = (np.array(inputs), d2)
        return d2

    def _projected(self, inputs: np.ndarray, k: int) -> np.ndarray:
        """``V = L^-1 K_*`` (N, M) of axis k at ``inputs`` (M, 14), kept per axis for the
        last inputs seen: the features and the reasons of one run both predict there."""
        d2 = self._cross_distances(inputs)
        kept: dict[int, tuple[np.ndarray, np.ndarray]] = vars(self).setdefault(
            "_last_projected", {})
        if k in kept and kept[k][0] is d2:
            return kept[k][1]
        gp = self.axes[k]
        v = self._solved(k)[0] @ (gp.theta0 * KERNEL.correlation(d2, gp.theta1))
        v.flags.writeable = False
        kept[k] = (d2, v)
        return v

    def _solved(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``(L^-1, L^-1 w_k)`` of axis k, ``K_k = L L^T``: (N, N) and (N,), computed on
        first use and kept. ``L^-1`` is the solve of ``L`` against the identity; ``L``
        is the square root of ``K_k``, so its condition number is that of ``K_k``'s
        square root."""
        cache: dict[int, tuple[np.ndarray, np.ndarray]] = vars(self).setdefault("_solved_axes", {})
        if k not in cache:
            lower = cholesky(self.covariance(k))[0]                             # zeros above
            lower_inv = solve_lower(lower, np.eye(self.n_steps))
            beta = solve_lower(lower, self.wrench[:, k])
            lower_inv.flags.writeable = False
            beta.flags.writeable = False
            cache[k] = (lower_inv, beta)
        return cache[k]

    def to_dict(self) -> dict[str, Any]:
        """The ``wrench_model.joblib`` payload: kernel name, scaling and the axes' GPs."""
        return {
            "kernel": KERNEL.name,
            "scaling": asdict(self.scaling),
            "axes": [asdict(axis) for axis in self.axes],
        }

    @classmethod
    def from_dict(cls, payload: Mapping[str, Any], t: np.ndarray, position: np.ndarray,
                  orientation: np.ndarray, wrench: np.ndarray,
                  expected: Sequence[str]) -> WrenchModel:
        """Inverse of :meth:`to_dict`: the stored GPs on the stored run's arrays.

        Args:
            payload: from :meth:`to_dict`.
            t, position, orientation: the run's (N,), (N, 3) and (N, 4) arrays.
            wrench: the run's ndarray of shape (N, 6).
            expected: the axes the manifest lists for this model.

        Raises:
            ModelError: the payload's axes are not ``expected`` or not a subsequence
                of :data:`AXES`. Malformed entries raise ``KeyError``/``TypeError``.
        """
        scaling = InputScaling(**payload["scaling"])
        axes = tuple(AxisGP(**axis) for axis in payload["axes"])
        names = tuple(gp.axis for gp in axes)
        if names != tuple(expected):
            raise ModelError(f"the wrench model holds axes {' '.join(names) or '(none)'} but "
                             f"the manifest lists {' '.join(expected) or '(none)'}")
        try:
            index = axis_columns(names)
        except MapcliError:
            raise ModelError(f"the wrench model holds axes {' '.join(names)}, not a "
                             f"subsequence of {' '.join(AXES)}") from None
        inputs = embed_inputs(t, position, orientation, scaling)
        kept = wrench if names == AXES else wrench[:, list(index)]
        return cls(scaling=scaling, inputs=inputs, wrench=kept, axes=axes)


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
    with single_threaded_fit():
        _, (optimum,) = optimise_columns(inputs, [w], [axis], restarts, 1)
    return AxisGP(axis, *optimum)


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


def _check_restarts(restarts: int) -> None:
    if restarts < 0:
        raise FitError(f"restarts must be at least 0, not {restarts}")
