"""Transient reasons: a run whose clicks (sudden drops) or sudden rises are unlike the good
runs' says so, without a time span; found on synthetic ranges, and through a real
station (logs from the real ROS 2 writer, fit-demo, train, assess, the CLI)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import REASON_KEYS, run_mapcli, station_env
from helpers.toy import snap_fit_arrays
from helpers.writers import write_ros2_log

from mapcli.errors import ModelError
from mapcli.reasons import (
    SpanReason,
    TransientRange,
    TransientReason,
    find_transient_reasons,
    ordered,
    transient_range,
)
from mapcli.runs import TRANSIENT_TOP

AXES2 = ("fz", "tz")


def good_range(n: int = 10) -> TransientRange:
    """Rises 0.5-0.9 (fz), 0.01-0.02 (tz); drops 0.88-1.36 (fz), 0.01-0.02 (tz)."""
    lo = np.array([[0.5, 0.01], [0.88, 0.01]])
    hi = np.array([[0.9, 0.02], [1.36, 0.02]])
    return TransientRange(AXES2, lo, hi, n)


def middle() -> np.ndarray:
    return np.array([[0.7, 0.015], [1.1, 0.015]])


def test_weak_clicks_are_one_reason_with_the_good_runs_range():
    run = middle()
    run[1, 0] = 0.40  # fz drops: well below 0.88 / (1.36 / 0.88) = 0.57
    (reason,) = find_transient_reasons(good_range(), run)
    assert (reason.kind, reason.axis, reason.change, reason.direction) == (
        "transient", "fz", "drop", "below")
    assert (reason.value, reason.good_min, reason.good_max) == (0.40, 0.88, 1.36)
    assert reason.severity == pytest.approx(0.88 / 0.40)
    assert reason.text == "Fz drops weaker than good runs (largest 0.4 vs 0.88-1.4 N)"
    assert reason.short == "Fz drops weak"
    assert reason.to_json() == {
        "kind": "transient", "axis": "fz", "direction": "below", "t_start_s": None,
        "t_end_s": None, "peak_sd": None, "peak": None, "change": "drop", "value": 0.4,
        "good_min": 0.88, "good_max": 1.36, "unit": "N", "text": reason.text}


def test_inside_or_within_the_margin_there_is_no_reason():
    assert find_transient_reasons(good_range(), middle()) == ()
    run = middle()
    run[1, 0] = 0.60   # below the range but within its own width (limit 0.57)
    run[0, 1] = 0.039  # above, within the width (limit 0.04)
    assert find_transient_reasons(good_range(), run) == ()
    run[0, 1] = 0.041
    (sharp,) = find_transient_reasons(good_range(), run)
    assert sharp.text == "Tz rises sharper than good runs (largest 0.041 vs 0.01-0.02 N·m)"


def test_the_farthest_outside_comes_first_and_a_run_without_drops_is_infinitely_far():
    run = middle()
    run[0, 0] = 3.0    # fz rises 3.3 x the top of the range
    run[1, 1] = 0.0    # tz: no drop at all
    first, second = find_transient_reasons(good_range(), run)
    assert (first.axis, first.change, first.severity) == ("tz", "drop", np.inf)
    assert (second.axis, second.change, second.direction) == ("fz", "rise", "above")
    assert second.short == "Fz rises sharp"


def test_a_range_of_few_good_runs_gives_no_reasons():
    run = middle()
    run[1, 0] = 0.1
    assert find_transient_reasons(good_range(n=7), run) == ()
    assert len(find_transient_reasons(good_range(n=7), run, min_good=7)) == 1


def test_a_range_of_equal_values_still_needs_a_factor_beyond_it():
    same = TransientRange(("fz",), np.array([[1.0], [1.0]]), np.array([[1.0], [1.0]]), 9)
    assert find_transient_reasons(same, np.array([[1.05], [0.95]])) == ()
    assert len(find_transient_reasons(same, np.array([[1.2], [0.8]]))) == 2


def test_the_range_is_the_min_and_max_and_survives_its_dict_and_damage_is_refused():
    values = np.array([[[0.5, 0.02], [1.0, 0.01]], [[0.9, 0.01], [0.88, 0.02]]])
    got = transient_range(values, AXES2)
    np.testing.assert_array_equal(got.lo, [[0.5, 0.01], [0.88, 0.01]])
    np.testing.assert_array_equal(got.hi, [[0.9, 0.02], [1.0, 0.02]])
    back = TransientRange.from_dict(got.to_dict())
    assert back.axes == AXES2 and back.n_success == 2
    np.testing.assert_array_equal(back.lo, got.lo)
    crossed = {**got.to_dict(), "lo": got.hi, "hi": got.lo}
    for damaged in (crossed, {**got.to_dict(), "lo": got.lo[:1]}, {"axes": ["fz"]}, "junk",
                    {**got.to_dict(), "axes": ["fz", "bogus"]}):
        with pytest.raises(ModelError, match="retrain"):
            TransientRange.from_dict(damaged)


def test_transient_reasons_come_before_spans_and_spans_keep_their_json_keys():
    span = SpanReason("tz", "below", 4.3, 5.1, -3.2, -0.41, 1.5)
    click = TransientReason("fz", "drop", "below", 0.4, 0.88, 1.36, 2.2)
    assert ordered((span,), (click,)) == (click, span)
    assert ordered((span,)) == (span,)
    assert span.to_json() == {
        "kind": "span", "axis": "tz", "direction": "below", "t_start_s": 4.3, "t_end_s": 5.1,
        "peak_sd": -3.2, "peak": -0.41, "unit": "N·m",
        "text": "Tz below the success band 4.3-5.1 s (peak 3.2 sd, -0.41 N·m)"}


# --- a real station: clicks built into logs, trained, assessed -------------------------

SLOPES = np.linspace(0.04, 0.06, 8)   # N per sample of the press, per good training run
CLICKS = np.linspace(2.2, 3.4, 8)     # N of each good training run's two clicks
WEAK = (0.8, 1.2, 1.5)                # the failed training runs' clicks
CLICK_AT = (300, 400)                 # wrench samples of the two clicks


def click_log(path: Path, *, slope: float, click: float, seed: int) -> Path:
    """A toy snap-fit's motion (:func:`snap_fit_arrays`) whose Fz is a press of ``slope``
    N per sample from sample 150 with two clicks of ``click`` N; the other axes are 0
    (not modelled). Its transients are exact: rises ``slope``, drops
    ``2 (click - slope) / 5``."""
    arrays = snap_fit_arrays(np.random.default_rng(seed), success=True)
    n = len(arrays["wrench"])
    fz = slope * np.clip(np.arange(n) - 150.0, 0.0, None)
    for at in CLICK_AT:
        fz[at:] -= click
    wrench = np.zeros((n, 6))
    wrench[:, 2] = fz
    return write_ros2_log(path, **{**arrays, "wrench": wrench})


def drops(slope: float, click: float) -> float:
    assert TRANSIENT_TOP == 5
    return 2 * (click - slope) / TRANSIENT_TOP


@pytest.fixture(scope="module")
def click_station(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from mapcli.ingest import IngestSettings
    from mapcli.labels import read_labels
    from mapcli.station import fit_demo, train

    root = tmp_path_factory.mktemp("clicks")
    click_log(root / "demo.mcap", slope=0.05, click=2.8, seed=100)
    rows = []
    for i, (slope, click) in enumerate(zip(SLOPES, CLICKS, strict=True)):
        click_log(root / f"good_{i}.mcap", slope=slope, click=click, seed=i)
        rows.append(f"good_{i}.mcap,success")
    for i, click in enumerate(WEAK):
        click_log(root / f"weak_{i}.mcap", slope=0.05, click=click, seed=50 + i)
        rows.append(f"weak_{i}.mcap,failure")
    (root / "labels.csv").write_text("log,label\n" + "\n".join(rows) + "\n")
    model = root / "model"
    fit_demo(model, root / "demo.mcap", settings=IngestSettings(samples=40), jobs=1)
    train(model, read_labels(root / "labels.csv"), kind="transient", jobs=1)
    return {"model": model,
            "good": click_log(root / "new_good.mcap", slope=0.05, click=2.8, seed=200),
            "weak": click_log(root / "new_weak.mcap", slope=0.05, click=1.0, seed=201)}


def test_a_run_with_weak_clicks_gets_the_transient_reason_with_the_right_numbers(
        click_station):
    from mapcli.station import load_assessor

    assessor = load_assessor(click_station["model"])
    assert assessor.demo.axes == ("fz",)
    weak = assessor.assess(click_station["weak"], jobs=1)
    first = weak.reasons[0]
    assert isinstance(first, TransientReason)
    good = [drops(s, c) for s, c in zip(SLOPES, CLICKS, strict=True)]
    assert (first.axis, first.change, first.direction) == ("fz", "drop", "below")
    assert first.value == pytest.approx(drops(0.05, 1.0), rel=1e-9)
    assert (first.good_min, first.good_max) == pytest.approx((min(good), max(good)), rel=1e-9)
    assert first.text == (f"Fz drops weaker than good runs (largest {drops(0.05, 1.0):.2g} "
                          f"vs {min(good):.2g}-{max(good):.2g} N)")
    assert [r for r in weak.reasons if isinstance(r, TransientReason)] == [first]  # rises ok
    normal = assessor.assess(click_station["good"], jobs=1)
    assert not [r for r in normal.reasons if isinstance(r, TransientReason)], normal.reasons


def test_json_and_table_carry_the_transient_reason(click_station):
    model, weak = click_station["model"], click_station["weak"]
    result = run_mapcli("assess", "-m", model, "--json", "-j", "1", weak)
    assert result.returncode == 1, result.stderr
    record = json.loads(result.stdout)
    assert record["verdict"] == "fail"
    (first, *rest) = record["reasons"]
    assert first["kind"] == "transient" and first["axis"] == "fz"
    assert all(set(r) == REASON_KEYS[r["kind"]] for r in record["reasons"])
    assert first["t_start_s"] is None and first["t_end_s"] is None
    assert first["change"] == "drop" and first["direction"] == "below"
    assert first["value"] == pytest.approx(drops(0.05, 1.0), rel=1e-3)
    assert all(r["kind"] == "conformity" or r["t_start_s"] <= r["t_end_s"] for r in rest)
    wide = {**station_env(), "COLUMNS": "250"}
    table = run_mapcli("assess", "-m", model, "-j", "1", weak, env=wide)
    n = len(rest)
    more = f" (and {n} more reason{'s' if n > 1 else ''})" if rest else ""
    assert f"Fz dropped more gently than any good run{more}" in table.stdout, table.stdout


def test_a_model_trained_before_the_ranges_were_stored_is_refused_with_retrain(
        click_station, tmp_path):
    from helpers.models import StoredClassifier

    from mapcli.station import load_assessor

    copy = StoredClassifier(click_station["model"], tmp_path / "old-model")
    old, payload, stored = copy.path, copy.payload, copy.store
    assert "transients" in payload and payload["transients"]["relative"] is True

    copy.without("transients")  # before they were kept
    with pytest.raises(ModelError, match="trained by an older mapcli: it holds no range of "
                                         "the good runs' rises and drops.*retrain"):
        load_assessor(old)
    stored({**payload, "transients": {**payload["transients"], "relative": False}})
    with pytest.raises(ModelError, match="in newtons, not relative to their demo.*retrain"):
        load_assessor(old)
    stored({**payload, "transients": {"axes": ["fz"], "lo": [[1.0]], "hi": [[1.0]],
                                      "n_success": 8}})
    with pytest.raises(ModelError, match="rises and drops .* damaged"):
        load_assessor(old)
    stored(payload)
    assert load_assessor(old).transient_range is not None   # the model as train wrote it


def test_the_report_frames_the_transient_reason_and_says_it_in_words(click_station):
    pytest.importorskip("matplotlib")
    from matplotlib.text import Text

    from mapcli.pictures import HIGHLIGHT_COLOUR, assessment_figure, assessment_view
    from mapcli.station import load_assessor

    assessor = load_assessor(click_station["model"])
    weak = assessor.assess(click_station["weak"], jobs=1)
    figure = assessment_figure(assessment_view(assessor, weak, threshold=0.5))
    words = [t.get_text() for t in figure.findobj(Text)]
    assert any(w.startswith(f"why: {weak.reasons[0].text}") for w in words), words
    assert "Fz drops weak (whole run)\nsample to sample, not drawn" in words
    assert any(w.startswith("(Fz drops weak: about the logged wrench's sample-to-sample")
               for w in words), words   # what the step means drawn cannot show
    (plot,) = [ax for ax in figure.axes if ax.axison and ax.get_title(loc="left") == "Fz (N)"]
    assert {s.get_edgecolor() for s in plot.spines.values()} == {
        tuple(int(HIGHLIGHT_COLOUR[i:i + 2], 16) / 255 for i in (1, 3, 5)) + (1.0,)}
    assert not _spans_shaded(plot), "a transient reason has no time span to shade"
    as_span = replace(weak, reasons=(SpanReason("fz", "above", 1.0, 1.5, 4.0, 2.0, 1.0),))
    figure = assessment_figure(assessment_view(assessor, as_span, threshold=0.5))
    (plot,) = [ax for ax in figure.axes if ax.axison and ax.get_title(loc="left") == "Fz (N)"]
    assert _spans_shaded(plot) == 1  # what the check above would have seen


def _spans_shaded(ax) -> int:  # type: ignore[no-untyped-def]
    from matplotlib.patches import Polygon, Rectangle

    return sum(isinstance(p, (Polygon, Rectangle)) and p.get_alpha() == 0.22
               for p in ax.patches)
