"""The click guard: a run whose click is far weaker than every good run's is never
passed, whatever Naive Bayes says; the good runs' range is kept relative to the demo's
clicks, so it moves with another demo of the same task.

The station is the click station of ``test_wrench_rate`` (real ROS 2 writer): eight
good runs with clicks of 2.2-3.4 N, three weak failures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import run_mapcli
from test_wrench_rate import build_model, click_log, write_station_logs

from mapcli.errors import ModelError
from mapcli.evaluation import featurize, load_dataset
from mapcli.ingest import IngestSettings
from mapcli.reasons import (
    CLICK_GUARD_MARGIN,
    CLICK_GUARD_MIN_GOOD,
    TransientRange,
    TransientReason,
    click_guard_summary,
    click_limit,
    transient_range,
    weak_click,
)
from mapcli.verdict import station_predict, station_rows, weak_clicks


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("clicks")
    write_station_logs(root)
    return {"root": root, "model": build_model(root, "transient"),
            "good": click_log(root / "new_good.mcap", slope=0.05, click=2.8, seed=300),
            "faint": click_log(root / "new_faint.mcap", slope=0.05, click=0.3, seed=301),
            # the demo of another station pressing twice as hard, clicks twice as big
            "strong_demo": click_log(root / "strong_demo.mcap", slope=0.10, click=5.6,
                                     seed=302)}


# --- the rule -------------------------------------------------------------------------


def _range(lo: float, hi: float, n: int = CLICK_GUARD_MIN_GOOD) -> TransientRange:
    values = np.linspace(lo, hi, n)[:, None, None] * np.ones((n, 2, 1))
    return transient_range(values, ("fz",))


def test_only_a_snap_weaker_than_the_margin_allows_is_guarded() -> None:
    good = _range(1.0, 2.0)
    edge = 1.0 / 2.0 ** CLICK_GUARD_MARGIN       # lo * (lo / hi) ** margin
    assert weak_click(good, np.array([[1.5], [edge * 1.01]]), 0) is None
    found = weak_click(good, np.array([[1.5], [edge * 0.99]]), 0)
    assert isinstance(found, TransientReason)
    assert (found.axis, found.change, found.direction) == ("fz", "drop", "below")
    assert weak_click(good, np.array([[1e-3], [1.5]]), 0) is None   # a weak rise: not guarded
    assert weak_click(good, np.array([[1.5], [100.0]]), 0) is None  # sharper: not guarded
    few = _range(1.0, 2.0, CLICK_GUARD_MIN_GOOD - 1)
    assert weak_click(few, np.array([[1e-3], [1e-3]]), 0) is None  # too few good runs
    tight = _range(1.0, 1.0)                                        # a range of equal runs
    assert weak_click(tight, np.array([[1.0], [1 / 1.09]]), 0) is None
    assert weak_click(tight, np.array([[1.0], [1 / 1.11]]), 0) is not None


def test_only_the_push_axis_drop_is_guarded_and_info_shows_its_line() -> None:
    rng = np.random.default_rng(3)
    values = rng.uniform(0.5, 3.0, (9, 2, 3))
    good = transient_range(values, ("fx", "fz", "tz"))
    for push in range(3):
        limit = click_limit(good, push)
        assert limit is not None
        for c in range(2):
            for k in range(3):
                run = values.max(axis=0).copy()                 # sharp everywhere
                run[c, k] = limit * 1.001
                assert weak_click(good, run, push) is None
                run[c, k] = limit * 0.999 if (c, k) == (1, push) else 1e-6
                found = weak_click(good, run, push)
                if (c, k) == (1, push):
                    assert found is not None and (found.change, found.axis) == (
                        "drop", good.axes[push])
                else:                                  # any other rise or drop: not guarded
                    assert found is None
    summary = click_guard_summary(good, "default", 1)
    assert summary is not None and summary["n_success"] == 9 and summary["axis"] == "fz"
    assert summary["drop_below"] == click_limit(good, 1)
    assert summary["drop_lo"] == values.min(axis=0)[1, 1]
    assert summary["drop_hi"] == values.max(axis=0)[1, 1]
    json.dumps(summary)                                          # plain JSON, for the manifest
    assert click_limit(_range(1.0, 2.0, CLICK_GUARD_MIN_GOOD - 1), 0) is None     # no guard
    assert click_guard_summary(_range(1.0, 2.0, CLICK_GUARD_MIN_GOOD - 1), "d", 0) is None


def test_a_relative_range_is_scaled_by_the_demo_and_round_trips() -> None:
    rel = transient_range(np.array([[[0.5], [1.0]], [[1.0], [2.0]]]), ("fz",), relative=True)
    newtons = rel.in_units_of(np.array([[4.0], [3.0]]))
    assert not newtons.relative
    assert np.array_equal(newtons.lo, [[2.0], [3.0]]) and np.array_equal(newtons.hi,
                                                                          [[4.0], [6.0]])
    assert newtons.in_units_of(np.array([[9.0], [9.0]])) is newtons  # already newtons
    back = TransientRange.from_dict(rel.to_dict())
    assert back.relative and np.array_equal(back.hi, rel.hi)
    older = {k: v for k, v in rel.to_dict().items() if k != "relative"}
    assert not TransientRange.from_dict(older).relative   # a model from before: newtons
    with pytest.raises(ModelError):
        TransientRange.from_dict({**rel.to_dict(), "lo": np.array([[-1.0], [1.0]])})


# --- assess ---------------------------------------------------------------------------


def test_a_faint_click_is_failed_for_review_even_when_the_classifier_passes_it(
        station: dict[str, Path]) -> None:
    from mapcli.assess_table import why_text
    from mapcli.station import load_assessor

    assessor = load_assessor(station["model"])
    assert assessor.transient_range is not None and not assessor.transient_range.relative
    good = assessor.assess(station["good"], threshold=0.0, jobs=1)
    assert (good.verdict, good.guard, good.review) == ("pass", None, None)
    faint = assessor.assess(station["faint"], threshold=0.0, jobs=1)   # p >= 0: a pass by p
    assert (faint.verdict, faint.guard) == ("fail", "clicks")
    assert faint.review is not None and faint.review in faint.warnings
    assert faint.review.startswith("Fz ") and "weaker than good runs" in faint.review
    assert "failed for review, not passed" in faint.review
    # the guard's reason leads the cell
    assert why_text(faint).startswith("Fz dropped more gently than any good run")


def test_json_and_exit_code_of_a_guarded_run(station: dict[str, Path]) -> None:
    result = run_mapcli("assess", "-m", station["model"], "--json", "-j", "1",
                        "--threshold", "0", station["good"], station["faint"])
    assert result.returncode == 1, result.stderr
    good, faint = (json.loads(line) for line in result.stdout.splitlines())
    assert (good["verdict"], faint["verdict"]) == ("pass", "fail")
    assert faint["review"] and "weaker than good runs" in faint["review"]
    assert faint["reasons"][0]["kind"] == "transient"
    assert faint["reasons"][0]["direction"] == "below"


def test_against_a_demo_with_twice_the_clicks_the_good_range_doubles(
        station: dict[str, Path], tmp_path: Path) -> None:
    """train kept the successes' clicks relative to their demo's (2.8 N clicks); against
    a demo of twice the force, the same good runs' range reads twice as large, so its
    own good run (twice the force too) is not guarded and the old good run is."""
    from mapcli.station import fit_demo, load_assessor

    model = tmp_path / "model"
    shutil.copytree(station["model"], model)
    fit_demo(model, station["strong_demo"], name="strong",
             settings=IngestSettings(samples=40), jobs=1)
    own = load_assessor(model)
    strong = load_assessor(model, demo="strong")
    assert own.transient_range is not None and strong.transient_range is not None
    fz = 2
    ratio = (np.asarray(strong.demo.run.transients)[:, fz]
             / np.asarray(own.demo.run.transients)[:, fz])
    assert np.all(ratio > 1.5)                           # the strong demo's clicks are bigger
    assert np.allclose(strong.transient_range.lo[:, 0] / own.transient_range.lo[:, 0],
                       ratio, rtol=1e-12)
    assert strong.weak_click(strong.demo.run) is None   # the strong demo's own clicks
    run = click_log(tmp_path / "strong_good.mcap", slope=0.10, click=5.2, seed=303)
    from mapcli.ingest import prepare_run

    assert strong.weak_click(prepare_run(run, strong.demo)) is None
    assert own.weak_click(prepare_run(station["faint"], own.demo)) is not None
    # the classifier was trained against the default demo only: say so on every run
    warned = strong.assess(run, jobs=1).warnings
    assert any("trained against demo default, not 'strong'" in w
               and "label runs of 'strong' and train on them" in w for w in warned)
    assert not any("trained against demo" in w for w in own.assess(run, jobs=1).warnings)


def test_trained_on_runs_of_both_demos_the_other_demo_is_no_longer_other(
        station: dict[str, Path], tmp_path: Path) -> None:
    """The advice of the other-demo warning, followed: runs of the second demo labelled
    in the labels' demo column and trained on with the first demo's; then assess against
    the second demo does not warn, and train's line names both demos."""
    from mapcli.labels import read_labels
    from mapcli.station import fit_demo, load_assessor, train
    from mapcli.tables import train_line

    model = tmp_path / "model"
    shutil.copytree(station["model"], model)
    fit_demo(model, station["strong_demo"], name="strong",
             settings=IngestSettings(samples=40), jobs=1)
    rows = [f"{station['root']}/{line},default" for line in
            (station["root"] / "labels.csv").read_text().splitlines()[1:]]
    for i, click in enumerate((5.0, 5.4, 5.8, 6.2)):         # the strong station's runs
        click_log(tmp_path / f"strong_good_{i}.mcap", slope=0.10, click=click, seed=310 + i)
        rows.append(f"{tmp_path}/strong_good_{i}.mcap,success,strong")
    for i, click in enumerate((0.6, 1.2)):
        click_log(tmp_path / f"strong_weak_{i}.mcap", slope=0.10, click=click, seed=320 + i)
        rows.append(f"{tmp_path}/strong_weak_{i}.mcap,failure,strong")
    labels = tmp_path / "labels.csv"
    labels.write_text("log,label,demo\n" + "\n".join(rows) + "\n")
    summary = train(model, read_labels(labels), kind="transient", jobs=1)
    assert summary.demos == ("default", "strong")
    assert "against demos default, strong, features transient" in train_line(summary)
    run = click_log(tmp_path / "strong_new.mcap", slope=0.10, click=5.2, seed=330)
    warned = load_assessor(model, demo="strong").assess(run, jobs=1).warnings
    assert not any("trained against demo" in w for w in warned)


