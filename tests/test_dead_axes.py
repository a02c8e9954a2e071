"""A 3-axis force sensor: torques published as exactly 0, through the real CLI.

The demo's constant axes are not modelled; runs are assessed on the live axes; a run in
which a live axis of the demo goes dead is a sensor fault (exit 2), not a verdict.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import joblib
import numpy as np
import pytest
from helpers.cli import run_mapcli
from helpers.png import assert_station_picture
from helpers.toy import snap_fit_arrays
from helpers.writers import write_ros2_log

LIVE = ["fx", "fy", "fz"]
# the default kind (transient): per live axis its residual, then the rises, then the drops
FEATURES = [*LIVE, *(f"{a} rise" for a in LIVE), *(f"{a} drop" for a in LIVE)]
AXES_LINE = "fx fy fz (tx ty tz constant in the demo, not modelled)"
SAMPLES = "40"


# --- the library rules the CLI relies on ---------------------------------------


def test_what_counts_as_constant() -> None:
    from mapcli.model.axes import is_constant, live_axes

    n = 40
    rng = np.random.default_rng(0)
    assert is_constant(np.zeros(n))
    assert is_constant(3.0 + rng.uniform(-1e-9, 1e-9, n))  # resampling rounding at |w0| = 3
    assert is_constant(rng.uniform(-1e-10, 1e-10, n))
    assert not is_constant(rng.uniform(-1e-6, 1e-6, n))     # a millionth of a newton is signal
    assert not is_constant(np.r_[np.zeros(n - 1), 0.01])     # one step is enough
    assert not is_constant(np.r_[np.zeros(n - 1), np.nan])   # left to the non-finite check
    wrench = np.zeros((n, 6))
    wrench[:, [0, 2]] = rng.normal(0, 1, (n, 2))
    assert live_axes(wrench) == ("fx", "fz")
    from mapcli.errors import FitError

    with pytest.raises(FitError, match=r"every wrench axis is constant \(fx 0.0 fy 0.0"):
        live_axes(np.zeros((n, 6)))


def test_a_fit_of_the_live_axes_keeps_their_gps_bit_identical() -> None:
    from mapcli.errors import FitError
    from mapcli.model.gp import WrenchModel
    from mapcli.model.kernel import InputScaling

    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 2.0, 30)
    position = np.column_stack([np.sin(t), np.cos(t), t]) * 0.05
    q = np.tile([0.0, 0.0, 0.0, 1.0], (30, 1))
    wrench = np.column_stack([np.sin(3 * t + k) + rng.normal(0, 0.05, 30) for k in range(6)])
    scaling = InputScaling.from_demo(t, position)
    full = WrenchModel.fit(t, position, q, wrench, scaling, jobs=1)
    some = WrenchModel.fit(t, position, q, wrench, scaling, jobs=1, axes=("fy", "tz"))
    assert some.axis_names == ("fy", "tz")
    assert some.axes == (full.axes[1], full.axes[5])
    assert np.array_equal(some.wrench, wrench[:, [1, 5]])
    with pytest.raises(FitError, match="not a non-empty subsequence"):
        WrenchModel.fit(t, position, q, wrench, scaling, axes=("tz", "fx"))


# --- through the CLI ------------------------------------------------------------


def one_error_line(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    return lines[0]


def force_only(arrays: dict, *, zero: tuple[int, ...] = (3, 4, 5)) -> dict:
    """The same log as a 3-axis sensor would publish it: the ``zero`` columns exactly 0."""
    wrench = np.array(arrays["wrench"], dtype=float)
    wrench[:, list(zero)] = 0.0
    return {**arrays, "wrench": wrench}


def tree(model: Path) -> dict[str, bytes]:
    return {str(p.relative_to(model)): p.read_bytes() for p in sorted(model.rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """demo, 6 labelled runs, 2 held-out runs, and faulty runs; torques all exactly 0."""
    root = tmp_path_factory.mktemp("force3")
    rng = np.random.default_rng(3)
    write_ros2_log(root / "demo.mcap",
                   **force_only(snap_fit_arrays(rng, success=True, duration_s=2.5)))
    rows = []
    for i, label in enumerate(["success", "failure"] * 3):
        name = f"rep_{i + 1:02d}.mcap"
        write_ros2_log(root / name, **force_only(snap_fit_arrays(rng, success=label == "success")))
        rows.append(f"{name},{label}")
    (root / "labels.csv").write_text("log,label\n" + "\n".join(rows) + "\n")
    write_ros2_log(root / "new_ok.mcap", **force_only(snap_fit_arrays(rng, success=True)))
    write_ros2_log(root / "new_bad.mcap", **force_only(snap_fit_arrays(rng, success=False)))
    # fz dead: a success-like run whose normal-force channel reads exactly 0.
    write_ros2_log(root / "fz_dead.mcap",
                   **force_only(snap_fit_arrays(rng, success=True), zero=(2, 3, 4, 5)))
    # The full six-axis wrench of a success: tx ty tz carry signal the demo did not have.
    write_ros2_log(root / "six_axis.mcap", **snap_fit_arrays(rng, success=True))
    write_ros2_log(root / "all_dead.mcap",
                   **force_only(snap_fit_arrays(rng, success=True), zero=tuple(range(6))))
    return root


@pytest.fixture(scope="module")
def model(logs: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("m3") / "model"
    fit = run_mapcli("fit-demo", logs / "demo.mcap", "-m", out, "--samples", SAMPLES, "--jobs", 1)
    assert fit.returncode == 0, fit.stderr
    assert f"axes: {AXES_LINE}" in fit.stdout
    rows = [line.split()[0] for line in fit.stdout.splitlines()[2:]
            if line.split() and line.split()[0] in ("fx", "fy", "fz", "tx", "ty", "tz")]
    assert rows == LIVE  # the GP table lists the modelled axes only
    trained = run_mapcli("train", logs / "labels.csv", "-m", out, "--jobs", 1)
    assert trained.returncode == 0, trained.stderr
    assert "leave-one-out accuracy" in trained.stdout
    return out


def test_fit_demo_records_the_live_axes(model: Path) -> None:
    manifest = json.loads((model / "manifest.json").read_text())
    assert manifest["demos"]["default"]["axes"] == LIVE
    payload = joblib.load(model / "demos" / "default" / "wrench_model.joblib")
    assert [gp["axis"] for gp in payload["axes"]] == LIVE
    classifier = joblib.load(model / "classifier.joblib")
    assert classifier["axes"] == LIVE
    assert classifier["feature_kind"] == "transient"
    assert np.asarray(classifier["features"]).shape == (6, len(FEATURES))
    assert np.asarray(classifier["naive_bayes"]["theta"]).shape == (2, len(FEATURES))


def test_info_names_the_modelled_axes(model: Path) -> None:
    info = run_mapcli("info", model)
    assert info.returncode == 0, info.stderr
    assert f"axes         {AXES_LINE}" in info.stdout


def test_assess_gives_verdicts_on_the_live_axes(model: Path, logs: Path) -> None:
    ok = run_mapcli("assess", "-m", model, "--json", logs / "new_ok.mcap")
    assert ok.returncode == 0, ok.stderr
    record = json.loads(ok.stdout)
    assert record["verdict"] == "pass" and record["p_success"] >= 0.5
    assert list(record["features"]) == FEATURES
    assert record["warnings"] == []
    bad = run_mapcli("assess", "-m", model, "--json", logs / "new_bad.mcap")
    assert bad.returncode == 1, bad.stderr
    assert json.loads(bad.stdout)["verdict"] == "fail"


def test_the_table_shows_only_the_live_axes(model: Path, logs: Path) -> None:
    result = run_mapcli("assess", "-m", model, logs / "new_ok.mcap")
    assert result.returncode == 0, result.stderr
    header = next(line for line in result.stdout.splitlines() if "verdict" in line)
    cells = [c for c in header.replace("┃", " ").replace("│", " ").split()]
    assert cells[cells.index("p(success)") + 1:] == [*LIVE, "why", "time", "s"]


def test_a_run_whose_live_axis_is_dead_is_a_sensor_fault(model: Path, logs: Path) -> None:
    log = logs / "fz_dead.mcap"
    line = one_error_line(run_mapcli("assess", "-m", model, log))
    assert line == (f"Error: {log}: wrench axis fz is constant (0.0) in this run but "
                    "carried signal in the demo: check the force/torque sensor")
    batch = run_mapcli("assess", "-m", model, "--json", logs / "new_ok.mcap", log)
    assert batch.returncode == 2
    records = [json.loads(x) for x in batch.stdout.splitlines()]
    assert records[0]["verdict"] == "pass" and set(records[1]) == {"log", "error"}


def test_train_refuses_a_sensor_fault_and_leaves_the_model(model: Path, logs: Path,
                                                           tmp_path: Path) -> None:
    copy = tmp_path / "model"
    shutil.copytree(model, copy)
    before = tree(copy)
    labels = tmp_path / "labels.csv"
    labels.write_text((logs / "labels.csv").read_text().replace("rep_", f"{logs}/rep_")
                      + f"{logs}/fz_dead.mcap,success\n")
    line = one_error_line(run_mapcli("train", labels, "-m", copy, "--jobs", 1))
    assert "fz_dead.mcap: wrench axis fz is constant (0.0) in this run" in line
    assert tree(copy) == before


def test_a_run_with_signal_on_an_unmodelled_axis_is_assessed_with_a_note(
        model: Path, logs: Path) -> None:
    result = run_mapcli("assess", "-m", model, "--json", logs / "six_axis.mcap")
    assert result.returncode == 0, result.stderr
    record = json.loads(result.stdout)
    assert record["verdict"] == "pass" and list(record["features"]) == FEATURES
    assert record["warnings"] == ["wrench axes tx ty tz carry signal in this run but were "
                                  "constant in the demo: not assessed"]


def test_a_demo_with_no_live_axis_is_refused(logs: Path, tmp_path: Path) -> None:
    out = tmp_path / "model"
    line = one_error_line(run_mapcli("fit-demo", logs / "all_dead.mcap", "-m", out,
                                     "--samples", SAMPLES))
    assert line.startswith(f"Error: {logs / 'all_dead.mcap'}: every wrench axis is constant")
    assert "fx 0.0" in line and "tz 0.0" in line
    assert not out.exists()


def test_one_classifier_needs_the_same_axes_for_every_demo(model: Path, logs: Path,
                                                           tmp_path: Path) -> None:
    copy = tmp_path / "model"
    shutil.copytree(model, copy)
    six = run_mapcli("fit-demo", logs / "six_axis.mcap", "-m", copy, "--name", "six",
                     "--samples", SAMPLES, "--jobs", 1)
    assert six.returncode == 0, six.stderr
    assert "axes:" not in six.stdout  # nothing to say about a six-axis demo
    info = run_mapcli("info", copy)
    assert "axes         fx fy fz tx ty tz\n" in info.stdout
    before = tree(copy)
    labels = tmp_path / "labels.csv"
    labels.write_text("log,label,demo\n"
                      f"{logs}/rep_01.mcap,success,default\n"
                      f"{logs}/rep_02.mcap,failure,default\n"
                      f"{logs}/rep_03.mcap,success,six\n"
                      f"{logs}/rep_04.mcap,failure,six\n")
    line = one_error_line(run_mapcli("train", labels, "-m", copy, "--jobs", 1))
    assert "demo 'six' models wrench axes fx fy fz tx ty tz but demo 'default' models " \
           "fx fy fz" in line
    assert tree(copy) == before
    # The 3-axis classifier is not applied to the six-axis demo either.
    line = one_error_line(run_mapcli("assess", "-m", copy, "--demo", "six", logs / "new_ok.mcap"))
    assert "trained on wrench axes fx fy fz but demo 'six' models fx fy fz tx ty tz" in line


def test_a_six_axis_model_records_no_axes_and_says_all_six(toy_model: Path) -> None:
    manifest = json.loads((toy_model / "manifest.json").read_text())
    assert "axes" not in manifest["demos"]["default"]
    info = run_mapcli("info", toy_model)
    assert "axes         fx fy fz tx ty tz\n" in info.stdout


def test_report_pictures_of_a_three_axis_model(model: Path, logs: Path, tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from mapcli.pictures import assessment_view, training_set
    from mapcli.station import load_assessor

    pictures = tmp_path / "pictures"
    result = run_mapcli("assess", "-m", model, "--report", pictures, logs / "new_ok.mcap",
                        logs / "fz_dead.mcap")
    assert result.returncode == 2, result.stderr  # the fz-dead log: an ERROR picture
    assert_station_picture(pictures / "new_ok.png")
    assert_station_picture(pictures / "fz_dead.png")
    copy = tmp_path / "model"
    shutil.copytree(model, copy)
    trained = run_mapcli("train", logs / "labels.csv", "-m", copy, "--jobs", 1,
                         "--report", pictures)
    assert trained.returncode == 0, trained.stderr
    assert_station_picture(pictures / "train.png")
    # What the assessment picture draws: the three modelled axes, the run's among them.
    assessor = load_assessor(model)
    assessment = assessor.assess(logs / "new_ok.mcap", jobs=1)
    view = assessment_view(assessor, assessment, threshold=0.5)
    assert view.band.axes == tuple(LIVE) and view.band.mean.shape == (int(SAMPLES), 3)
    assert view.run_wrench.shape == (int(SAMPLES), 3) and view.votes.shape == (len(FEATURES),)
    assert training_set(model).axes == tuple(LIVE)
