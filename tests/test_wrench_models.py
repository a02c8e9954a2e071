"""Tests of the per-axis wrench GPs (seed eqs. 1-4)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from mapcli.errors import FitError
from mapcli.model.axes import AXES
from mapcli.model.gp import AxisGP, WrenchModel, fit_axis
from mapcli.model.kernel import KERNEL, InputScaling, embed_inputs, squared_distances
from mapcli.model.numerics import cholesky
from mapcli.model.optimise import Objective, log_marginal_likelihood


def random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def snap_fit_run(n: int = 80, seed: int = 0, *, shift: float = 0.0,
                 amp: float = 1.0) -> tuple[np.ndarray, ...]:
    """A simulated snap-fit: approach, contact, snap; (t, position, orientation, wrench)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0, n)
    x0 = rng.normal(0.0, 0.02, 3) + np.array([0.0, 0.0, 0.05])
    position = x0 * np.exp(-3.0 * t)[:, None] + rng.normal(0.0, 2e-4, (n, 3))
    angle = 0.2 * np.exp(-3.0 * t) + rng.normal(0.0, 1e-3, n)
    axis = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    q = np.column_stack([np.sin(angle / 2)[:, None] * axis, np.cos(angle / 2)])
    q[rng.random(n) < 0.3] *= -1.0  # sign flips as in real logs
    contact = 1.0 / (1.0 + np.exp(-(t - 1.2 - shift) * 20.0))
    wrench = np.column_stack([
        amp * 2.0 * contact * np.sin(3.0 * t) + rng.normal(0.0, 0.05, n),
        amp * np.exp(-(((t - 1.3 - shift) / 0.05) ** 2)) + rng.normal(0.0, 0.05, n),
        -amp * 15.0 * contact * (1.0 + 0.5 * np.sin(8.0 * t)) + rng.normal(0.0, 0.05, n),
        0.1 * contact + rng.normal(0.0, 0.005, n),
        -0.05 * contact * t + rng.normal(0.0, 0.005, n),
        0.3 + rng.normal(0.0, 0.005, n),
    ])
    return t, position, q, wrench


def embedded(n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    t, position, q, wrench = snap_fit_run(n, seed)
    return embed_inputs(t, position, q, InputScaling.from_demo(t, position)), wrench


def sklearn_gpr(theta0: float, theta1: float, sigma2: float, bounds: np.ndarray | None = None,
                restarts: int = 0, seed: int = 0):  # noqa: ANN201 - test helper
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    if bounds is None:
        b0 = b1 = b2 = (1e-12, 1e12)
    else:
        e = np.exp(bounds)
        b0, b2 = tuple(e[0]), tuple(e[2])
        b1 = (1.0 / math.sqrt(e[1, 1]), 1.0 / math.sqrt(e[1, 0]))
    kernel = (ConstantKernel(theta0, b0) * RBF(1.0 / math.sqrt(theta1), b1)
              + WhiteKernel(sigma2, b2))
    return GaussianProcessRegressor(kernel, alpha=0.0, normalize_y=False,
                                    optimizer="fmin_l_bfgs_b" if bounds is not None else None,
                                    n_restarts_optimizer=restarts, random_state=seed)


# -- inputs and kernel -----------------------------------------------------------------------


def test_embedding_distance_is_exact() -> None:
    rng = np.random.default_rng(1)
    n = 40
    t = np.sort(rng.uniform(0.0, 3.0, n))
    x = rng.normal(0.0, 0.05, (n, 3))
    q = random_quaternions(rng, n)
    scaling = InputScaling(t_scale=1.7, x_scale=0.03)
    d2 = squared_distances(*(2 * [embed_inputs(t, x, q, scaling)]))
    dt = (t[:, None] - t[None, :]) / 1.7
    dx = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=2) / 0.03**2
    phi = 1.0 - (q @ q.T) ** 2
    np.testing.assert_allclose(d2, dt**2 + dx + phi, rtol=1e-12, atol=1e-12)
    assert np.all(np.diag(d2) == 0.0)


