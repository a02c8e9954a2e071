"""The wrench rate check: ``ingest`` records the wrench stream's sample rate, ``train``
stores the training runs' and refuses mixed rates, ``assess`` fails for review a run of
the ``transient`` kind logged at another rate (its rises and drops are per sample).

The station is built from click logs written by the real ROS 2 writer at a chosen rate:
the same force curve in time, sampled at 250 Hz (the training rate) or at 1 kHz."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import run_mapcli
from helpers.toy import snap_fit_arrays
from helpers.writers import write_ros2_log

from mapcli.decision import (
    RATE_TOLERANCE,
    TrainingRate,
    odd_rates,
    rate_differs,
    training_rate,
)
from mapcli.errors import LabelsError, ModelError, RunError
from mapcli.reasons import SpanReason, TransientReason
from mapcli.run_files import load_run, run_from_bytes, run_to_bytes, save_run
from mapcli.runs import wrench_rate

TRAIN_HZ = 250
SLOPES = np.linspace(0.04, 0.06, 8)   # N per 250 Hz sample of the press, per good run
CLICKS = np.linspace(2.2, 3.4, 8)     # N of each good run's two clicks
WEAK = (0.8, 1.2, 1.5)                # the failed runs' clicks
PRESS_FROM_S, CLICK_AT_S = 0.6, (1.2, 1.6)


def click_log(path: Path, *, slope: float, click: float, seed: int,
              hz: int = TRAIN_HZ) -> Path:
    """A toy snap-fit's motion whose Fz is a press of ``slope`` N per 1/250 s from 0.6 s
    with two clicks (steps down) of ``click`` N at 1.2 and 1.6 s, the other axes 0: the
    same force in time at any ``hz``, so at 1 kHz its rises per sample are a quarter."""
    arrays = snap_fit_arrays(np.random.default_rng(seed), success=True, wrench_hz=hz)
    t = (arrays["wrench_t_ns"] - arrays["wrench_t_ns"][0]) * 1e-9
    fz = slope * TRAIN_HZ * np.clip(t - PRESS_FROM_S, 0.0, None)
    for at in CLICK_AT_S:
        fz[t >= at - 1e-9] -= click
    wrench = np.zeros((len(t), 6))
    wrench[:, 2] = fz
    return write_ros2_log(path, **{**arrays, "wrench": wrench})


def write_station_logs(root: Path, *, odd: dict[int, int] | None = None) -> Path:
    """demo.mcap, good_i / weak_i .mcap and labels.csv under ``root``; ``odd``: good run
    index -> the rate it is logged at instead of 250 Hz."""
    root.mkdir(parents=True, exist_ok=True)
    click_log(root / "demo.mcap", slope=0.05, click=2.8, seed=100)
    rows = []
    for i, (slope, click) in enumerate(zip(SLOPES, CLICKS, strict=True)):
        hz = (odd or {}).get(i, TRAIN_HZ)
        click_log(root / f"good_{i}.mcap", slope=slope, click=click, seed=i, hz=hz)
        rows.append(f"good_{i}.mcap,success")
    for i, click in enumerate(WEAK):
        click_log(root / f"weak_{i}.mcap", slope=0.05, click=click, seed=50 + i)
        rows.append(f"weak_{i}.mcap,failure")
    (root / "labels.csv").write_text("log,label\n" + "\n".join(rows) + "\n")
    return root / "labels.csv"


def build_model(root: Path, kind: str) -> Path:
    from mapcli.ingest import IngestSettings
    from mapcli.labels import read_labels
    from mapcli.station import fit_demo, train

    model = root / f"model-{kind}"
    fit_demo(model, root / "demo.mcap", settings=IngestSettings(samples=40), jobs=1)
    train(model, read_labels(root / "labels.csv"), kind=kind, jobs=1)
    return model


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("rate")
    write_station_logs(root)
    return {"root": root, "model": build_model(root, "transient"),
            "at_250": click_log(root / "new_250.mcap", slope=0.05, click=2.8, seed=200),
            "at_1000": click_log(root / "new_1000.mcap", slope=0.05, click=2.8, seed=200,
                                 hz=4 * TRAIN_HZ),
            "weak_1000": click_log(root / "weak_1000.mcap", slope=0.05, click=1.0, seed=201,
                                   hz=4 * TRAIN_HZ),
            # no clicks, pressed four times as fast (0.05 N per 1 kHz sample)
            "flat_1000": click_log(root / "flat_1000.mcap", slope=0.2, click=0.0, seed=202,
                                   hz=4 * TRAIN_HZ)}


# --- the rate of a stream -------------------------------------------------------------


def test_the_rate_is_one_over_the_mean_period_without_the_holes() -> None:
    t = np.arange(0, 2_000_000_000, 4_000_000, dtype=np.int64)    # 250 Hz, 2 s
    assert wrench_rate(t) == pytest.approx(250.0, rel=1e-12)
    jittered = t + np.random.default_rng(0).integers(0, 1_500_000, len(t))
    assert wrench_rate(np.sort(jittered)) == pytest.approx(250.0, rel=0.01)
    bursts = np.repeat(t[::4], 4)                                 # stamped 4 at a time
    assert wrench_rate(bursts) == pytest.approx(250.0, rel=0.01)
    holed = np.concatenate([t[:200], t[300:]])                    # a 0.4 s hole
    assert wrench_rate(holed) == pytest.approx(250.0, rel=1e-12)
    assert wrench_rate(t[::2]) == pytest.approx(125.0, rel=1e-12)  # every other dropped
    assert wrench_rate(np.zeros(5, dtype=np.int64)) == 0.0


def test_ingest_records_the_rate_and_old_run_files_are_refused_without_it(
        tmp_path: Path) -> None:
    from mapcli.ingest import ingest

    slow = ingest(click_log(tmp_path / "a.mcap", slope=0.05, click=2.8, seed=1))
    fast = ingest(click_log(tmp_path / "b.mcap", slope=0.05, click=2.8, seed=1, hz=1000))
    assert slow.meta.wrench_rate_hz == pytest.approx(250.0, rel=1e-9)
    assert fast.meta.wrench_rate_hz == pytest.approx(1000.0, rel=1e-9)
    # the same force in time: the steps agree, the rises per sample are a quarter
    assert fast.transients[0, 2] == pytest.approx(slow.transients[0, 2] / 4, rel=1e-6)
    back = load_run(save_run(fast, tmp_path / "b.npz"))
    assert back.meta.wrench_rate_hz == fast.meta.wrench_rate_hz
    old = replace(slow, meta=replace(slow.meta, wrench_rate_hz=None))
    raw = run_to_bytes(old)
    assert b"wrench_rate_hz" not in raw            # as a run file of an older mapcli
    with pytest.raises(RunError, match="old.npz: a run file from an older mapcli: it has no "
                                       "wrench rate; ingest its log again with this mapcli"):
        run_from_bytes(raw, "old.npz")


def test_the_tolerance_is_a_ratio_either_way() -> None:
    assert not rate_differs(250.0, 250.0 * (1 + RATE_TOLERANCE) * 0.999)
    assert rate_differs(250.0, 250.0 * (1 + RATE_TOLERANCE) * 1.001)
    assert rate_differs(1000.0, 250.0) and rate_differs(250.0, 1000.0)
    assert odd_rates([250.0, 250.1, 249.9, 1000.0, 250.0]) == [3]
    assert training_rate([250.0, None]) is None
    got = training_rate([249.0, 250.0, 252.0])
    assert got == TrainingRate(250.0, 249.0, 252.0, 3)
    assert TrainingRate.from_dict(got.to_dict()) == got
    for bad in ({"median_hz": 250.0}, {**got.to_dict(), "min_hz": 300.0}, "junk",
                {**got.to_dict(), "median_hz": float("nan")}):
        with pytest.raises(ValueError):
            TrainingRate.from_dict(bad)


# --- a station: trained at 250 Hz, a run at 1 kHz -------------------------------------


def test_train_stores_the_training_runs_rate(station: dict[str, Path]) -> None:
    from mapcli.station import load_assessor

    assert load_assessor(station["model"]).training_rate == TrainingRate(
        pytest.approx(250.0, rel=1e-9), pytest.approx(250.0, rel=1e-9),
        pytest.approx(250.0, rel=1e-9), 11)


def test_info_shows_the_training_rate_from_the_manifest_and_old_manifests_load(
        station: dict[str, Path], tmp_path: Path) -> None:
    """`mapcli info` reads the manifest only: the classifier entry carries the training
    runs' median rate; a manifest written before it (no key) loads and shows no line."""
    from mapcli.model_store import ClassifierEntry, read_model

    entry = read_model(station["model"]).manifest.classifier
    assert entry is not None and entry.wrench_rate_hz == pytest.approx(250.0, rel=1e-9)
    shown = run_mapcli("info", station["model"])
    assert shown.returncode == 0
    assert "wrench   logged at 250 Hz" in shown.stdout
    older = {k: v for k, v in entry.to_dict().items() if k != "wrench_rate_hz"}
    assert ClassifierEntry.from_dict(older).wrench_rate_hz is None
    assert "wrench_rate_hz" not in ClassifierEntry.from_dict(older).to_dict()


