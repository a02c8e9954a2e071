"""CI regression on the sample logs: the shipped model, pinned verdicts, accuracy floors.

A change to the method shows up here as a failing test with a readable diff.
After an intended change, regenerate the pinned files and review their diff:

    MAPCLI_UPDATE_GOLDEN=1 python -m pytest tests/test_regression.py

(and regenerate the shipped model with the command in README.md).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from mapcli.evaluation import evaluate, featurize, load_dataset
from mapcli.features import DEFAULT_FEATURE_KIND, FEATURE_KINDS
from mapcli.labels import read_labels
from mapcli.station import assess_logs, fit_demo, load_assessor, train

REPO = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).parent / "golden"
UPDATE = bool(os.environ.get("MAPCLI_UPDATE_GOLDEN"))
P_TOLERANCE = 1e-6  # absolute, on p(success); verdicts must match exactly
TIMESTAMPS = {"created", "updated", "fitted", "trained"}

GOLDEN_LOGS = [
    *(f"sample_logs/screwing/dataset1/rep_{i:02d}.mcap" for i in range(1, 7)),
    "sample_logs/screwing/dataset2/rep_01.mcap",
    "sample_logs/square_snap_fit/dataset1/rep_01.mcap",
    "sample_logs/speaker_screwing/dataset1/rep_01.mcap",
]
FLOOR_DATASETS = [
    "sample_logs/screwing/dataset1", "sample_logs/screwing/dataset2",
    "sample_logs/screwing/dataset3", "sample_logs/square_snap_fit/dataset1",
    "sample_logs/round_snap_fit/dataset1", "sample_logs/tweeter_snap_fit/dataset1",
    "sample_logs/speaker_screwing/dataset1",
]


def _strip_timestamps(value):
    if isinstance(value, dict):
        return {k: _strip_timestamps(v) for k, v in value.items() if k not in TIMESTAMPS}
    return value


def _compare_or_update(path: Path, actual: dict) -> dict:
    if UPDATE:
        path.write_text(json.dumps(actual, indent=2, sort_keys=True) + "\n")
    return json.loads(path.read_text())


def test_shipped_model_is_what_the_documented_command_produces(tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)
    rebuilt = tmp_path / "model"
    fit_demo(rebuilt, Path("sample_logs/screwing/dataset1/demo.mcap"))
    train(rebuilt, read_labels("sample_logs/screwing/dataset1/labels.csv"))
    shipped = REPO / "sample_logs" / "model"
    names = sorted(str(p.relative_to(shipped)) for p in shipped.rglob("*") if p.is_file())
    assert names == sorted(str(p.relative_to(rebuilt)) for p in rebuilt.rglob("*")
                           if p.is_file())
    for name in names:
        if name == "manifest.json":
            a = _strip_timestamps(json.loads((shipped / name).read_text()))
            b = _strip_timestamps(json.loads((rebuilt / name).read_text()))
            assert a == b
        else:
            assert (shipped / name).read_bytes() == (rebuilt / name).read_bytes(), name
    assert json.loads((shipped / "manifest.json").read_text())["classifier"][
        "feature_kind"] == DEFAULT_FEATURE_KIND


def test_pinned_verdicts_of_sample_logs(monkeypatch):
    monkeypatch.chdir(REPO)
    assessor = load_assessor(Path("sample_logs/model"))
    actual = {}
    for result in assess_logs(assessor, GOLDEN_LOGS, jobs=1):
        assert not hasattr(result, "error"), result
        actual[result.log] = {"verdict": result.verdict, "p_success": result.p_success}
    expected = _compare_or_update(GOLDEN / "sample_verdicts.json", actual)
    assert {k: v["verdict"] for k, v in actual.items()} == \
        {k: v["verdict"] for k, v in expected.items()}
    for log, record in expected.items():
        assert actual[log]["p_success"] == pytest.approx(record["p_success"], abs=P_TOLERANCE), log


@pytest.fixture(scope="module")
def featurized():
    return [featurize(load_dataset(REPO / d), jobs=1) for d in FLOOR_DATASETS]


def test_accuracy_floors_per_task_and_protocol(featurized):
    scores = evaluate(featurized, protocols=("states", "demos"), methods=FEATURE_KINDS)
    actual = {f"{s.task}/{s.dataset}/{s.protocol}/{s.method}": round(s.accuracy, 4)
              for s in scores}
    floors = _compare_or_update(GOLDEN / "accuracy_floors.json", actual)
    assert set(actual) == set(floors)
    # Floors are today's measured values, less one run of the smallest split (1/20):
    # deterministic here, with room for another BLAS's rounding on a borderline run.
    below = {key: (actual[key], floor) for key, floor in floors.items()
             if actual[key] < floor - 0.05 - 1e-9}
    assert not below, f"accuracy below its floor (actual, floor): {below}"


def test_default_kind_beats_the_seed_feature_on_the_sample_tasks(featurized):
    scores = evaluate(featurized, protocols=("states",), methods=("paper", DEFAULT_FEATURE_KIND))
    mean = {m: np.mean([s.accuracy for s in scores if s.method == m])
            for m in ("paper", DEFAULT_FEATURE_KIND)}
    assert mean[DEFAULT_FEATURE_KIND] > mean["paper"]
