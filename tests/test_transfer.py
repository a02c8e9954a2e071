"""Runs of another demonstration, no new labels: judged by how they ended.

``train`` keeps a second classifier on each run's outcome (its distance to the goal and
the wrench it ended with, :mod:`mapcli.outcome`); ``assess --demo`` against a demo the
classifier was not trained against uses it. The station is the simulator's square
snap-fit (seed 5, not a sample or tuning seed): dataset1's demo and labelled runs train,
dataset2 is a re-taught demo whose runs nobody labelled."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import run_mapcli

from mapcli.errors import ModelError
from mapcli.labels import SUCCESS
from mapcli.model.axes import AXES
from mapcli.outcome import (
    OUTCOME_SHARE,
    Transfer,
    fit_transfer,
    outcome_names,
    outcome_of,
    transfer_names,
)
from mapcli.runs import Run


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("transfer")
    sim = root / "sim"
    assert run_mapcli("simulate", sim, "--seed", 5, "--task", "square_snap_fit",
                      "-q").returncode == 0
    first, second = sim / "square_snap_fit" / "dataset1", sim / "square_snap_fit" / "dataset2"
    model = root / "model"
    for args in (("fit-demo", first / "demo.mcap", "-m", model, "-j", 1),
                 ("train", first / "labels.csv", "-m", model, "-j", 1),
                 ("fit-demo", second / "demo.mcap", "-m", model, "--name", "retaught",
                  "-j", 1)):
        done = run_mapcli(*args)
        assert done.returncode == 0, done.stderr
    return {"model": model, "first": first, "second": second}


def _truth(dataset: Path) -> dict[str, tuple[str, str]]:
    with open(dataset / "truth.csv", newline="") as f:
        return {row["log"]: (row["label"], row["failure_mode"]) for row in csv.DictReader(f)}


def _assess(station: dict[str, Path], demo: str | None, dataset: Path) -> list[dict]:
    logs = sorted(dataset.glob("rep_*.mcap"))
    args = ["assess", *logs, "-m", station["model"], "--json", "-j", 1]
    if demo:
        args += ["--demo", demo]
    done = run_mapcli(*args)
    assert done.returncode in (0, 1), done.stderr
    return [json.loads(line) for line in done.stdout.splitlines()]


def test_another_demos_runs_are_judged_by_how_they_ended(station: dict[str, Path]) -> None:
    records = _assess(station, "retaught", station["second"])
    truth = _truth(station["second"])
    assert len(records) == len(truth) == 20
    for record in records:
        assert record["feature_kind"] == "outcome"
        assert list(record["features"]) == list(outcome_names(AXES))
        assert (record["verdict"] == "pass") == (record["p_success"] >= record["threshold"])
        assert any("judged by how it ended" in w and "label runs of 'retaught'" in w
                   for w in record["warnings"])
    right = [(r["verdict"] == "pass") == (truth[Path(r["log"]).name][0] == SUCCESS)
             for r in records]
    assert sum(right) >= 17, f"{sum(right)} of 20 right"
    # a jam stops short of the goal: every one fails, whatever demo taught the motion
    jams = [r for r in records if truth[Path(r["log"]).name][1] == "jam"]
    assert jams and all(r["verdict"] == "fail" for r in jams)
    assert all(math.exp(r["features"]["end"]) > 1.5e-3 for r in jams)


def test_the_trained_demo_keeps_the_full_check(station: dict[str, Path]) -> None:
    """Against the demo the classifier was trained against nothing changes: its own
    features, no warning about another demo."""
    records = _assess(station, None, station["first"])
    assert {r["feature_kind"] for r in records} == {"transient"}
    assert not any("judged by how it ended" in w for r in records for w in r["warnings"])


def test_the_transfer_beats_the_demo_relative_classifier_on_a_new_demo(
        station: dict[str, Path]) -> None:
    """What the transfer is for: the classifier's own features, compared with the
    re-taught demo, fail good runs the outcome passes (evaluate's demos protocol, on two
    datasets of this station)."""
    from mapcli.evaluation import evaluate, featurize, load_dataset

    data = [featurize(load_dataset(station[k]), jobs=1) for k in ("first", "second")]
    scores = evaluate(data, protocols=("demos",), methods=("mapcli", "transient"))
    acc = {m: np.mean([s.stats.accuracy for s in scores if s.method == m])
           for m in ("mapcli", "transient")}
    assert acc["mapcli"] >= 0.8
    assert acc["mapcli"] > acc["transient"] + 0.1, acc


# --- the parts ------------------------------------------------------------------------


def _run(position_end: float, final: float, n: int = 50) -> Run:
    t = np.linspace(0.0, 1.0, n)
    position = np.zeros((n, 3))
    position[:, 2] = np.linspace(0.05, position_end, n)
    wrench = np.zeros((n, 6))
    wrench[:, 2] = np.linspace(0.0, 2.0 * final, n)
    wrench[-math.ceil(OUTCOME_SHARE * n):, 2] = final
    orientation = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    return Run(t, position, orientation, wrench)


def test_the_outcome_is_the_distance_to_the_goal_and_the_final_wrench() -> None:
    ended = outcome_of(_run(3e-3, 7.5), [2])
    assert ended.values[0] == pytest.approx(math.log(3e-3 + 1e-4))
    assert ended.end_mm == pytest.approx(3.0)
    assert ended.values[1] == pytest.approx(7.5)
    assert ended.peak[0] == pytest.approx(15.0 * 45 / 49)  # the ramp's top, before the tail


def _transfer() -> Transfer:
    rng = np.random.default_rng(0)
    good = [outcome_of(_run(abs(rng.normal(2e-4, 5e-5)), rng.normal(10, 0.5)), [2])
            for _ in range(8)]
    bad = [outcome_of(_run(abs(rng.normal(4e-3, 5e-4)), rng.normal(3, 0.5)), [2])
           for _ in range(6)]
    runs = good + bad
    evidence = rng.normal(0.0, 0.05, (len(runs), 6))
    labels = ["success"] * 8 + ["failure"] * 6
    return fit_transfer(np.stack([o.values for o in runs]), np.stack([o.peak for o in runs]),
                        evidence, labels, ("fz",), 0.02)


def test_the_transfer_classifier_separates_outcomes_and_round_trips() -> None:
    transfer = _transfer()
    seated = outcome_of(_run(2e-4, 10.0), [2]).values
    stuck = outcome_of(_run(4e-3, 3.0), [2]).values
    p = transfer.naive_bayes.p_success(np.stack([seated, stuck]))
    assert p[0] > 0.99 > 0.01 > p[1]
    assert transfer.conformity is not None
    assert transfer.conformity.names == transfer_names(("fz",))
    assert not transfer.conformity_applies          # a classifier: it judges alone
    again = Transfer.from_dict(transfer.to_dict())
    assert np.allclose(again.naive_bayes.p_success(np.stack([seated, stuck])), p)
    np.testing.assert_allclose(again.scale, transfer.scale)


def test_a_damaged_transfer_is_refused() -> None:
    data = _transfer().to_dict()
    data["scale"] = [-1.0]
    with pytest.raises(ModelError, match="transfer classifier .* is damaged"):
        Transfer.from_dict(data)
    with pytest.raises(ModelError, match="damaged"):
        Transfer.from_dict({"naive_bayes": None})


def test_a_click_weak_for_its_push_fails_on_the_push_axis_only() -> None:
    """Another demo's clicks are judged as shares of the run's own push, on the force axis
    the good runs press hardest along; a torque axis's faint click is not judged."""
    from mapcli.verdict import CLICKS, Evidence, transfer_checks

    rng = np.random.default_rng(2)
    axes = ("fx", "fz", "tz")
    n = 10
    peaks = np.column_stack([rng.normal(2, 0.1, n), rng.normal(20, 1, n), rng.normal(0.5, 0.02, n)])
    transients = np.stack([np.stack([0.1 * p, 0.1 * p]) for p in peaks])  # clicks 10 % of push
    outcomes = np.column_stack([np.full(n, math.log(3e-4)), peaks * 0.5])
    labels = ["success"] * 8 + ["failure"] * 2
    transfer = fit_transfer(outcomes, peaks, rng.normal(0, 0.05, (n, 2 + 4 * 3)), labels, axes,
                            0.02, transients)
    assert transfer.push == 1 and transfer.clicks.axes == ("fz",)
    again = Transfer.from_dict(transfer.to_dict())
    assert again.push == 1 and np.allclose(again.clicks.lo, transfer.clicks.lo)
    peak = np.array([2.0, 40.0, 0.5])            # pressing twice as hard as any good run:
    checks = transfer_checks(transfer, 0.5, None, peak)
    assert checks.clicks.lo[0, 0] == pytest.approx(4.0)  # its click against 10 % of that
    good_click = np.array([[4.0], [4.0]])        # 10 % of its push: like the good runs
    weak_click = np.array([[0.4], [0.4]])        # 1 %: the snap did not happen
    features = outcomes[0]
    assert checks.judge(Evidence(features, None, good_click)).finding(CLICKS) is None
    judged = checks.judge(Evidence(features, None, weak_click))
    assert judged.finding(CLICKS) is not None and not judged.passed