def test_embedding_normalises_and_is_sign_invariant() -> None:
    rng = np.random.default_rng(2)
    n = 25
    t, x, q = np.arange(n, dtype=float), rng.normal(size=(n, 3)), random_quaternions(rng, n)
    scaling = InputScaling(1.0, 1.0)
    flipped = q * np.where(rng.random(n) < 0.5, -1.0, 1.0)[:, None]
    a = embed_inputs(t, x, q, scaling)
    np.testing.assert_array_equal(a, embed_inputs(t, x, flipped, scaling))
    np.testing.assert_allclose(a, embed_inputs(t, x, 3.0 * q, scaling), rtol=1e-15, atol=1e-15)
    assert a.shape == (n, 14)


def test_kernel_is_positive_definite_on_rotations() -> None:
    rng = np.random.default_rng(3)
    n = 60
    q = random_quaternions(rng, n)
    inputs = embed_inputs(np.zeros(n), np.zeros((n, 3)), q, InputScaling(1.0, 1.0))
    for theta1 in (0.5, 5.0, 50.0):
        k = KERNEL(inputs, inputs, 2.0, theta1)
        np.testing.assert_allclose(k, k.T)
        assert np.linalg.eigvalsh(k).min() > -1e-10
        # the seed's phi term: k = theta0 exp(-theta1/2 (1 - <q, q'>^2))
        np.testing.assert_allclose(k, 2.0 * np.exp(-theta1 / 2 * (1 - (q @ q.T) ** 2)),
                                   rtol=1e-12)


def test_input_scaling_rule() -> None:
    t = np.array([1.0, 2.0, 5.0])
    position = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, 0.6]])
    scaling = InputScaling.from_demo(t, position)
    assert scaling.t_scale == 4.0
    assert scaling.x_scale == pytest.approx(math.sqrt(0.06))
    still = InputScaling.from_demo(np.zeros(3), np.zeros((3, 3)))
    assert still == InputScaling(t_scale=1.0, x_scale=1e-4)
    with pytest.raises(FitError, match="non-finite"):
        InputScaling.from_demo(np.array([0.0, np.nan]), np.zeros((2, 3)))


# -- eq. 4 and its gradient ------------------------------------------------------------------


@pytest.mark.parametrize("params", [(1.0, 2.0, 0.1), (25.0, 80.0, 1e-3), (0.01, 0.3, 1e-4),
                                    (3.0, 900.0, 0.02)])
def test_log_likelihood_matches_sklearn(params: tuple[float, float, float]) -> None:
    inputs, wrench = embedded(70)
    w = wrench[:, 2]
    theta0, theta1, sigma2 = params
    value, grad = log_marginal_likelihood(inputs, w, np.log(params))
    gpr = sklearn_gpr(theta0, theta1, sigma2).fit(inputs, w)
    sk_theta = np.log([theta0, 1.0 / math.sqrt(theta1), sigma2])
    sk_value, sk_grad = gpr.log_marginal_likelihood(sk_theta, eval_gradient=True)
    assert value == pytest.approx(sk_value, rel=1e-8)
    # d/d ln theta1 = -1/2 d/d ln length_scale
    np.testing.assert_allclose(grad, sk_grad * np.array([1.0, -0.5, 1.0]), rtol=1e-6,
                               atol=1e-8 * abs(sk_value))


def test_gradient_matches_finite_differences() -> None:
    inputs, wrench = embedded(50, seed=4)
    for k, point in ((0, (-1.5, 3.5, -5.0)), (2, (3.0, 4.0, -3.0)), (5, (-3.0, -2.0, -10.0))):
        x = np.array(point)
        _, grad = log_marginal_likelihood(inputs, wrench[:, k], x)
        h = 1e-5
        numeric = [(log_marginal_likelihood(inputs, wrench[:, k], x + h * e)[0]
                    - log_marginal_likelihood(inputs, wrench[:, k], x - h * e)[0]) / (2 * h)
                   for e in np.eye(3)]
        np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-6)


def test_cholesky_jitter_fallback() -> None:
    ones = np.ones((6, 6))  # rank one: dpotrf fails at the second pivot
    factor, jitter = cholesky(ones)
    assert jitter > 0.0
    lower = np.tril(factor)
    np.testing.assert_allclose(lower @ lower.T, ones + jitter * np.eye(6), atol=1e-12)
    assert cholesky(np.eye(3))[1] == 0.0
    with pytest.raises(FitError, match="not positive definite"):
        cholesky(-np.eye(3))


