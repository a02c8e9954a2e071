"""Tests of the Gaussian Naive Bayes classifier (seed eqs. 7-8)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from sklearn.naive_bayes import GaussianNB

from mapcli.classifier import CLASSES, NaiveBayes, fit_naive_bayes
from mapcli.errors import FitError, LabelsError, ModelError


def training_set(seed: int = 0, n: int = 40, k: int = 6) -> tuple[np.ndarray, list[str]]:
    rng = np.random.default_rng(seed)
    labels = ["success" if v else "failure" for v in rng.random(n) < 0.6]
    labels[:2] = ["success", "failure"]
    shift = np.array([1.5 if lab == "failure" else 0.0 for lab in labels])
    X = rng.normal(size=(n, k)) * rng.uniform(0.1, 3.0, k) + shift[:, None]
    return X, labels


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_probabilities_match_gaussian_nb(seed: int) -> None:
    X, labels = training_set(seed)
    ours = fit_naive_bayes(X, labels)
    reference = GaussianNB().fit(X, labels)
    assert list(reference.classes_) == list(CLASSES) == list(ours.classes)
    rng = np.random.default_rng(seed + 10)
    queries = np.vstack([
        rng.normal(size=(50, 6)) * 2.0,
        rng.normal(size=(5, 6)) * 1e3,       # extreme: naive probabilities would be 0/0
        np.full((1, 6), 1e150),
        X[:5],
    ])
    np.testing.assert_allclose(ours.predict_proba(queries), reference.predict_proba(queries),
                               rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(ours.p_success(queries), reference.predict_proba(queries)[:, 1],
                               atol=1e-9)
    np.testing.assert_allclose(ours.joint_log_likelihood(queries[:50]),
                               reference.predict_joint_log_proba(queries[:50]), rtol=1e-12)
    proba = ours.predict_proba(queries)
    assert np.all(np.isfinite(proba))
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, rtol=1e-12)


def test_parameters_are_gaussian_nb_ones() -> None:
    X, labels = training_set(3)
    ours = fit_naive_bayes(X, labels, var_smoothing=1e-3)
    reference = GaussianNB(var_smoothing=1e-3).fit(X, labels)
    np.testing.assert_array_equal(ours.theta, reference.theta_)
    np.testing.assert_array_equal(ours.var, reference.var_)
    np.testing.assert_array_equal(ours.class_prior, reference.class_prior_)
    assert ours.var_smoothing == 1e-3 and ours.n_features == 6


def test_one_run_as_a_vector() -> None:
    X, labels = training_set()
    model = fit_naive_bayes(X, labels)
    assert model.predict_proba(X[0]).shape == (1, 2)
    with pytest.raises(FitError, match="trained on 6 features"):
        model.predict_proba(np.zeros((2, 5)))


def test_dict_round_trip_gives_identical_predictions() -> None:
    X, labels = training_set(4)
    model = fit_naive_bayes(X, labels)
    data = json.loads(json.dumps(model.to_dict()))
    again = NaiveBayes.from_dict(data)
    np.testing.assert_array_equal(again.predict_proba(X), model.predict_proba(X))
    assert again.classes == model.classes


@pytest.mark.parametrize("damage", [
    lambda d: d.pop("theta"),
    lambda d: d.__setitem__("var", [[1.0, 2.0]]),
    lambda d: d.__setitem__("classes", ["ok", "not ok"]),
    lambda d: d["var"][0].__setitem__(0, -1.0),
])
def test_damaged_dicts_are_model_errors(damage) -> None:  # noqa: ANN001
    X, labels = training_set()
    data = fit_naive_bayes(X, labels).to_dict()
    damage(data)
    with pytest.raises(ModelError, match="retrain the model"):
        NaiveBayes.from_dict(data)


def test_one_class_is_a_labels_error() -> None:
    X, _ = training_set()
    with pytest.raises(LabelsError, match="all 40 labelled runs are 'success'"):
        fit_naive_bayes(X, ["success"] * 40)


def test_bad_training_data() -> None:
    X, labels = training_set()
    with pytest.raises(LabelsError, match="unknown labels 'ok'"):
        fit_naive_bayes(X, ["ok"] + labels[1:])
    with pytest.raises(FitError, match="do not match"):
        fit_naive_bayes(X, labels[:-1])
    with pytest.raises(FitError, match="not finite"):
        fit_naive_bayes(np.where(X > 2.0, np.nan, X), labels)
    with pytest.raises(FitError, match="same value in all runs"):
        fit_naive_bayes(np.full_like(X, 1 / 6), labels)


def test_import_does_not_load_sklearn() -> None:
    code = "import sys, mapcli.classifier; print('sklearn' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_axis_log_likelihood_is_the_per_feature_normal_density() -> None:
    from scipy.stats import norm

    X, labels = training_set(seed=3)
    nb = fit_naive_bayes(X, labels)
    per_axis = nb.axis_log_likelihood(X[:5])                          # (5, 2, 6)
    assert per_axis.shape == (5, 2, 6)
    expected = norm.logpdf(X[:5, None, :], loc=nb.theta[None], scale=np.sqrt(nb.var)[None])
    np.testing.assert_allclose(per_axis, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.log(nb.class_prior) + per_axis.sum(axis=2),
                               nb.joint_log_likelihood(X[:5]), rtol=1e-12)
