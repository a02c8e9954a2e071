"""The assessment picture agrees with itself: every sentence is true of what it draws.

On the synthetic sample logs, with the quickstart's station model (screwing dataset1,
rep_05-rep_20) and a station that labelled only its stripped screws (rep_13, rep_19):
rep_01 passes while briefly off its band on two axes, rep_02 fails with its torque
collapsing at 4.3 s, and rep_03 (a detached screw, a failure the stripped-only
classifier never saw) is failed for review by the checks although the classifier would
pass it. Then the words' rules on data built here.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from helpers.cli import run_mapcli
from helpers.pictures import (
    frame_colour,
    modelled,
    off_band_points,
    overlapping_texts,
    panel,
    reason_labels,
    sentences,
    strip_label,
)

pytest.importorskip("matplotlib")

from mapcli.picture_parts import (  # noqa: E402
    FAIL_COLOUR,
    FAILURE_COLOUR,
    HIGHLIGHT_COLOUR,
    MUTED_COLOUR,
    SUCCESS_COLOUR,
    UNLIKE_COLOUR,
    assessment_view,
)
from mapcli.picture_words import (  # noqa: E402
    axis_weights,
    band_sentence,
    decisive_reason,
    off_band_title,
    p_text,
    path_sentence,
    strip_word,
)
from mapcli.pictures import assessment_figure  # noqa: E402
from mapcli.reasons import DISPLAY, Band, SpanReason, TransientReason  # noqa: E402

DATASET = Path(__file__).resolve().parents[1] / "sample_logs" / "screwing" / "dataset1"


@pytest.fixture(scope="module")
def pictures(tmp_path_factory) -> dict[str, tuple]:
    """name -> (assessment, view, figure) for pass (rep_01), fail (rep_02, rep_03) and
    review (rep_03 against the stripped-only model)."""
    from mapcli.station import load_assessor

    if not (DATASET / "truth.csv").exists():
        pytest.skip("sample_logs/ not generated (mapcli simulate sample_logs --seed 0)")
    rows = list(csv.DictReader((DATASET / "truth.csv").open()))
    work = tmp_path_factory.mktemp("pictures")
    trained = [r for r in rows if r["log"] not in {f"rep_0{k}.mcap" for k in range(1, 5)}]
    models = {}
    for name, keep in (("station", lambda r: True),
                       ("stripped", lambda r: r["failure_mode"] in ("", "stripped"))):
        labels = work / f"{name}.csv"
        labels.write_text("log,label\n" + "".join(f"{DATASET / r['log']},{r['label']}\n"
                                                  for r in trained if keep(r)))
        model = work / name
        assert run_mapcli("fit-demo", DATASET / "demo.mcap", "-m", model, "-q").returncode == 0
        done = run_mapcli("train", labels, "-m", model, "-q", "-j", "1")
        assert done.returncode == 0, done.stderr
        models[name] = load_assessor(model)
    out = {}
    for name, model, log in (("pass", "station", "rep_01"), ("fail", "station", "rep_02"),
                             ("detached", "station", "rep_03"),
                             ("review", "stripped", "rep_03")):
        assessor = models[model]
        assessment = assessor.assess(DATASET / f"{log}.mcap", jobs=1)
        view = assessment_view(assessor, assessment, threshold=assessment.threshold)
        out[name] = (assessment, view, assessment_figure(view))
    return out


def test_the_sample_runs_are_what_these_tests_are_about(pictures):
    verdicts = {name: (a.verdict, a.guard) for name, (a, _, _) in pictures.items()}
    assert verdicts == {"pass": ("pass", None), "fail": ("fail", None),
                        "detached": ("fail", None), "review": ("fail", "clicks")}
    review = pictures["review"][0]
    assert review.p_classifier >= review.threshold > review.p_success
    assert any(r.kind == "conformity" for r in review.reasons)


@pytest.mark.parametrize("name", ["pass", "fail", "detached", "review"])
def test_the_band_sentence_says_what_the_panels_draw(pictures, name):
    a, view, figure = pictures[name]
    drawn = {axis: off_band_points(figure, axis, FAIL_COLOUR) for axis in modelled(figure)}
    said = sentences(figure)
    spans = {r.axis for r in a.reasons if r.kind == "span"}
    if any(drawn.values()):
        assert not any("inside the band on every axis" in s for s in said), said
    else:
        assert "the run stayed inside the band on every axis" in said
    brief = [DISPLAY[axis] for axis, n in drawn.items() if n and axis not in spans]
    assert (f"briefly off on {', '.join(brief)}" in " ".join(said)) == bool(brief), said
    for axis, n in drawn.items():  # and no panel says 0 % over dots it draws
        assert (panel(figure, axis).get_title(loc="right") == "off band 0%") == (n == 0)


def test_the_pass_does_not_claim_it_stayed_inside_the_band(pictures):
    a, _, figure = pictures["pass"]
    assert off_band_points(figure, "fx", FAIL_COLOUR) and off_band_points(figure, "ty",
                                                                           FAIL_COLOUR)
    assert not a.reasons
    assert ("no axis left its band for long enough to count as a reason "
            "(briefly off on Fx, Ty)") in sentences(figure)


@pytest.mark.parametrize("name", ["pass", "fail", "detached", "review"])
def test_the_first_reason_is_the_decisive_one_and_its_panel_is_framed(pictures, name):
    a, view, figure = pictures[name]
    said = sentences(figure)
    lead = decisive_reason(a, axis_weights(view.votes, a.feature_names))
    if lead is None:
        assert not any(s.startswith(("why:", "note:")) for s in said)
        assert all(frame_colour(figure, axis) is None for axis in modelled(figure))
        return
    assert said[1].startswith(f"{'note' if a.verdict == 'pass' else 'why'}: {lead.text}")
    assert frame_colour(figure, lead.axis) == HIGHLIGHT_COLOUR
    assert [axis for axis in modelled(figure)
            if frame_colour(figure, axis) == HIGHLIGHT_COLOUR] == [lead.axis]
    if a.guard == "clicks":  # the check's own reason, the one its review quotes
        assert a.review.startswith(lead.text) and lead.kind == "transient"


def test_the_torque_collapse_leads_rep_02(pictures):
    a, _, figure = pictures["fail"]
    assert a.guard is None and a.p_classifier < 0.5   # the classifier's own fail
    assert a.reasons[0].kind == "conformity"  # the check that also found it speaks first
    (collapse,) = [r for r in a.reasons if r.kind == "span" and r.axis == "tz"]
    assert 4.2 < collapse.t_start < 4.5
    assert sentences(figure)[1].startswith(f"why: {collapse.text}")
    assert reason_labels(figure, "tz")[0] == "Tz below the band 4.3-5.4 s"


def test_a_click_that_leads_says_the_plot_cannot_show_it(pictures):
    a, _, figure = pictures["review"]
    said = sentences(figure)
    assert a.guard == "clicks"                   # the detached screw's push never dropped
    assert said[1].startswith("why: Fz drops weaker than good runs")
    assert "sample-to-sample" in said[2] and "cannot" not in said[1]
    assert "step means drawn below" in said[2]
    assert reason_labels(figure, "fz")[0] == "Fz drops weak (whole run)\nsample to sample, " \
                                             "not drawn"


def test_the_review_fail_says_the_checks_failed_it_and_how_unlike_the_good_runs(pictures):
    a, _, figure = pictures["review"]
    said = sentences(figure)
    assert said[0].startswith("p(success) 0.000: FAIL, for review: the classifier alone "
                              "would pass it (its p 1.000")
    (unlike,) = [r for r in a.reasons if r.kind == "conformity"]
    assert unlike.text in said
    assert unlike.axis == "tz" and any("unlike good runs" in label
                                       for label in reason_labels(figure, "tz"))
    assert said[-1] == ("failed for review, not passed; if this is a good part, add it to "
                        "the training runs and retrain")


def test_an_unlike_axis_that_is_not_the_decisive_one_is_framed_in_its_own_colour(pictures):
    a, view, _ = pictures["fail"]
    (unlike,) = [r for r in a.reasons if r.kind == "conformity"]
    moved = replace(unlike, axis="fx", feature="fx level")
    figure = assessment_figure(replace(view, assessment=replace(
        a, reasons=tuple(moved if r is unlike else r for r in a.reasons))))
    assert frame_colour(figure, "fx") == UNLIKE_COLOUR
    assert reason_labels(figure, "fx") == ["Fx peak: unlike good runs"]
    assert frame_colour(figure, "tz") == HIGHLIGHT_COLOUR


@pytest.mark.parametrize("name", ["pass", "fail", "detached", "review"])
def test_no_strip_label_contradicts_the_verdict_without_its_qualifier(pictures, name):
    a, _, figure = pictures[name]
    passed = a.verdict == "pass"
    muted = []
    for axis in modelled(figure):
        text, colour = strip_label(figure, axis)
        if text.startswith("like good" if not passed else "like failed"):
            assert text.endswith("(a check decided)" if a.guard else "(taken alone)"), text
            assert colour == MUTED_COLOUR
            muted.append(DISPLAY[axis])
        elif text.startswith("like"):
            assert colour == (SUCCESS_COLOUR if passed else FAILURE_COLOUR)
            assert "\n" not in text
    grey = [s for s in sentences(figure) if s.startswith("grey labels: ")]
    assert bool(muted) == bool(grey)
    if muted:
        assert grey[0].startswith(f"grey labels: {', '.join(muted)} ")


def test_the_path_is_quoted_against_the_good_runs_or_left_out(pictures):
    a, view, figure = pictures["pass"]
    low, high = view.good_path_mm
    mm = 1e3 * view.dtw_mean_cost_m
    assert low < mm < high
    assert (f"path on average {mm:.3g} mm from the demo's (good runs {low:.3g}-{high:.3g} mm)"
            in sentences(figure))
    bare = assessment_figure(replace(view, good_path_mm=None))
    assert not any("mm" in s for s in sentences(bare))


@pytest.mark.parametrize("name", ["pass", "fail", "detached", "review"])
def test_no_text_overlaps_another_or_leaves_the_picture(pictures, name):
    assert overlapping_texts(pictures[name][2]) == []


def test_a_good_only_model_does_not_speak_of_its_classifier(pictures):
    a, view, _ = pictures["review"]
    good_only = replace(a, p_classifier=None, guard="conformity")
    labels = tuple("success" for _ in view.training.labels)
    figure = assessment_figure(replace(view, assessment=good_only, votes=view.votes * 0,
                                       training=replace(view.training, labels=labels)))
    said = sentences(figure)
    assert "classifier alone" not in said[0] and "a good-only model: no classifier" in said[0]
    assert said[1].startswith("why: unlike the good runs: ")
    for axis in modelled(figure):
        assert strip_label(figure, axis)[0] in ("within the\ngood runs", "beyond the\ngood runs")


# --- the rules, on data built here ---------------------------------------------------


def test_p_is_never_rounded_across_the_line():
    below = float(np.nextafter(0.5, 0.0))
    assert p_text(below, 0.5, 2) == "<0.50" and p_text(below, 0.5, 3) == "<0.500"
    assert p_text(0.5, 0.5, 2) == "0.50" and p_text(0.0001, 0.5, 3) == "0.000"
    assert p_text(0.554, 0.5545, 2) == "0.55" and p_text(0.5549, 0.5545, 2) == "≥0.55"
    assert off_band_title(0.003) == "off band <1%" and off_band_title(0.0) == "off band 0%"
    assert path_sentence(44.0, None) == "" and path_sentence(None, (1.0, 2.0)) == ""


def _band() -> Band:
    t = np.linspace(0.0, 1.0, 20)
    return Band(t, np.zeros((20, 2)), np.ones((20, 2)), ("fz", "tz"))


def test_the_band_sentence_counts_what_is_long_enough_and_names_what_is_brief():
    band, run = _band(), np.zeros((20, 2))
    assert band_sentence(band, run) == ("the run stayed inside the band on every axis", ())
    run[5, 1] = 4.0  # one step off Tz: drawn, too short to count
    assert band_sentence(band, run) == ("no axis left its band for long enough to count as a "
                                        "reason (briefly off on Tz)", ("tz",))
    run[10:16, 0] = -5.0  # six steps below on Fz: a reason
    assert band_sentence(band, run) == ("left its band long enough to count on Fz; briefly "
                                        "off on Tz", ("tz",))


def test_the_decisive_reason_is_the_checks_or_on_the_axis_weighing_most_against():
    click = TransientReason("fz", "drop", "below", 0.1, 0.8, 1.2, 8.0)
    span_tz = SpanReason("tz", "below", 4.3, 5.4, -5.0, -0.2, 2.0)
    span_fz = SpanReason("fz", "above", 1.0, 1.2, 4.0, 3.0, 9.0)
    unlike = SimpleNamespace(kind="conformity", axis="", text="unlike the good runs: took 9 s")
    reasons = (click, unlike, span_fz, span_tz)
    weights = axis_weights([-1.0, -20.0, -3.0, 0.5], ["fz", "tz", "fz drop", "tz drop"])
    assert weights == {"fz": -4.0, "tz": -19.5}
    assess = SimpleNamespace(reasons=reasons, guard=None, review=None)
    assert decisive_reason(assess, weights) is span_tz
    assert decisive_reason(replace_ns(assess, guard="conformity"), weights) is unlike
    clicked = replace_ns(assess, guard="clicks", review=f"{click.text}: failed for review")
    assert decisive_reason(clicked, weights) is click
    assert decisive_reason(replace_ns(assess, guard="rate"), weights) is None
    assert decisive_reason(replace_ns(assess, reasons=(click, span_fz)), {"fz": -1.0}) is span_fz


def test_a_strip_says_which_class_its_value_looks_like_and_qualifies_a_disagreement():
    assert strip_word(2.0, True, good_only=False, guard=None).text == "like good"
    assert strip_word(-2.0, True, good_only=False, guard=None) == strip_word(
        -2.0, True, good_only=False, guard=None)
    word = strip_word(-2.0, True, good_only=False, guard=None)
    assert (word.text, word.note, word.tone) == ("like failed", "taken alone", "muted")
    word = strip_word(2.0, False, good_only=False, guard="clicks")
    assert (word.text, word.note, word.tone) == ("like good", "a check decided", "muted")
    assert strip_word(0.01, False, good_only=False, guard=None).text == "no lean"
    word = strip_word(0.0, False, good_only=True, guard="conformity", value=3.0,
                      good=np.array([1.0, 2.0]))
    assert word.text == "beyond the\ngood runs"


def replace_ns(ns: SimpleNamespace, **changes) -> SimpleNamespace:
    return SimpleNamespace(**{**vars(ns), **changes})