def test_a_run_at_four_times_the_rate_is_failed_for_review(station: dict[str, Path]) -> None:
    from mapcli.station import load_assessor

    assessor = load_assessor(station["model"])
    same = assessor.assess(station["at_250"], jobs=1)
    assert (same.verdict, same.review, same.guard) == ("pass", None, None)
    assert not any("Hz" in w for w in same.warnings)
    fast = assessor.assess(station["at_1000"], jobs=1)
    # the classifier alone would have passed it
    assert fast.p_classifier >= fast.threshold > fast.p_success
    assert (fast.verdict, fast.guard) == ("fail", "rate")
    assert fast.review == (
        "wrench logged at 1000 Hz but the model was trained on runs logged at 250 Hz: the "
        "click features depend on the rate, so the run is failed for review, not passed; "
        "log at 250 Hz or retrain at this rate")
    assert fast.review in fast.warnings
    assert not any(isinstance(r, TransientReason) for r in fast.reasons)
    from mapcli.assess_table import why_text

    assert why_text(fast) == "logged at another wrench rate than the training runs"


def test_json_says_why_and_the_exit_code_is_a_fail(station: dict[str, Path]) -> None:
    result = run_mapcli("assess", "-m", station["model"], "--json", "-j", "1",
                        station["at_250"], station["at_1000"])
    assert result.returncode == 1, result.stderr
    same, fast = (json.loads(line) for line in result.stdout.splitlines())
    assert (same["verdict"], same["review"]) == ("pass", None)
    assert fast["verdict"] == "fail"
    assert fast["p_classifier"] >= fast["threshold"] > fast["p_success"]
    assert fast["review"].startswith("wrench logged at 1000 Hz but the model was trained "
                                     "on runs logged at 250 Hz")
    assert fast["review"] in fast["warnings"]
    assert "wrench logged at 1000 Hz" in result.stderr
    assert len([line for line in result.stderr.splitlines() if "Hz" in line]) == 1


