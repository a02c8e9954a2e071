"""train's choices: the feature kind and the escape-rate pass line."""

from __future__ import annotations

import numpy as np
import pytest

from mapcli.decision import AUTO_MARGIN, choose_kind, escape_threshold, fit_station_classifier
from mapcli.labels import FAILURE, SUCCESS


def _escape(p: np.ndarray, labels: list[str], line: float) -> float:
    fail = np.array([label == FAILURE for label in labels])
    return float(np.mean(p[fail] >= line))


@pytest.mark.parametrize("max_escape", [0.0, 0.1, 0.25, 0.5])
def test_escape_threshold_is_the_lowest_line_meeting_the_rate(max_escape: float) -> None:
    rng = np.random.default_rng(1)
    labels = [SUCCESS] * 30 + [FAILURE] * 20
    p = np.r_[rng.uniform(0.3, 1.0, 30), rng.uniform(0.0, 0.8, 20)]
    line = escape_threshold(p, labels, max_escape)
    assert _escape(p, labels, line) <= max_escape + 1e-12
    # Any lower line that changes a verdict lets one failure too many through, or only
    # adds successes (so the line could not be lower without breaking the rate).
    lower = p[p < line]
    if len(lower):
        assert _escape(p, labels, float(lower.max())) > max_escape


def test_escape_threshold_without_failures_is_the_default() -> None:
    assert escape_threshold(np.array([0.2, 0.9]), [SUCCESS, SUCCESS], 0.05) == 0.5


def test_choose_kind_takes_the_most_correct_and_breaks_ties_by_order() -> None:
    labels = [SUCCESS, SUCCESS, FAILURE, FAILURE]
    held_out = {"a": np.array([0.9, 0.2, 0.1, 0.1]),   # 3 correct
                "b": np.array([0.9, 0.9, 0.1, 0.1]),   # 4 correct
                "c": np.array([0.9, 0.9, 0.2, 0.3])}   # 4 correct, later
    choice = choose_kind(held_out, labels)
    assert choice.kind == "b"
    assert choice.accuracy == 1.0
    assert choice.candidates == {"a": 0.75, "b": 1.0, "c": 1.0}
    assert 0.0 < choice.accuracy_low < 1.0 == choice.accuracy_high


def test_the_preferred_kind_is_kept_unless_another_wins_by_the_margin() -> None:
    labels = [SUCCESS] * 5 + [FAILURE] * 5
    truth = np.array([1.0] * 5 + [0.0] * 5)
    wrong_on = {k: truth.copy() for k in ("pref", "other")}
    wrong_on["pref"][:3] = 0.0          # pref: 7 right
    wrong_on["other"][:1] = 0.0         # other: 9 right, 2 more
    assert choose_kind(wrong_on, labels, preferred="pref", margin=3).kind == "pref"
    assert choose_kind(wrong_on, labels, preferred="pref", margin=2).kind == "other"
    kept = choose_kind(wrong_on, labels, preferred="pref", margin=3)
    assert kept.accuracy == 0.7 and kept.candidates["other"] == 0.9


def test_station_classifier_chooses_measures_and_sets_the_line() -> None:
    rng = np.random.default_rng(3)
    labels = [SUCCESS] * 12 + [FAILURE] * 12
    y = np.array([1.0] * 12 + [0.0] * 12)
    useless = rng.normal(size=(24, 3))                       # no signal
    telling = rng.normal(size=(24, 3)) + 4.0 * y[:, None]    # separates the classes
    chosen = fit_station_classifier({"useless": useless, "telling": telling}, labels)
    assert chosen.kind == "telling"                          # wins by far more than the margin
    assert chosen.choice.candidates["telling"] >= chosen.choice.candidates["useless"] + (
        AUTO_MARGIN / 24)
    assert chosen.threshold == 0.5 and chosen.max_escape is None
    assert chosen.held_out_p.shape == (24,)
    forced = fit_station_classifier({"useless": useless}, labels)
    assert forced.kind == "useless"
    strict = fit_station_classifier({"telling": telling + rng.normal(scale=3.0, size=(24, 3))},
                                    labels, max_escape=0.0)
    failures = strict.held_out_p[12:]
    assert np.all(failures < strict.threshold)               # no held-out failure passes