# --- evaluate's mapcli row ------------------------------------------------------------


def test_the_mapcli_row_guards_what_assess_guards(station: dict[str, Path],
                                                  tmp_path: Path) -> None:
    """The rows evaluate trains and tests on carry the demo's clicks; the click guard
    there (validation.weak_clicks) fails exactly the runs assess's guard fails."""
    from mapcli.ingest import prepare_run
    from mapcli.station import load_assessor

    settings = IngestSettings(samples=40)
    trained = featurize(load_dataset(station["root"]), settings=settings, jobs=1,
                        cache=tmp_path / "cache")
    held = tmp_path / "held"
    held.mkdir()
    shutil.copy(station["root"] / "demo.mcap", held / "demo.mcap")
    logs = {"good": station["good"], "faint": station["faint"]}
    for name, log in logs.items():
        shutil.copy(log, held / f"{name}.mcap")
    (held / "labels.csv").write_text("log,label\ngood.mcap,success\nfaint.mcap,failure\n")
    tested = featurize(load_dataset(held), settings=settings, jobs=1, cache=tmp_path / "cache")
    train_x = station_rows(trained.features, trained.demo_transients)
    test_x = station_rows(tested.features, tested.demo_transients)
    guarded = weak_clicks(train_x, trained.labels, test_x)
    assessor = load_assessor(station["model"])
    assert list(guarded) == [assessor.weak_click(prepare_run(log, assessor.demo)) is not None
                             for log in logs.values()] == [False, True]
    p = station_predict(train_x, trained.labels, test_x)
    assert p[1] < 0.5                                   # a fail in the row, as in assess