def test_a_failed_part_at_another_rate_would_pass_without_the_check(
        station: dict[str, Path]) -> None:
    """Weak clicks fail at 250 Hz; the same run at 1 kHz looks like no training run of
    either class to Naive Bayes, which then passes it with certainty: the rate guard
    fails it for review instead."""
    from mapcli.station import load_assessor

    assessor = load_assessor(station["model"])
    slow = assessor.assess(station["root"] / "weak_0.mcap", jobs=1)
    assert slow.verdict == "fail"
    fast = assessor.assess(station["weak_1000"], jobs=1)
    assert fast.p_classifier >= fast.threshold > fast.p_success
    assert (fast.verdict, fast.guard) == ("fail", "rate")


def test_a_failed_run_at_another_rate_says_its_fail_is_not_to_be_trusted(
        station: dict[str, Path]) -> None:
    from mapcli.station import load_assessor

    assessor = load_assessor(station["model"])
    result = assessor.assess(station["flat_1000"], jobs=1)
    assert result.p_success < result.threshold
    assert (result.verdict, result.review, result.guard) == ("fail", None, None)
    (line,) = [w for w in result.warnings if "Hz" in w]
    assert line == ("wrench logged at 1000 Hz but the model was trained on runs logged at "
                    "250 Hz: the click features depend on the rate, so its FAIL is not to be "
                    "trusted either; log at 250 Hz or retrain at this rate")