# --- through the real CLI ------------------------------------------------------------------


@pytest.fixture(scope="module")
def toy_model(tmp_path_factory: pytest.TempPathFactory):
    from helpers.cli import run_mapcli
    from helpers.toy import write_dataset

    root = write_dataset(tmp_path_factory.mktemp("decision") / "dataset",
                         n_success=6, n_failure=6, seed=5)
    model = root.parent / "model"
    done = run_mapcli("fit-demo", root / "demo.mcap", "-m", model, "-q")
    assert done.returncode == 0, done.stderr
    return root, model


def _assess(model, log, *extra):
    import json

    from helpers.cli import run_mapcli

    done = run_mapcli("assess", "-m", model, "--json", log, *extra)
    assert done.returncode in (0, 1), done.stderr
    return json.loads(done.stdout.splitlines()[0])


def test_max_escape_line_is_stored_and_used_unless_overridden(toy_model, tmp_path):
    import shutil

    from helpers.cli import run_mapcli

    from mapcli.model_store import read_model

    root, base = toy_model
    model = tmp_path / "model"
    shutil.copytree(base, model)
    done = run_mapcli("train", root / "labels.csv", "-m", model, "--max-escape", "0", "-q")
    assert done.returncode == 0, done.stderr
    entry = read_model(model).classifier
    assert entry is not None and entry.max_escape == 0.0
    line = entry.threshold
    log = root / "rep_01.mcap"
    by_model = _assess(model, log)
    assert by_model["threshold"] == pytest.approx(line)
    assert by_model["threshold_from"] == "model"
    assert by_model["verdict"] == ("pass" if by_model["p_success"] >= line else "fail")
    forced = _assess(model, log, "--threshold", "0")
    assert (forced["threshold"], forced["threshold_from"], forced["verdict"]) == (
        0.0, "--threshold", "pass")
    info = run_mapcli("info", model)
    assert f"pass line p(success) >= {line:.3g}" in info.stdout
    assert "held-out escape rate <= 0.0%" in info.stdout


def test_max_escape_out_of_range_is_an_option_error(toy_model, tmp_path):
    from helpers.cli import run_mapcli

    root, model = toy_model
    done = run_mapcli("train", root / "labels.csv", "-m", model, "--max-escape", "1.5")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "--max-escape" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.fixture(scope="module")
def trained(toy_model, tmp_path_factory: pytest.TempPathFactory):
    """``train`` with the defaults on the demo-only model, once: its stdout and the
    trained model (copy before changing it)."""
    import shutil

    from helpers.cli import run_mapcli

    root, base = toy_model
    model = tmp_path_factory.mktemp("trained") / "model"
    shutil.copytree(base, model)
    done = run_mapcli("train", root / "labels.csv", "-m", model)
    assert done.returncode == 0, done.stderr
    return model, done


def test_train_reports_its_choice_and_info_shows_it(toy_model, trained, tmp_path):
    import shutil

    from helpers.cli import run_mapcli

    root, _ = toy_model
    model = tmp_path / "model"
    shutil.copytree(trained[0], model)
    done = trained[1]
    assert "features chosen by 5-fold CV accuracy" in done.stdout
    for kind in ("residual", "bhattacharyya", "predictive"):
        assert kind in done.stdout
    forced = run_mapcli("train", root / "labels.csv", "-m", model, "--features", "paper")
    assert forced.returncode == 0, forced.stderr
    assert "features paper" in forced.stdout
    assert "(paper " in forced.stdout   # the only candidate
    assert _assess(model, root / "rep_02.mcap")["feature_kind"] == "paper"
    shown = run_mapcli("info", model)
    assert "variances maximum likelihood (the seed's)" in shown.stdout   # paper: the seed's