def test_the_report_picture_says_the_guard_decided(station: dict[str, Path]) -> None:
    from helpers.pictures import sentences
    from matplotlib.text import Text

    from mapcli.pictures import assessment_figure, assessment_view
    from mapcli.station import load_assessor

    assessor = load_assessor(station["model"])
    faint = assessor.assess(station["faint"], threshold=0.0, jobs=1)
    said = sentences(assessment_figure(assessment_view(assessor, faint, threshold=0.0)))
    assert "FAIL, for review: the classifier alone would pass it" in said[0]
    assert said[1].startswith("why: Fz drops weaker than good runs")  # the guard's reason
    assert said[-1].startswith("failed for review, not passed; if this is a good part")
    good = assessor.assess(station["good"], threshold=0.0, jobs=1)
    words = " ".join(t.get_text() for t in assessment_figure(
        assessment_view(assessor, good, threshold=0.0)).findobj(Text))
    assert "for review" not in words and ": PASS (threshold 0)" in words


def test_a_demo_file_without_clicks_is_refused_at_the_one_door(station: dict[str, Path],
                                                               tmp_path: Path) -> None:
    """A demo run file from before the transients (none stored) is refused where run files
    are read, with what to do, and fit-demo writes nothing."""
    from dataclasses import replace

    from mapcli.errors import RunError
    from mapcli.ingest import ingest
    from mapcli.run_files import save_run
    from mapcli.station import fit_demo

    settings = IngestSettings(samples=40)
    demo = ingest(station["root"] / "demo.mcap", settings)
    old_demo = save_run(replace(demo, transients=None), tmp_path / "demo.npz")
    model = tmp_path / "model"
    with pytest.raises(RunError, match="a run file from an older mapcli: it has no "
                                       "wrench rises and drops.*ingest its log again"):
        fit_demo(model, old_demo, settings=settings, jobs=1)
    assert not model.exists()