def test_another_demos_click_guard_judges_the_push_drop_at_the_stations_line() -> None:
    """Against another demo the push axis's drop fails below the line CLICK_GUARD_MARGIN
    puts under the good runs' range (of shares of their own push), as the station's own
    guard does; a weak rise alone is left to the classifier."""
    from mapcli.reasons import CLICK_GUARD_MARGIN
    from mapcli.verdict import CLICKS, Evidence, transfer_checks

    n = 8
    peaks = np.column_stack([np.full(n, 20.0)])
    shares = np.linspace(0.08, 0.12, n)             # the good runs' clicks: 8-12 % of push
    transients = np.stack([np.stack([[s * 20.0], [s * 20.0]]) for s in shares])
    outcomes = np.column_stack([np.full(n, math.log(3e-4)), peaks * 0.5])
    transfer = fit_transfer(outcomes, peaks, np.random.default_rng(3).normal(0, 0.05, (n, 6)),
                            ["success"] * n, ("fz",), 0.02, transients)
    checks = transfer_checks(transfer, 0.5, None, np.array([20.0]))
    line = 20.0 * 0.08 / (0.12 / 0.08) ** CLICK_GUARD_MARGIN   # in N, for a 20 N push
    for drop, failed in ((line * 0.99, True), (line * 1.01, False)):
        judged = checks.judge(Evidence(outcomes[0], None, np.array([[2.0], [drop]])))
        assert (judged.finding(CLICKS) is not None) is failed
    weak_rise = np.array([[line * 0.1], [2.0]])
    assert checks.judge(Evidence(outcomes[0], None, weak_rise)).finding(CLICKS) is None