def test_train_records_its_variance_prior_and_info_shows_it(trained):
    from helpers.cli import run_mapcli

    from mapcli.classifier import VARIANCE_PRIOR_RUNS, NaiveBayes
    from mapcli.model_store import ClassifierEntry, read_model
    from mapcli.safe_joblib import load

    model, _ = trained
    entry = read_model(model).manifest.classifier
    assert entry is not None and entry.variance_prior_runs == VARIANCE_PRIOR_RUNS
    older = {k: v for k, v in entry.to_dict().items() if k != "variance_prior_runs"}
    assert ClassifierEntry.from_dict(older).variance_prior_runs is None
    stored = load((model / entry.file).read_bytes())
    assert NaiveBayes.from_dict(stored["naive_bayes"]).prior_runs == VARIANCE_PRIOR_RUNS
    shown = run_mapcli("info", model)
    assert f"with a prior of {VARIANCE_PRIOR_RUNS:g} pseudo-run" in shown.stdout



def test_info_says_a_classifier_of_an_older_mapcli_has_the_seeds_variances(trained, tmp_path):
    import json
    import shutil

    from helpers.cli import run_mapcli

    model = tmp_path / "model"
    shutil.copytree(trained[0], model)
    manifest = json.loads((model / "manifest.json").read_text())
    del manifest["classifier"]["variance_prior_runs"]          # as an older mapcli wrote it
    (model / "manifest.json").write_text(json.dumps(manifest))
    shown = run_mapcli("info", model)
    assert shown.returncode == 0, shown.stderr
    assert "variances maximum likelihood (the seed's; trained by an older mapcli" in shown.stdout


def test_a_log_of_another_task_never_gets_a_pass(trained):
    from pathlib import Path

    model = trained[0]  # the defaults, as trained without -q; read only
    foreign = Path(__file__).resolve().parents[1] / "sample_logs/screwing/dataset1"
    for log in ("rep_01.mcap", "rep_03.mcap"):
        record = _assess(model, foreign / log)
        assert record["verdict"] == "fail"
        assert record["p_success"] < record["threshold"]       # p says what the verdict says
        kinds = [reason["kind"] for reason in record["reasons"]]
        assert "conformity" in kinds                           # unlike the good runs
        first = record["reasons"][0]                           # and the decisive check, first:
        assert first["kind"] in ("conformity", "transient")    # unlike them, or a weak click
        if first["kind"] == "conformity":
            assert first["text"].startswith("unlike the good runs: ")
        else:
            assert first["direction"] == "below" and kinds[1] == "conformity"
        if record["review"] is not None:                       # the classifier alone passed it
            assert record["review"].startswith(first["text"].split(":")[0])
            assert record["review"] in record["warnings"]


@pytest.mark.parametrize("dof", [1, 2, 3, 9, 39, 99, 999, 99_999])
def test_the_t_quantile_written_out_equals_scipys(dof: int) -> None:
    """decision's own Student-t tail and quantile (so assess needs no scipy.special) agree
    with scipy's to 1e-9 relative (lgamma of dof/2 limits the digits at large dof)."""
    from scipy.special import stdtr, stdtrit

    from mapcli.numbers import t_quantile_two_sided, t_tail_two_sided

    tail = 1.97e-9  # a far tail, where 1 - p would lose every digit

    for t in (0.05, 0.7, 2.0, 6.0, 40.0, 1e3):
        assert t_tail_two_sided(t, dof) == pytest.approx(2.0 * stdtr(dof, -t), rel=1e-9)
    # scipy's quantile of the lower tail (its upper-tail form loses digits in 1 - p)
    assert t_quantile_two_sided(dof, tail) == pytest.approx(
        -stdtrit(dof, 0.5 * tail), rel=1e-9)
    assert t_quantile_two_sided(dof, 0.05) == pytest.approx(-stdtrit(dof, 0.025), rel=1e-9)


