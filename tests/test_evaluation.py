"""`mapcli evaluate`: the protocols, the `mapcli` row against the real station, the
baselines, the statistics per row and pooled, and what the command prints."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import run_mapcli
from helpers.toy import write_dataset

from mapcli.baselines import MajorityClass, trivial_features
from mapcli.decision import station_feature_kinds
from mapcli.evaluation import (
    BASELINES,
    GOOD_ONLY,
    PASS_FAIL_ONLY,
    STATION,
    Dataset,
    EvaluationTables,
    Score,
    Standing,
    available_methods,
    evaluate,
    featurize,
    few_failures,
    held_out,
    load_dataset,
    mcnemar_p,
    method_names,
)
from mapcli.features import FEATURE_KINDS, LABEL_FREE_KINDS
from mapcli.ingest import IngestSettings, ingest
from mapcli.labels import FAILURE, SUCCESS, LabelledLog, read_labels
from mapcli.metrics import verdict_stats
from mapcli.station import fit_demo, load_assessor, train
from mapcli.validation import stratified_folds

SETTINGS = IngestSettings(samples=40)  # small runs: the fits take a moment, not minutes


@pytest.fixture(scope="module")
def task_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One task, two datasets (different seeds), 4 successes + 4 failures each."""
    root = tmp_path_factory.mktemp("eval") / "toy_snap_fit"
    write_dataset(root / "dataset1", seed=3)
    write_dataset(root / "dataset2", seed=4)
    return root