def test_duplicated_inputs_fall_back_to_jitter() -> None:
    inputs, wrench = embedded(40)
    doubled = np.vstack([inputs, inputs])
    w = np.concatenate([wrench[:, 2], wrench[:, 2]])
    log_params = np.array([3.0, 0.0, -60.0])  # sigma2 ~ 1e-26: K is singular
    value, grad = log_marginal_likelihood(doubled, w, log_params)
    assert math.isfinite(value) and np.all(np.isfinite(grad))
    objective = Objective(squared_distances(doubled, doubled), w)
    assert objective(log_params)[0] == value
    assert objective.last_jitter > 0.0
    gp = fit_axis(doubled, w, "fz")
    assert math.isfinite(gp.log_likelihood) and gp.jitter >= 0.0


# -- fitting ---------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_optimum_at_least_as_good_as_sklearn(seed: int) -> None:
    from mapcli.model.optimise import prepare

    t, position, q, wrench = snap_fit_run(60, seed, shift=0.05 * seed, amp=1.0 + 0.3 * seed)
    inputs = embed_inputs(t, position, q, InputScaling.from_demo(t, position))
    _, theta1_bounds, _ = prepare(inputs)
    for k in (0, 1, 2):
        w = wrench[:, k]
        ours = fit_axis(inputs, w, AXES[k], restarts=2)
        bounds = KERNEL.bounds(w, theta1_bounds)
        m2 = float(np.mean(w * w))
        gpr = sklearn_gpr(0.9 * m2, 1.0 / float(np.median(squared_distances(inputs, inputs))),
                          0.1 * m2, bounds=bounds, restarts=2, seed=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gpr.fit(inputs, w)
        best = gpr.log_marginal_likelihood_value_
        assert ours.log_likelihood >= best - 1e-6 * abs(best), (AXES[k], best)


def test_fit_wrench_model_shapes_and_covariance() -> None:
    t, position, q, wrench = snap_fit_run(50)
    scaling = InputScaling.from_demo(t, position)
    model = WrenchModel.fit(t, position, q, wrench, scaling, jobs=1)
    assert isinstance(model, WrenchModel)
    assert [gp.axis for gp in model.axes] == list(AXES)
    assert model.inputs.shape == (50, 14) and model.n_steps == 50
    gp = model.axes[2]
    cov = model.covariance(2)
    expected = KERNEL(model.inputs, model.inputs, gp.theta0, gp.theta1)
    np.testing.assert_allclose(cov, expected + (gp.sigma2 + gp.jitter) * np.eye(50))
    # the stored likelihood is eq. 4 at the stored hyperparameters
    value, _ = log_marginal_likelihood(model.inputs, wrench[:, 2],
                                       np.log([gp.theta0, gp.theta1, gp.sigma2]))
    assert gp.log_likelihood == pytest.approx(value, rel=1e-12)
    # the fit does not subtract the mean: zero-mean GP on the raw wrench
    assert np.array_equal(model.wrench, wrench)


def test_results_do_not_depend_on_jobs_and_match_fit_axis() -> None:
    t, position, q, wrench = snap_fit_run(90, seed=5)  # >= 80 steps: the grid uses threads
    scaling = InputScaling.from_demo(t, position)
    one = WrenchModel.fit(t, position, q, wrench, scaling, jobs=1)
    two = WrenchModel.fit(t, position, q, wrench, scaling, jobs=2)
    again = WrenchModel.fit(t, position, q, wrench, scaling)
    assert one.axes == two.axes == again.axes
    assert fit_axis(one.inputs, wrench[:, 1], "fy") == one.axes[1]
    assert all(isinstance(gp, AxisGP) for gp in one.axes)


def test_constant_wrench_axis_is_a_fit_error() -> None:
    t, position, q, wrench = snap_fit_run(30)
    wrench[:, 4] = 0.25
    scaling = InputScaling.from_demo(t, position)
    with pytest.raises(FitError, match=r"wrench axis ty is constant \(0.25\)"):
        WrenchModel.fit(t, position, q, wrench, scaling)


@pytest.mark.parametrize(("change", "message"), [
    (lambda a: a[3].__setitem__((5, 0), np.nan), "non-finite"),
    (lambda a: a[2].__setitem__(slice(None), 0.0), "zero quaternion"),
])
def test_bad_runs_are_fit_errors(change, message: str) -> None:  # noqa: ANN001
    arrays = list(snap_fit_run(30))
    change(arrays)
    t, position, q, wrench = arrays
    with pytest.raises(FitError, match=message):
        WrenchModel.fit(t, position, q, wrench, InputScaling(2.0, 0.01))


def test_mismatched_shapes_and_options_are_fit_errors() -> None:
    t, position, q, wrench = snap_fit_run(30)
    scaling = InputScaling.from_demo(t, position)
    with pytest.raises(FitError, match="expected"):
        WrenchModel.fit(t, position, q, wrench[:-1], scaling)
    with pytest.raises(FitError, match="jobs"):
        WrenchModel.fit(t, position, q, wrench, scaling, jobs=0)
    with pytest.raises(FitError, match="identical"):
        WrenchModel.fit(np.zeros(30), np.zeros((30, 3)), np.tile([0, 0, 0, 1.0], (30, 1)),
                         wrench, scaling)


# -- the kernel object, predict and the payload ------------------------------------------------


def test_kernel_names_itself_as_stored_in_the_shipped_model() -> None:
    import json
    from pathlib import Path

    from mapcli.model_store import load_joblib

    model_dir = Path(__file__).resolve().parent.parent / "sample_logs" / "model"
    stored = json.loads((model_dir / "manifest.json").read_text())["demos"]["default"]["kernel"]
    path = model_dir / "demos" / "default" / "wrench_model.joblib"
    payload = load_joblib(path.read_bytes(), path)
    assert KERNEL.name == stored == payload["kernel"] == str(KERNEL)
    assert KERNEL.hyperparameter_names == ("theta0", "theta1", "sigma2")


def test_kernel_bounds_follow_the_axis_data() -> None:
    t, position, q, wrench = snap_fit_run(40)
    inputs = embed_inputs(t, position, q, InputScaling.from_demo(t, position))
    d2 = squared_distances(inputs, inputs)
    w = wrench[:, 2]
    bounds = KERNEL.bounds(w, KERNEL.theta1_bounds(d2))
    m2 = float(np.mean(w * w))
    assert bounds.shape == (3, 2) and np.all(bounds[:, 0] < bounds[:, 1])
    np.testing.assert_allclose(np.exp(bounds[0]), [1e-6 * m2, 1e2 * m2], rtol=1e-12)
    assert math.exp(bounds[1, 0]) == pytest.approx(1e-8 / float(d2.max()), rel=1e-12)


def test_predict_is_gp_regression() -> None:
    t, position, q, wrench = snap_fit_run(40)
    scaling = InputScaling.from_demo(t, position)
    model = WrenchModel.fit(t, position, q, wrench, scaling, jobs=1, axes=("fx", "fz"))
    new = embed_inputs(t[::3] + 0.01, position[::3], q[::3], scaling)        # (M, 14)
    for k, gp in enumerate(model.axes):
        k_inv = np.linalg.inv(model.covariance(k))
        cross = KERNEL(model.inputs, new, gp.theta0, gp.theta1)
        mean = cross.T @ k_inv @ model.wrench[:, k]
        cov = KERNEL(new, new, gp.theta0, gp.theta1) - cross.T @ k_inv @ cross
        scale = float(np.max(np.abs(model.wrench[:, k])))
        np.testing.assert_allclose(model.predict(new, k), mean, atol=1e-8 * scale)
        mu, got_cov = model.predict(new, k, return_cov=True)
        np.testing.assert_allclose(got_cov, cov, atol=1e-8 * gp.theta0)
        assert np.array_equal(got_cov, got_cov.T)
        _, std = model.predict(new, k, return_std=True)
        np.testing.assert_allclose(std**2, np.maximum(np.diag(cov), 0.0), atol=1e-8 * gp.theta0)
        _, noisy = model.predict(new, k, return_std=True, noise=True)
        np.testing.assert_allclose(noisy**2, std**2 + gp.sigma2, rtol=1e-12)
    with pytest.raises(ValueError, match="at most one"):
        model.predict(new, 0, return_std=True, return_cov=True)


def test_the_first_fit_of_a_process_is_every_later_fit_bit_for_bit() -> None:
    """scipy (the polish's LAPACK, a BLAS of its own) is loaded by the first fit; the
    fit's one-thread limit must reach it, or that fit factors on every core and gets
    other last bits. In a fresh interpreter that has not loaded scipy: fit, fit again."""
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import sys\n"
        "from test_wrench_models import snap_fit_run\n"
        "from mapcli.model.gp import WrenchModel\n"
        "from mapcli.model.kernel import InputScaling\n"
        "assert 'scipy.linalg' not in sys.modules\n"
        "t, position, q, wrench = snap_fit_run(150)\n"
        "scaling = InputScaling.from_demo(t, position)\n"
        "fits = [WrenchModel.fit(t, position, q, wrench, scaling, jobs=1).axes "
        "for _ in range(3)]\n"
        "print(fits[0] == fits[1] == fits[2])\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=Path(__file__).parent, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "True"


def test_predictions_at_inputs_seen_before_are_reused_and_never_stale(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A model keeps each axis's projection for the last inputs it predicted at (the
    features and the reasons of a run both predict there): asking again costs no kernel
    evaluation, and after other inputs every prediction is a fresh model's, bit for bit."""
    from mapcli.model.numerics import single_threaded_blas

    with single_threaded_blas():  # reproducible bits, as every caller of predict holds
        check_reuse(monkeypatch)


def check_reuse(monkeypatch: pytest.MonkeyPatch) -> None:
    t, position, q, wrench = snap_fit_run(40)
    scaling = InputScaling.from_demo(t, position)
    model = WrenchModel.fit(t, position, q, wrench, scaling, jobs=1, axes=("fx", "fz"))
    a = embed_inputs(t[::2] + 0.01, position[::2], q[::2], scaling)
    b = embed_inputs(t[1::2] - 0.01, position[1::2], q[1::2], scaling)

    def fresh(inputs: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        other = WrenchModel.fit(t, position, q, wrench, scaling, jobs=1, axes=("fx", "fz"))
        return other.predict(inputs, k, return_std=True, noise=True)

    expected = {(name, k): fresh(x, k) for name, x in (("a", a), ("b", b)) for k in (0, 1)}
    for k in (0, 1):  # the first prediction of an axis also factors its covariance
        model.predict(model.inputs, k)
    calls = []
    correlation = KERNEL.correlation
    monkeypatch.setattr(type(KERNEL), "correlation",
                        staticmethod(lambda d2, theta1: calls.append(1) or correlation(d2, theta1)))
    for name, x in (("a", a), ("a", np.array(a)), ("b", b), ("a", a)):
        for k in (0, 1):
            before = len(calls)
            mean_only = model.predict(x, k)
            mean, sd = model.predict(x, k, return_std=True, noise=True)
            assert len(calls) - before <= 1  # the second call reused the projection
            assert np.array_equal(mean_only, mean)
            assert np.array_equal(mean, expected[name, k][0])
            assert np.array_equal(sd, expected[name, k][1])
    assert len(calls) == 2 * 3  # a, b, a again: one kernel evaluation per axis each
    # (the second "a" is an equal copy: the inputs are compared by value)


def test_payload_round_trip() -> None:
    from mapcli.errors import ModelError

    t, position, q, wrench = snap_fit_run(30)
    scaling = InputScaling.from_demo(t, position)
    model = WrenchModel.fit(t, position, q, wrench, scaling, jobs=1, axes=("fy", "tz"))
    payload = model.to_dict()
    assert payload["kernel"] == KERNEL.name and [a["axis"] for a in payload["axes"]] == ["fy",
                                                                                          "tz"]
    back = WrenchModel.from_dict(payload, t, position, q, wrench, ("fy", "tz"))
    assert back.axes == model.axes and back.scaling == model.scaling
    assert np.array_equal(back.inputs, model.inputs) and np.array_equal(back.wrench,
                                                                        model.wrench)
    with pytest.raises(ModelError, match="manifest lists fx"):
        WrenchModel.from_dict(payload, t, position, q, wrench, ("fx",))