def test_an_old_model_without_the_rate_is_refused_with_retrain(
        station: dict[str, Path], tmp_path: Path) -> None:
    from helpers.models import StoredClassifier

    from mapcli.station import load_assessor

    copy = StoredClassifier(station["model"], tmp_path / "old-model")
    old, payload = copy.path, copy.payload
    copy.without("wrench_rate")
    with pytest.raises(ModelError, match="trained by an older mapcli: it holds no record of the "
                                         "training runs' wrench rate.*retrain"):
        load_assessor(old)
    result = run_mapcli("assess", "-m", old, station["at_1000"])   # through the CLI: exit 2
    assert result.returncode == 2 and "retrain: run `mapcli train` again" in result.stderr
    damaged = {**payload, "wrench_rate": {"median_hz": -1.0, "min_hz": 1.0, "max_hz": 1.0,
                                          "n_runs": 3}}
    copy.store(damaged)
    with pytest.raises(ModelError, match="wrench rate .* damaged"):
        load_assessor(old)


def test_an_old_run_file_without_the_rate_is_refused_by_assess(
        station: dict[str, Path], tmp_path: Path) -> None:
    from mapcli.ingest import ingest
    from mapcli.station import load_assessor

    assessor = load_assessor(station["model"])
    run = ingest(station["at_1000"], assessor.demo.settings)
    old = save_run(replace(run, meta=replace(run.meta, wrench_rate_hz=None)),
                   tmp_path / "old.npz")
    result = run_mapcli("assess", "-m", station["model"], "--json", old)
    assert result.returncode == 2
    assert "old.npz: a run file from an older mapcli: it has no wrench rate" in result.stderr


def test_another_kind_only_warns_and_leaves_out_the_rises_and_drops_reasons(
        station: dict[str, Path]) -> None:
    from mapcli.station import load_assessor

    assessor = load_assessor(build_model(station["root"], "residual"))
    assert assessor.feature_kind == "residual" and assessor.transient_range is not None
    weak_slow = assessor.assess(station["root"] / "weak_0.mcap", jobs=1)
    assert any(isinstance(r, TransientReason) for r in weak_slow.reasons)  # at 250 Hz: some
    fast = assessor.assess(station["weak_1000"], jobs=1)
    assert fast.review is None and fast.guard is None
    assert all(isinstance(r, SpanReason) for r in fast.reasons)
    (line,) = [w for w in fast.warnings if "Hz" in w]
    assert line == ("wrench logged at 1000 Hz but the model was trained on runs logged at "
                    "250 Hz: its rises and drops depend on the rate, so they are not compared "
                    "with the good runs'; log at 250 Hz or retrain at this rate")
    slow = assessor.assess(station["at_250"], jobs=1)
    assert fast.verdict == ("pass" if fast.p_success >= fast.threshold else "fail")
    assert not any("Hz" in w for w in slow.warnings)


def test_train_refuses_runs_logged_at_different_rates_and_names_them(tmp_path: Path) -> None:
    from mapcli.ingest import IngestSettings
    from mapcli.labels import read_labels
    from mapcli.model_store import read_model
    from mapcli.station import fit_demo, train

    labels = write_station_logs(tmp_path / "mixed", odd={2: 1000, 5: 1000})
    model = tmp_path / "model"
    fit_demo(model, tmp_path / "mixed" / "demo.mcap", settings=IngestSettings(samples=40),
             jobs=1)
    before = read_model(model).manifest
    with pytest.raises(LabelsError) as caught:
        train(model, read_labels(labels), kind="transient", jobs=1)
    text = str(caught.value)
    assert "2 of 11 training runs were logged at another wrench rate than the others' 250 Hz" \
        in text
    assert "good_2.mcap (1000 Hz)" in text and "good_5.mcap (1000 Hz)" in text
    assert "good_1.mcap" not in text
    assert read_model(model).manifest == before and before.classifier is None
    result = run_mapcli("train", str(labels), "-m", model, "-j", "1")
    assert result.returncode == 2
    assert "good_2.mcap (1000 Hz)" in result.stderr