def test_info_shows_the_click_guard_assess_applies(station: dict[str, Path]) -> None:
    from mapcli.model_store import read_model

    guard = read_model(station["model"]).manifest.classifier.click_guard
    assert guard is not None and guard["demo"] == "default" and guard["n_success"] == 8
    done = run_mapcli("assess", "-m", station["model"], "--json", "--threshold", "0",
                      station["faint"])                      # the guard alone decides
    assert done.returncode == 1, done.stderr
    result = json.loads(done.stdout.splitlines()[0])
    assert result["verdict"] == "fail" and "failed for review" in result["review"]
    quoted = next(r for r in result["reasons"] if r["kind"] == "transient"
                  and r["direction"] == "below" and r["axis"] == "fz"
                  and r["change"] == "drop")
    assert guard["axis"] == "fz"                              # the push axis of the station
    # the good runs' range info shows is the one assess quotes, and the faint snap is
    # below info's line
    assert guard["drop_lo"] == pytest.approx(quoted["good_min"], rel=1e-3)
    assert guard["drop_hi"] == pytest.approx(quoted["good_max"], rel=1e-3)
    assert quoted["value"] < guard["drop_below"] < guard["drop_lo"]
    shown = run_mapcli("info", station["model"])
    assert shown.returncode == 0, shown.stderr
    assert (f"clicks   a drop on Fz (the push) below {guard['drop_below']:.3g} N: failed for review"
            in shown.stdout)
    assert f"good runs {guard['drop_lo']:.3g}-{guard['drop_hi']:.3g} N (8 successes" in shown.stdout
    at = next(i for i, line in enumerate(shown.stdout.splitlines()) if "clicks   " in line)
    assert all(len(line) <= 80 for line in shown.stdout.splitlines()[at:at + 2])


def test_a_damaged_click_guard_in_the_manifest_is_a_clear_error(
        station: dict[str, Path], tmp_path: Path) -> None:
    model = tmp_path / "model"
    shutil.copytree(station["model"], model)
    manifest = json.loads((model / "manifest.json").read_text())
    manifest["classifier"]["click_guard"]["drop_below"] = "x"
    (model / "manifest.json").write_text(json.dumps(manifest))
    shown = run_mapcli("info", model)
    assert shown.returncode == 2 and "Traceback" not in shown.stderr
    (line,) = shown.stderr.strip().splitlines()
    assert "manifest.json has a malformed entry (click_guard drop_below is malformed)" in line
    del manifest["classifier"]["click_guard"]                  # a model from before: none
    (model / "manifest.json").write_text(json.dumps(manifest))
    shown = run_mapcli("info", model)
    assert shown.returncode == 0 and "clicks   " not in shown.stdout
    manifest["classifier"]["click_guard"] = {                  # from before the push axis
        "demo": "default", "n_success": 8, "axes": ["fz"], "drop_below": [0.1]}
    (model / "manifest.json").write_text(json.dumps(manifest))
    shown = run_mapcli("info", model)
    assert shown.returncode == 0 and "clicks   " not in shown.stdout


def test_a_model_without_the_transfer_is_refused_with_retrain(station: dict[str, Path],
                                                              tmp_path: Path) -> None:
    """The push axis the guard judges is the transfer's: a classifier file from before it
    is refused at the one door, with "retrain", not assessed without the guard."""
    from helpers.models import StoredClassifier

    from mapcli.station import load_assessor

    old = StoredClassifier(station["model"], tmp_path / "old-model")
    trained = load_assessor(old.path)
    assert trained.demo.axes[trained.push] == "fz"           # the station's press
    old.without("transfer")
    with pytest.raises(ModelError, match="trained by an older mapcli: it holds no transfer "
                                         "classifier .*click guard.*retrain"):
        load_assessor(old.path)
    result = run_mapcli("assess", "-m", old.path, station["good"])
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "retrain: run `mapcli train` again" in result.stderr