@pytest.fixture(scope="module")
def featurized(task_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    cache = tmp_path_factory.mktemp("cache")
    return [featurize(load_dataset(task_dir / name), settings=SETTINGS, jobs=1, cache=cache)
            for name in ("dataset1", "dataset2")]


# --- folds ----------------------------------------------------------------------------


def test_stratified_folds_partition_the_runs_with_both_classes_in_every_fold():
    labels = [SUCCESS] * 7 + [FAILURE] * 6 + [SUCCESS] * 3  # successes not all first
    found = stratified_folds(labels, 5)
    assert len(found) == 5
    assert sorted(np.concatenate(found).tolist()) == list(range(len(labels)))
    for fold in found:
        assert {labels[i] for i in fold} == {SUCCESS, FAILURE}
        assert fold.tolist() == sorted(fold.tolist())
    assert max(map(len, found)) - min(map(len, found)) <= 1
    assert [f.tolist() for f in stratified_folds(labels, 5)] == [f.tolist() for f in found]
    # round-robin in file order: the first five successes open the five folds
    assert [f[0] for f in found] == [0, 1, 2, 3, 4]


def test_a_shuffled_deal_spreads_a_condition_that_recurs_every_k_runs():
    """Runs recorded in a repeating order of 5 conditions: the file-order deal of 5 folds
    puts every run of a condition in one fold (so no training split shows it); a seeded
    deal spreads them, stays stratified and is the same for the same seed."""
    labels = [SUCCESS] * 25 + [FAILURE] * 10
    recurring = [i for i in range(25) if i % 5 == 3]   # one condition in five
    file_order = stratified_folds(labels, 5)
    assert sum(bool(set(f) & set(recurring)) for f in file_order) == 1
    dealt = stratified_folds(labels, 5, shuffle=1)
    assert sorted(np.concatenate(dealt).tolist()) == list(range(35))
    assert sum(bool(set(f) & set(recurring)) for f in dealt) >= 3
    for fold in dealt:
        assert sum(labels[i] == SUCCESS for i in fold) == 5
        assert sum(labels[i] == FAILURE for i in fold) == 2
    assert [f.tolist() for f in stratified_folds(labels, 5, shuffle=1)] == \
        [f.tolist() for f in dealt]
    assert [f.tolist() for f in stratified_folds(labels, 5, shuffle=2)] != \
        [f.tolist() for f in dealt]


def test_stratified_folds_at_least_n_is_leave_one_out():
    labels = [SUCCESS, FAILURE, SUCCESS]
    assert [f.tolist() for f in stratified_folds(labels, 3)] == [[0], [1], [2]]
    assert [f.tolist() for f in stratified_folds(labels, 2)] == [[0, 1], [2]]


# --- the mapcli row is the station -----------------------------------------------------


@pytest.mark.parametrize("held", [1, 6])  # a success and a failure of dataset1
def test_mapcli_loo_row_is_fit_demo_train_and_assess(held, task_dir, featurized, tmp_path):
    """The `mapcli` row's leave-one-out p(success) of a run is what the station says of it
    after fit-demo + train (shipped defaults) on the dataset's other runs."""
    dataset = task_dir / "dataset1"
    rows = read_labels(dataset / "labels.csv")
    model = tmp_path / "model"
    fit_demo(model, dataset / "demo.mcap", settings=SETTINGS, jobs=1)
    summary = train(model, [r for i, r in enumerate(rows) if i != held], jobs=1)
    assert summary.feature_kind in station_feature_kinds()   # train's own choice
    station = load_assessor(model).assess(rows[held].path, jobs=1)

    p = held_out(featurized[0], STATION, "loo")
    assert p[held] == pytest.approx(station.p_success, rel=1e-9, abs=1e-300)
    assert ("pass" if p[held] >= 0.5 else "fail") == station.verdict
    assert np.allclose(featurized[0].features[summary.feature_kind][held],
                       station.features, rtol=1e-9)
    score = next(s for s in evaluate(featurized[:1], protocols=("loo",), methods=(STATION,)))
    assert score.p_success[held] == p[held]
    assert score.labels[held] == rows[held].label


def test_train_chooses_among_the_station_kinds_and_records_it(task_dir, tmp_path):
    from mapcli.decision import CANDIDATE_KINDS
    from mapcli.features import DEFAULT_FEATURE_KIND
    from mapcli.model_store import read_model

    assert station_feature_kinds() == CANDIDATE_KINDS
    assert CANDIDATE_KINDS[0] == DEFAULT_FEATURE_KIND   # the preferred kind comes first
    assert station_feature_kinds("paper") == ("paper",)
    dataset = task_dir / "dataset2"
    model = tmp_path / "model"
    fit_demo(model, dataset / "demo.mcap", settings=SETTINGS, jobs=1)
    examples = [LabelledLog(r.path, r.label) for r in read_labels(dataset / "labels.csv")]
    summary = train(model, examples, jobs=1)
    assert summary.choice is not None and summary.feature_kind == summary.choice.kind
    assert set(summary.choice.candidates) == set(CANDIDATE_KINDS)
    recorded = read_model(model).classifier
    assert recorded is not None and recorded.feature_choice is not None
    assert recorded.feature_choice["kind"] == summary.feature_kind
    assert recorded.feature_choice["cv_accuracy"] == pytest.approx(summary.choice.accuracy)
    assert recorded.threshold == 0.5 and recorded.max_escape is None


# --- protocols and baselines -------------------------------------------------------------


def test_states_and_loo_are_different_computations(featurized):
    data = featurized[0]
    states = held_out(data, "paper", "states", folds=2)
    loo = held_out(data, "paper", "loo")
    # 2-fold trains on 4 runs, leave-one-out on 7: the same p would mean one computation.
    assert not np.allclose(states, loo)
    scores = evaluate(featurized, protocols=("states", "loo"), methods=("paper",), folds=2)
    assert [(s.dataset, s.protocol) for s in scores] == [
        ("dataset1", "states"), ("dataset1", "loo"), ("dataset2", "states"), ("dataset2", "loo")]
    assert np.array_equal(scores[0].p_success, states)


def test_majority_predicts_the_training_success_fraction(featurized):
    assert MajorityClass.fit([SUCCESS, SUCCESS, FAILURE]).predict(2).tolist() == [2 / 3] * 2
    data = featurized[0]
    labels = np.array([label == SUCCESS for label in data.labels])
    p = held_out(data, "majority", "loo")
    expected = [(labels.sum() - labels[i]) / (len(labels) - 1) for i in range(len(labels))]
    assert p.tolist() == pytest.approx(expected)
    # balanced data, one left out: the other class is the training majority, every time
    assert verdict_stats(data.labels, p).accuracy == 0.0
    demos = evaluate(featurized, protocols=("demos",), methods=("majority",))
    assert all(np.all(s.p_success == 0.5) for s in demos)  # 4 of 8: a tie passes
    assert all(not math.isnan(s.stats.brier) for s in demos)


def test_trivial_features_are_logged_duration_and_peak_wrench(task_dir, featurized):
    data = featurized[0]
    rows = read_labels(task_dir / "dataset1" / "labels.csv")
    for i, row in enumerate(rows):
        raw = ingest(row.path, SETTINGS)
        assert data.durations[i] == pytest.approx(raw.t[-1] - raw.t[0] + raw.t[1] - raw.t[0])
        assert data.peaks[i] == pytest.approx(np.abs(raw.wrench).max(axis=0))
    assert data.durations.min() > 1.9 and data.durations.max() < 2.1  # the toy runs last 2 s
    x = trivial_features(data.durations, data.peaks)
    assert x.shape == (8, 1 + len(data.axes))
    assert np.array_equal(x[:, 0], data.durations)


def test_cached_features_are_the_fitted_ones(task_dir, featurized, tmp_path):
    again = featurize(load_dataset(task_dir / "dataset1"), settings=SETTINGS, jobs=1,
                      cache=tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 8
    cached = featurize(load_dataset(task_dir / "dataset1"), settings=SETTINGS, jobs=1,
                       cache=tmp_path)
    for got in (again, cached):
        for kind in LABEL_FREE_KINDS:
            assert np.allclose(got.features[kind], featurized[0].features[kind], rtol=1e-9)
        assert np.allclose(got.residuals, featurized[0].residuals, rtol=1e-9, atol=1e-12)
        assert np.allclose(got.residual_var, featurized[0].residual_var, rtol=1e-9)
    assert np.array_equal(cached.durations, again.durations)
    assert np.array_equal(cached.peaks, again.peaks)


def test_baselines_are_pass_fail_or_probabilistic_as_documented(featurized):
    scores = evaluate(featurized, protocols=("states",), methods=RUNNABLE(("paper",)),
                      folds=2)
    brier = {s.method: s.stats.brier for s in scores if s.dataset == "dataset1"}
    assert set(brier) == {STATION, GOOD_ONLY, "paper", *HERE}
    assert math.isnan(brier["envelope"]) and math.isnan(brier["dtw_1nn"])
    assert math.isnan(brier[GOOD_ONLY])  # pass/fail: its p is a p-value against the rate
    assert all(0.0 <= brier[m] <= 1.0 for m in (STATION, "paper", "majority", "trivial"))


# --- summaries and means -----------------------------------------------------------------


def RUNNABLE(kinds: tuple[str, ...]) -> list[str]:  # noqa: N802 (reads as a constant)
    """The rows with these kinds and the baselines, less those whose extra is missing."""
    return available_methods(method_names(kinds, True))[0]


HERE = available_methods(BASELINES)[0]
"""The baselines that run here (minirocket only with mapcli[baselines])."""


def _score(protocol: str, dataset: str, method: str, labels: list[str], p: list[float]) -> Score:
    return Score("t", protocol, dataset, method, verdict_stats(labels, np.array(p)),
                 tuple(labels), np.array(p))


def test_every_protocol_counts_once_in_the_mean_and_pooled_sums_the_confusions():
    s, f = SUCCESS, FAILURE
    scores = [
        _score("states", "d1", "m", [s, s, f, f], [0.9, 0.2, 0.1, 0.1]),      # 3/4
        _score("states", "d2", "m", [s, f, f, f, f, f], [0.9, 0.6, 0.7, 0.1, 0.2, 0.3]),  # 4/6
        _score("demos", "d1", "m", [s, f], [0.8, 0.3]),                       # 2/2
    ]
    tables = EvaluationTables(scores)
    assert tables.protocols == ["states", "demos"]
    assert tables.protocol_mean("states", "m") == pytest.approx((0.75 + 4 / 6) / 2)
    assert tables.mean_accuracy("m") == pytest.approx(((0.75 + 4 / 6) / 2 + 1.0) / 2)
    pooled = tables.summary("states", "m")
    assert pooled is not None and pooled.n_datasets == 2
    assert pooled.pooled.n == 10 and pooled.pooled.correct == 7
    assert np.array_equal(pooled.pooled.confusion, scores[0].stats.confusion
                          + scores[1].stats.confusion)
    assert pooled.pooled.brier == pytest.approx(
        (scores[0].stats.brier * 4 + scores[1].stats.brier * 6) / 10)


def test_mcnemar_p_matches_the_exact_binomial_and_decides_standings():
    from scipy.stats import binomtest

    assert mcnemar_p(0, 0) == 1.0
    assert mcnemar_p(9, 1) == pytest.approx(binomtest(9, 10, 0.5).pvalue)
    assert mcnemar_p(9, 1) == pytest.approx(mcnemar_p(1, 9))
    s = SUCCESS
    stats = verdict_stats([s] * 4, np.ones(4))
    # 4 discordant runs all one way: p = 2 / 2^4 = 0.125, still a tie whatever the sign.
    assert Standing("states", "x", stats, stats, 4, 0).verdict == "tie"
    assert Standing("states", "x", stats, stats, 12, 1).verdict == "ahead"
    assert Standing("states", "x", stats, stats, 1, 12).verdict == "behind"


def test_standings_pair_the_same_held_out_runs(featurized):
    methods = ["mapcli", "majority", "envelope"]
    report = EvaluationTables(evaluate(featurized, methods=methods, folds=2))
    for protocol in report.protocols:
        rows = {m: [x for x in report.scores if (x.protocol, x.method) == (protocol, m)]
                for m in methods}
        right = {m: np.concatenate([(x.p_success >= 0.5) == (np.array(x.labels) == SUCCESS)
                                    for x in sorted(rows[m], key=lambda x: x.dataset)])
                 for m in methods}
        for standing in report.standings(protocol):
            theirs = right[standing.method]
            assert standing.station_only == int(np.sum(right["mapcli"] & ~theirs))
            assert standing.other_only == int(np.sum(theirs & ~right["mapcli"]))
            net = standing.station_only - standing.other_only
            assert standing.points == pytest.approx(100 * net / len(theirs))


# --- the command ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cli_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One feature cache for the command's tests, so each run is fitted once."""
    return tmp_path_factory.mktemp("cli-cache")


def test_evaluate_json_carries_every_row_and_summary(task_dir, cli_cache):
    result = run_mapcli("evaluate", task_dir / "dataset1", task_dir / "dataset2", "--baselines",
                        "--features", "paper", "--folds", "2", "--json", "--corpus",
                        "toy, seed 3", "--cache", cli_cache, "-j", "1")
    assert result.returncode == 0, result.stderr
    records = [json.loads(line) for line in result.stdout.splitlines()]
    assert {r["corpus"] for r in records} == {"toy, seed 3"}
    scores = [r for r in records if r["record"] == "score"]
    summaries = [r for r in records if r["record"] == "summary"]
    methods = [STATION, GOOD_ONLY, "paper", *HERE]
    # the toy datasets name no failure modes, so the modes protocol has no rows
    assert {(r["protocol"], r["method"]) for r in summaries} == {
        (p, m) for p in ("states", "demos", "loo") for m in methods}
    assert len(scores) == 3 * 2 * len(methods)
    for r in scores:
        low, high = r["accuracy_ci95"]
        assert low <= r["accuracy"] <= high
        assert set(r) >= {"balanced_accuracy", "escape_rate", "false_reject_rate", "brier"}
        assert (r["brier"] is None) == (r["method"] in PASS_FAIL_ONLY)
    for summary in summaries:
        rows = [r for r in scores if (r["protocol"], r["method"])
                == (summary["protocol"], summary["method"])]
        assert summary["pooled"]["n"] == sum(r["n"] for r in rows)
        assert summary["mean_accuracy"] == pytest.approx(np.mean([r["accuracy"] for r in rows]))
        assert summary["n_datasets"] == len(rows) == 2
    demos = [r for r in scores if r["protocol"] == "demos"]
    assert {r["n"] for r in demos} == {8}  # trained on one dataset, the other's 8 assessed


def test_evaluate_markdown_says_where_mapcli_stands_from_the_numbers(task_dir, cli_cache):
    result = run_mapcli("evaluate", task_dir / "dataset1", "--baselines", "--features",
                        "paper", "--protocol", "loo", "--corpus", "toy logs (synthetic)",
                        "--markdown", "--cache", cli_cache, "-j", "1")
    assert result.returncode == 0, result.stderr
    text = result.stdout
    assert text.startswith("## toy logs (synthetic)\n")
    assert "chosen by this table" not in text
    stands = [line for line in text.splitlines() if line.startswith("- **loo**")]
    assert len(stands) == 1
    for method in ("paper", *HERE):
        assert f"`{method}` " in stands[0]
    assert "pooled accuracy [95% CI]" in text


def test_evaluate_shuffle_deals_as_the_labels_file_in_that_order_would(task_dir, cli_cache,
                                                                     tmp_path):
    """--shuffle SEED deals the states folds as the file order would if labels.csv listed
    the runs in numpy's default_rng(SEED) permutation; the heading says it was shuffled."""
    import csv
    import shutil

    copy = tmp_path / "toy_snap_fit" / "dataset1"
    shutil.copytree(task_dir / "dataset1", copy)
    rows = list(csv.reader((copy / "labels.csv").open()))
    order = np.random.default_rng(7).permutation(len(rows) - 1)
    with (copy / "labels.csv").open("w", newline="") as fh:
        csv.writer(fh).writerows([rows[0]] + [rows[1 + i] for i in order])
    args = ("--protocol", "states", "--folds", "2", "--features", "paper", "--json",
            "--cache", cli_cache, "-j", "1")

    def states(*given: object) -> dict[str, object]:
        result = run_mapcli("evaluate", *given, *args)
        assert result.returncode == 0, result.stderr
        return {r["method"]: (r["n"], r["confusion"], r["brier"])
                for r in map(json.loads, result.stdout.splitlines()) if r["record"] == "score"}

    shuffled = states(task_dir / "dataset1", "--shuffle", "7")
    assert shuffled == states(copy)
    assert all(n == 8 for n, _, _ in shuffled.values())   # every run assessed once
    assert shuffled != states(task_dir / "dataset1")       # another deal than file order
    markdown = run_mapcli("evaluate", task_dir / "dataset1", "--shuffle", "7", "--markdown",
                          "--protocol", "states", "--folds", "2", "--features", "paper",
                          "--cache", cli_cache, "-j", "1")
    assert "within each dataset (runs dealt in a random order, --shuffle 7)" in markdown.stdout


def test_markdown_groups_each_method_by_its_computed_standing(featurized):
    from mapcli import tables

    methods = RUNNABLE(FEATURE_KINDS)
    report = EvaluationTables(evaluate(featurized, methods=methods, folds=2), corpus="c")
    text = tables.evaluation_markdown(report, methods, "mapcli evaluate ...")
    for protocol in ("states", "demos", "loo"):
        line = next(x for x in text.splitlines() if x.startswith(f"- **{protocol}**"))
        prefixes = {"behind": "behind ", "tie": "tied with ",
                    "ahead": "ahead of "}
        parts = line.split(" is ", 1)[1].rstrip(".").split("; ")
        segments = {verdict: part.removeprefix(prefix) for part in parts
                    for verdict, prefix in prefixes.items() if part.startswith(prefix)}
        assert len(segments) == len(parts)
        for standing in report.standings(protocol):
            segment = segments[standing.verdict]
            assert f"`{standing.method}` " in segment, (protocol, standing.method)


def test_evaluate_table_shows_rows_and_summary_per_protocol(task_dir, cli_cache):
    result = run_mapcli("evaluate", task_dir / "dataset1", "--features", "paper", "--protocol",
                        "loo", "--cache", cli_cache, "-j", "1", "--corpus", "toy",
                        process=True)  # a real process: the cache makes it cheap
    assert result.returncode == 0, result.stderr
    text = result.stdout
    assert "protocol loo: accuracy per dataset" in text
    assert "protocol loo: summary (pooled over datasets)" in text
    assert "protocol states" not in text and "protocol demos" not in text
    summary = text.split("summary (pooled over datasets)")[1]
    assert [line.split()[0] for line in summary.splitlines()
            if line.startswith(("mapcli ", "paper "))] == ["mapcli", "paper"]
    assert "mean accuracy, each protocol counted once: mapcli " in " ".join(text.split())


# --- few labelled failures ------------------------------------------------------------------


def test_few_failures_keeps_every_success_and_the_first_failures_in_order():
    labels = ("failure", "success", "failure", "failure", "success", "failure")
    logs = tuple(Path(f"rep_{i}.mcap") for i in range(len(labels)))
    dataset = Dataset("task", "dataset1", Path("demo.mcap"), logs, labels)
    cut = few_failures(dataset, 2)
    assert cut.logs == (logs[0], logs[1], logs[2], logs[4])
    assert cut.labels == ("failure", "success", "failure", "success")
    assert few_failures(dataset, 10) == dataset                   # fewer than K: all kept
    from mapcli.errors import UsageError

    with pytest.raises(UsageError, match="keeps no failed run"):
        few_failures(dataset, 0)


def test_evaluate_with_few_failures_assesses_only_those(task_dir, cli_cache):
    result = run_mapcli("evaluate", task_dir / "dataset1", "--features", "paper",
                        "--protocol", "loo", "--failures", "2", "--json", "--cache", cli_cache,
                        "-j", "1")
    assert result.returncode == 0, result.stderr
    summaries = [json.loads(line) for line in result.stdout.splitlines()
                 if json.loads(line)["record"] == "summary"]
    assert summaries
    for s in summaries:                                 # 4 successes, the first 2 failures
        assert (s["pooled"]["n_success"], s["pooled"]["n_failure"]) == (4, 2), s["method"]
        assert np.sum(s["pooled"]["confusion"]) == 6
    refused = run_mapcli("evaluate", task_dir / "dataset1", "--failures", "0")
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert "--failures" in refused.stderr and len(refused.stderr.strip().splitlines()) == 1


def test_mode_splits_leave_each_failure_mode_out_and_assess_every_run_once():
    from mapcli.evaluation import mode_splits

    labels = ("success",) * 6 + ("failure",) * 5
    modes = (None,) * 6 + ("jam", "jam", "snap", "snap", "tilt")
    dataset = Dataset("t", "d", Path("demo.mcap"), tuple(Path(f"r{i}") for i in range(11)),
                      labels, modes)
    splits = mode_splits(dataset)
    assert [mode for _, _, mode in splits] == ["jam", "snap", "tilt"]
    tested = np.concatenate([test for _, test, _ in splits])
    assert sorted(tested) == list(range(11))          # every run assessed exactly once
    for trained, test, mode in splits:
        assert not set(trained) & set(test)
        assert {modes[i] for i in test if labels[i] == "failure"} == {mode}
        assert mode not in {modes[i] for i in trained}  # the held-out mode is never trained on
        assert sum(labels[i] == "success" for i in test) == 2  # a third of the successes
    one_mode = Dataset("t", "d", Path("demo.mcap"), dataset.logs, labels,
                       (None,) * 6 + ("jam",) * 5)
    assert mode_splits(one_mode) == []                # nothing to leave out
    shuffled = mode_splits(dataset, shuffle=3)        # successes dealt in another order
    assert [mode for _, _, mode in shuffled] == ["jam", "snap", "tilt"]
    assert sorted(np.concatenate([test for _, test, _ in shuffled])) == list(range(11))
    assert [sum(labels[i] == "success" for i in test) for _, test, _ in shuffled] == [2, 2, 2]
    assert any(set(a[1]) != set(b[1]) for a, b in zip(splits, shuffled, strict=True))


def test_escapes_by_mode_counts_the_failures_each_held_out_mode_passed():
    score = replace(_score("modes", "d", STATION, ["failure", "failure", "success", "failure"],
                           [0.9, 0.1, 0.8, 0.6]), modes=("jam", "jam", None, "snap"))
    assert score.escapes_by_mode() == {"jam": (1, 2), "snap": (1, 1)}
    assert score.to_json()["escapes_by_mode"] == {"jam": {"passed": 1, "failures": 2},
                                                  "snap": {"passed": 1, "failures": 1}}


def test_raw_series_resamples_each_channel_over_the_runs_own_time():
    from mapcli.baselines import raw_series

    t = np.linspace(2.0, 5.0, 31)
    wrench = np.column_stack([np.sin(t + k) for k in range(6)])
    position = np.column_stack([t, 2 * t, -t])
    series = raw_series(t, position, wrench, steps=61)
    assert series.shape == (9, 61)
    assert np.allclose(series[:, 0], [*wrench[0], *position[0]])    # endpoints kept
    assert np.allclose(series[:, -1], [*wrench[-1], *position[-1]])
    assert np.allclose(series[6], np.linspace(2.0, 5.0, 61))         # linear channels exact


def test_without_aeon_the_minirocket_row_is_skipped_in_one_line(task_dir, cli_cache):
    from mapcli.baselines import minirocket_available

    if minirocket_available():
        pytest.skip("aeon is installed here (mapcli[baselines])")
    result = run_mapcli("evaluate", task_dir / "dataset1", "--baselines", "--features", "paper",
                        "--protocol", "loo", "--json", "--cache", cli_cache, "-j", "1")
    assert result.returncode == 0, result.stderr
    assert ("Note: the minirocket row is skipped: it needs an optional extra, pip install "
            "'mapcli[baselines]'") in result.stderr
    methods = {json.loads(line)["method"] for line in result.stdout.splitlines()}
    assert "minirocket" not in methods and "dtw_1nn" in methods


def test_minirocket_learns_two_shapes_and_evaluate_reports_it(task_dir, cli_cache):
    pytest.importorskip("aeon")
    from mapcli.baselines import MiniRocket

    rng = np.random.default_rng(4)
    grid = np.linspace(0, 1, 64)
    good = np.stack([np.tile(np.sin(6 * grid), (9, 1)) + rng.normal(0, .1, (9, 64))
                     for _ in range(10)])
    bad = np.stack([np.tile(np.where(grid > .5, 1.0, 0.0), (9, 1)) + rng.normal(0, .1, (9, 64))
                    for _ in range(10)])
    model = MiniRocket.fit(np.r_[good[:8], bad[:8]], ["success"] * 8 + ["failure"] * 8)
    assert list(model.predict(np.r_[good[8:], bad[8:]])) == [True, True, False, False]
    result = run_mapcli("evaluate", task_dir / "dataset1", "--baselines", "--features", "paper",
                        "--protocol", "loo", "--json", "--cache", cli_cache, "-j", "1")
    assert result.returncode == 0, result.stderr
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    (summary,) = [r for r in rows if r["record"] == "summary" and r["method"] == "minirocket"]
    assert summary["pooled"]["brier"] is None     # pass/fail only


def test_demos_intervals_and_mcnemar_count_runs_not_verdicts():
    from mapcli.evaluation import distinct_runs
    from mapcli.metrics import verdict_stats

    labels = ["success", "failure"] * 20
    p = np.array([1.0, 0.0] * 15 + [0.0, 1.0] * 5)
    per_verdict = verdict_stats(labels, p)
    per_run = verdict_stats(labels, p, n_runs=20)
    assert per_run.accuracy == per_verdict.accuracy and per_run.n_runs == 20
    assert (per_run.accuracy_high - per_run.accuracy_low
            > per_verdict.accuracy_high - per_verdict.accuracy_low)   # fewer runs: wider
    assert per_run.to_json()["n_runs"] == 20 and "n_runs" not in per_verdict.to_json()
    # three datasets of a task: each run assessed twice; two datasets: once
    scores = [_score("demos", f"d{k}", STATION, ["success"] * 10, [1.0] * 10) for k in range(3)]
    assert distinct_runs(scores) == 15
    two = [replace(s, task="other") for s in scores[:2]]
    assert distinct_runs([*scores, *two]) == 15 + 20
    # McNemar on runs: 12 verdicts only mapcli got right over 2x-assessed runs are 6 runs
    station = verdict_stats(["success"] * 40, np.ones(40), n_runs=20)
    other = verdict_stats(["success"] * 40, np.r_[np.zeros(12), np.ones(28)])
    standing = Standing("demos", "m", station, other, 12, 0)
    assert standing.p_value == pytest.approx(mcnemar_p(6, 0))