def test_the_evaluation_row_applies_the_rate_guard_as_assess_does(
        station: dict[str, Path], tmp_path: Path) -> None:
    """evaluate's mapcli row (train's defaults, then assess's guards) fails the run
    logged at 4x the rate, as assess with a default-trained model does."""
    from mapcli.evaluation import featurize, load_dataset
    from mapcli.ingest import IngestSettings
    from mapcli.labels import read_labels
    from mapcli.station import fit_demo, load_assessor, train
    from mapcli.verdict import station_predict, station_rows

    settings = IngestSettings(samples=40)
    trained = featurize(load_dataset(station["root"]), settings=settings, jobs=1,
                        cache=tmp_path / "cache")
    assert np.allclose(trained.rates, TRAIN_HZ, rtol=1e-6)
    held = tmp_path / "held"
    held.mkdir()
    shutil.copy(station["root"] / "demo.mcap", held / "demo.mcap")
    logs = {"same.mcap": station["at_250"], "fast.mcap": station["at_1000"]}
    for name, log in logs.items():
        shutil.copy(log, held / name)
    (held / "labels.csv").write_text("log,label\nsame.mcap,success\nfast.mcap,success\n")
    tested = featurize(load_dataset(held), settings=settings, jobs=1, cache=tmp_path / "cache")
    assert np.allclose(tested.rates, [TRAIN_HZ, 4 * TRAIN_HZ], rtol=1e-6)
    p = station_predict(station_rows(trained.features, trained.demo_transients, trained.rates),
                        trained.labels,
                        station_rows(tested.features, tested.demo_transients, tested.rates))
    model = tmp_path / "model"
    fit_demo(model, station["root"] / "demo.mcap", settings=settings, jobs=1)
    train(model, read_labels(station["root"] / "labels.csv"), jobs=1)   # the defaults
    assessor = load_assessor(model)
    verdicts = [assessor.assess(log, jobs=1) for log in logs.values()]
    assert [("pass" if v >= 0.5 else "fail") for v in p] == [v.verdict for v in verdicts]
    assert [v.verdict for v in verdicts] == ["pass", "fail"]
    assert verdicts[1].guard == "rate"
    # without the rates (unknown, as from an older mapcli) only the rate check sees it:
    # the click guard judges the push axis's drops, steps as large per sample at any
    # rate, so it passes both (its press, a quarter as steep per sample, is not guarded)
    from mapcli.verdict import weak_clicks

    blind_train = station_rows(trained.features, trained.demo_transients)
    blind_test = station_rows(tested.features, tested.demo_transients)
    assert list(weak_clicks(blind_train, trained.labels, blind_test)) == [False, False]


def test_the_report_picture_of_a_run_at_another_rate_leads_with_the_rate(
        station: dict[str, Path]) -> None:
    pytest.importorskip("matplotlib")
    from helpers.pictures import frame_colour, modelled, sentences

    from mapcli.pictures import assessment_figure, assessment_view
    from mapcli.station import load_assessor

    assessor = load_assessor(station["model"])
    fast = assessor.assess(station["at_1000"], jobs=1)
    figure = assessment_figure(assessment_view(assessor, fast, threshold=fast.threshold))
    said = sentences(figure)
    assert "FAIL, for review: the classifier alone would pass it" in said[0]
    assert said[1].startswith(f"why: {fast.review}")   # the rate check decided: it leads
    assert all(frame_colour(figure, axis) is None for axis in modelled(figure))
    assert sum(s.startswith("warning: wrench logged at") for s in said) == 0  # said once
