"""The ``band`` feature kind: the success band's features, its honest training rows, its
stored form, and train + assess through the real CLI against the evaluation's held-out row."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import assert_trouble, run_mapcli
from helpers.toy import write_dataset

from mapcli.band import (
    LOG_FLOOR,
    SuccessBand,
    band_features,
    band_predict,
    fit_band,
    stack,
    training_band_features,
)
from mapcli.errors import ModelError, UnknownFeatureKind
from mapcli.evaluation import feature_modules, featurize, held_out, load_dataset
from mapcli.features import similarity_features
from mapcli.ingest import IngestSettings
from mapcli.labels import FAILURE, SUCCESS, read_labels
from mapcli.model_store import dump_joblib, load_joblib, sha256_bytes
from mapcli.reasons import judging_band
from mapcli.station import load_assessor
from mapcli.validation import nb_predict

N, AXES = 30, 3
SAMPLES = 40


def _base(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, 1.0, (N, AXES)), rng.uniform(0.5, 2.0, (N, AXES))


# --- the feature ---------------------------------------------------------------------


def test_identical_successes_leave_the_demo_spread_and_a_shift_of_c_sd_scores_ln_c2():
    r0, v = _base()
    band = fit_band(np.stack([r0, r0, r0]))
    assert band.n_success == 3 and np.allclose(band.var, 0.0, rtol=0, atol=1e-24)
    assert np.allclose(band_features(band, r0, v), math.log(LOG_FLOOR))
    c = np.array([0.5, 2.0, 4.0])
    shifted = r0 + c * np.sqrt(v)   # c sd of the (floor-only) band on each axis
    assert np.allclose(band_features(band, shifted, v), np.log(c ** 2 + LOG_FLOOR))


def test_the_successes_spread_widens_the_band():
    r0, v = _base()
    rng = np.random.default_rng(1)
    pool = r0 + rng.normal(0.0, 3.0, (5, N, AXES))
    band = fit_band(pool)
    assert np.allclose(band.mean, pool.mean(axis=0))
    assert np.allclose(band.var, pool.var(axis=0, ddof=1))
    shifted = band.mean + 2.0 * np.sqrt(band.var + v)
    assert np.allclose(band_features(band, shifted, v), math.log(4.0 + LOG_FLOOR))
    # the same residual against the demo's spread alone is further out
    assert np.all(band_features(SuccessBand(band.mean, 0 * band.var, 1), shifted, v)
                  > band_features(band, shifted, v))


def test_training_successes_are_scored_against_the_other_successes_only():
    rng = np.random.default_rng(2)
    r = rng.normal(0.0, 1.0, (5, N, AXES))
    v = rng.uniform(0.5, 2.0, (5, N, AXES))
    labels = [SUCCESS, FAILURE, SUCCESS, SUCCESS, FAILURE]
    got = training_band_features(r, v, labels)
    full = fit_band(r[[0, 2, 3]])
    for i, label in enumerate(labels):
        if label == SUCCESS:
            others = fit_band(r[[j for j in (0, 2, 3) if j != i]])
            assert np.allclose(got[i], band_features(others, r[i], v[i]))
            # in-sample would be optimistic: its own residual pulls the band toward it
            assert np.all(got[i] > band_features(full, r[i], v[i]))
        else:
            assert np.allclose(got[i], band_features(full, r[i], v[i]))


def test_two_successes_judge_each_other_with_the_demo_spread_alone():
    rng = np.random.default_rng(3)
    r = rng.normal(0.0, 1.0, (3, N, AXES))
    v = rng.uniform(0.5, 2.0, (3, N, AXES))
    got = training_band_features(r, v, [SUCCESS, SUCCESS, FAILURE])
    assert np.allclose(got[0], np.log(np.mean((r[0] - r[1]) ** 2 / v[0], axis=0) + LOG_FLOOR))
    assert np.allclose(got[1], np.log(np.mean((r[1] - r[0]) ** 2 / v[1], axis=0) + LOG_FLOOR))


def test_band_predict_fits_the_band_on_the_training_successes_only():
    rng = np.random.default_rng(4)
    r = rng.normal(0.0, 1.0, (6, N, AXES))
    r[3:] += 3.0   # failures far from the successes
    v = np.ones((6, N, AXES))
    labels = [SUCCESS] * 3 + [FAILURE] * 3
    x = stack(r, v)
    p = band_predict(x, labels, x)
    assert np.all(p[:3] > 0.5) and np.all(p[3:] < 0.5)
    # the test run against the band of the three successes; the training rows by the
    # leave-one-success-out rule
    test = stack(r[:1] + 0.1, v[:1])
    rows = training_band_features(r, v, labels)
    expected = nb_predict(rows, labels, band_features(fit_band(r[:3]), r[0] + 0.1, v[0])[None])
    assert band_predict(x, labels, test) == pytest.approx(expected, rel=1e-12)


def test_similarity_features_refuses_the_band_kind():
    from mapcli.model.gp import AxisGP, WrenchModel
    from mapcli.model.kernel import InputScaling, embed_inputs

    t = np.linspace(0, 1, 10)
    scaling = InputScaling(t_scale=1.0, x_scale=0.01)
    inputs = embed_inputs(t, np.zeros((10, 3)), np.tile([0.0, 0, 0, 1], (10, 1)), scaling)
    model = WrenchModel(scaling, inputs, np.ones((10, 1)), (AxisGP("fx", 1, 1, 0.1, 0, 0),))
    with pytest.raises(UnknownFeatureKind):
        similarity_features(model, model, "band")


# --- the stored band -------------------------------------------------------------------


def test_round_trip_through_the_restricted_loader_and_damage_is_refused():
    band = fit_band(np.random.default_rng(5).normal(size=(4, N, AXES)))
    again = SuccessBand.from_dict(load_joblib(dump_joblib(band.to_dict())))
    assert np.array_equal(again.mean, band.mean) and np.array_equal(again.var, band.var)
    assert again.n_success == 4
    bad_var = band.var.copy()
    bad_var[2, 1] = np.nan
    for damaged in ({"mean": band.mean, "var": band.var},                       # no count
                    {**band.to_dict(), "var": band.var[:-1]},                    # shape
                    {**band.to_dict(), "var": bad_var},                          # NaN
                    {**band.to_dict(), "var": -band.var},                        # negative
                    {**band.to_dict(), "mean": band.mean[0]},                    # 1-D
                    {**band.to_dict(), "n_success": 0}):
        with pytest.raises(ModelError):
            SuccessBand.from_dict(damaged)


def test_band_py_is_in_the_evaluation_cache_fingerprint():
    assert Path("band.py") in feature_modules()


# --- through the real CLI ------------------------------------------------------------


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("band") / "toy_snap_fit" / "dataset1", seed=5)


@pytest.fixture(scope="module")
def featurized(dataset: Path, tmp_path_factory: pytest.TempPathFactory):
    return featurize(load_dataset(dataset), settings=IngestSettings(samples=SAMPLES), jobs=1,
                     cache=tmp_path_factory.mktemp("band-cache"))


def _train(dataset: Path, model: Path, skip: int | None = None) -> None:
    rows = read_labels(dataset / "labels.csv")
    csv = model.parent / f"{model.name}-labels.csv"
    csv.write_text("log,label\n" + "".join(f"{r.path},{r.label}\n" for i, r in enumerate(rows)
                                          if i != skip))
    fit = run_mapcli("fit-demo", dataset / "demo.mcap", "-m", model, "--samples", SAMPLES,
                     "--jobs", 1)
    assert fit.returncode == 0, fit.stderr
    trained = run_mapcli("train", csv, "-m", model, "--features", "band", "--jobs", 1)
    assert trained.returncode == 0, trained.stderr


@pytest.fixture(scope="module")
def band_model(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """fit-demo + train --features band on every run, once (copy before changing it)."""
    model = tmp_path_factory.mktemp("band-model") / "model"
    _train(dataset, model)
    return model


def _copy(model: Path, target: Path) -> Path:
    shutil.copytree(model, target)
    return target


@pytest.mark.parametrize("held", [1, 6])  # a success and a failure
def test_train_and_assess_band_is_the_evaluation_band_loo_row(held, dataset, featurized,
                                                                tmp_path):
    model = tmp_path / "model"
    _train(dataset, model, skip=held)
    rows = read_labels(dataset / "labels.csv")
    result = run_mapcli("assess", "-m", model, "--json", rows[held].path, "--jobs", 1)
    assert result.returncode in (0, 1), result.stderr
    record = json.loads(result.stdout.splitlines()[0])
    assert record["feature_kind"] == "band"

    p = held_out(featurized, "band", "loo")
    assert record["p_success"] == pytest.approx(p[held], rel=1e-9, abs=1e-300)
    assert record["verdict"] == ("pass" if p[held] >= 0.5 else "fail")


def test_train_loo_refits_the_band_without_the_held_out_run(band_model, featurized):
    model = band_model  # read only
    payload = load_joblib((model / "classifier.joblib").read_bytes())
    assert np.allclose(payload["loo_p_success"], held_out(featurized, "band", "loo"),
                       rtol=1e-9, atol=1e-300)
    # the stored band is the successes' band of the residuals the evaluation caches
    good = [i for i, label in enumerate(featurized.labels) if label == SUCCESS]
    band = SuccessBand.from_dict(payload["band"])
    assert band.n_success == len(good)
    assert np.allclose(band.mean, featurized.residuals[good].mean(axis=0), rtol=1e-9,
                       atol=1e-12)

    # reasons are judged against it: mean mu + m, sd sqrt(V + v_pred)
    assessor = load_assessor(model)
    run = assessor.demo.run
    plain = judging_band(assessor.demo.model, run.t, run.position, run.orientation)
    learned = judging_band(assessor.demo.model, run.t, run.position, run.orientation,
                           assessor.success_band)
    assert np.allclose(learned.mean - plain.mean, band.mean)
    assert np.allclose(learned.sd ** 2 - plain.sd ** 2, band.var, atol=1e-12)


@pytest.mark.parametrize("damage", ["shape", "missing"])
def test_a_model_with_a_tampered_band_is_refused_in_one_line(damage, dataset, band_model,
                                                               tmp_path):
    model = _copy(band_model, tmp_path / "model")
    payload = load_joblib((model / "classifier.joblib").read_bytes())
    if damage == "shape":
        payload["band"]["var"] = payload["band"]["var"][:-3]
    else:
        del payload["band"]
    data = dump_joblib(payload)   # hash-valid: written by "another tool"
    (model / "classifier.joblib").write_bytes(data)
    manifest = json.loads((model / "manifest.json").read_text())
    manifest["files"]["classifier.joblib"] = sha256_bytes(data)
    (model / "manifest.json").write_text(json.dumps(manifest, indent=2))

    rows = read_labels(dataset / "labels.csv")
    result = run_mapcli("assess", "-m", model, rows[0].path)
    assert_trouble(result, "success band", "retrain")