def test_train_prints_the_reliability_of_its_leave_one_out_p(trained):
    import re

    _, done = trained
    line = next(v for v in done.stdout.splitlines() if v.startswith("leave-one-out reliability"))
    counts = [int(v) for v in re.findall(r"\((\d+)\)", line.split(": ", 1)[1])]
    assert sum(counts) == 12                      # every training run is in one bin
    shares = [float(v) for v in re.findall(r"-> (\d+)%", line)]
    assert all(0.0 <= v <= 100.0 for v in shares)
    assert re.search(r"Brier \d\.\d{3}$", line)


# --- what train's held-out predictions warn about ----------------------------------------


def test_held_out_warnings_name_the_class_the_model_cannot_be_trusted_on() -> None:
    from mapcli.decision import held_out_warnings

    labels = ["success"] * 8 + ["failure"] * 8
    right = np.r_[np.full(8, 0.9), np.full(8, 0.1)]
    assert held_out_warnings(right, labels, 0.5) == ()
    two_escape = right.copy()
    two_escape[8:10] = 0.7                   # 2 of 8 failures pass: a quarter, no warning
    assert held_out_warnings(two_escape, labels, 0.5) == ()
    three_escape = right.copy()
    three_escape[8:11] = 0.7                 # 3 of 8: more than a quarter
    (warning,) = held_out_warnings(three_escape, labels, 0.5)
    assert warning.startswith("leave-one-out passed 3 of 8 failed runs: parts failing like")
    assert "--max-escape" in warning
    assert held_out_warnings(three_escape, labels, 0.75) == ()   # a stricter pass line
    rejects = right.copy()
    rejects[:3] = 0.2
    (warning,) = held_out_warnings(rejects, labels, 0.5)
    assert warning.startswith("leave-one-out failed 3 of 8 good runs: good parts like them")


def test_held_out_warnings_say_when_a_class_is_too_small_to_judge() -> None:
    from mapcli.decision import FEW_RUNS_WARNING, held_out_warnings

    labels = ["success"] * 10 + ["failure"] * 3
    p = np.r_[np.full(10, 0.9), np.full(3, 0.1)]           # every run right
    (warning,) = held_out_warnings(p, labels, 0.5)
    assert warning == ("only 3 failed runs: leave-one-out passed 0 of them, which says "
                       "little (95 % interval up to 56%); label at least "
                       f"{FEW_RUNS_WARNING} runs of each class")
    labels = ["success"] * 10 + ["failure"] * FEW_RUNS_WARNING
    p = np.r_[np.full(10, 0.9), np.full(FEW_RUNS_WARNING, 0.1)]
    assert held_out_warnings(p, labels, 0.5) == ()


def test_train_warns_on_stderr_when_it_has_too_few_failed_runs(toy_model, trained, tmp_path):
    import shutil

    from helpers.cli import run_mapcli

    root, _ = toy_model
    assert "Warning" not in trained[1].stderr              # 6 + 6 runs, every one right
    rows = (root / "labels.csv").read_text().splitlines()[1:]
    successes = [r for r in rows if r.endswith(",success")]
    failures = [r for r in rows if r.endswith(",failure")][:3]
    labels = tmp_path / "few.csv"
    labels.write_text("log,label\n" + "".join(
        f"{root / r.split(',')[0]},{r.split(',')[1]}\n" for r in successes + failures))
    model = tmp_path / "model"
    shutil.copytree(trained[0], model)
    done = run_mapcli("train", labels, "-m", model)
    assert done.returncode == 0, done.stderr               # it trains, and says so
    warnings = [line for line in done.stderr.splitlines() if line.startswith("Warning:")]
    assert len(warnings) == 1 and str(labels) in warnings[0], done.stderr
    assert "3 failed runs" in warnings[0] or "of 3 failed runs" in warnings[0]