def test_a_good_only_transfer_is_judged_by_conformity() -> None:
    rng = np.random.default_rng(1)
    good = [outcome_of(_run(abs(rng.normal(2e-4, 5e-5)), rng.normal(10, 0.5)), [2])
            for _ in range(8)]
    transfer = fit_transfer(np.stack([o.values for o in good]),
                            np.stack([o.peak for o in good]), rng.normal(0, 0.05, (8, 6)),
                            ["success"] * 8, ("fz",), 0.02)
    assert transfer.naive_bayes is None and transfer.conformity_applies
    from mapcli.verdict import Evidence, transfer_checks

    checks = transfer_checks(transfer, 0.02)
    stuck = outcome_of(_run(4e-3, 10.0), [2]).values
    judged = checks.judge(Evidence(stuck, transfer.evidence(stuck, np.zeros(6))))
    assert not judged.passed
    assert judged.findings[0].detail.feature == "end"


def test_pictures_foxglove_and_the_table_show_another_demos_runs(
        station: dict[str, Path], tmp_path: Path) -> None:
    """The operator's views of a run judged by how it ended: the report picture and the
    annotated log are written (exit as the verdicts), and the table's axis cells are the
    final wrench the JSON names ``<axis> final``."""
    logs = sorted(station["second"].glob("rep_0[1-3].mcap"))
    done = run_mapcli("assess", *logs, "-m", station["model"], "--demo", "retaught",
                      "--report", tmp_path / "report", "--annotate", tmp_path / "ann",
                      "-j", 1)
    assert done.returncode in (0, 1), done.stderr
    assert sorted(p.name for p in (tmp_path / "report").iterdir()) == [
        f"{log.stem}.png" for log in logs]
    assert sorted(p.name for p in (tmp_path / "ann").iterdir()) == [log.name for log in logs]
    records = _assess(station, "retaught", station["second"])
    first = next(r for r in records if Path(r["log"]).name == logs[0].name)
    row = next(line for line in done.stdout.splitlines() if logs[0].name in line)
    cells = [c.strip() for c in row.split("│")]
    assert f"{first['features']['fz final']:.3f}" in cells
    assert f"{first['features']['fx final']:.3f}" in cells
