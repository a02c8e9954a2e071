"""Reasons: where a run left its band, found on synthetic bands, and carried by the real CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import run_mapcli, station_env

from mapcli.model.axes import AXES
from mapcli.reasons import Band, find_reasons

REPO = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).parent / "golden"
DT = 0.05  # s per step of the synthetic band
N = 100
AXIS_NAMES = ("fz", "tz")


def flat_band(sd: float = 0.1) -> Band:
    """Two axes, mean 0 and constant sd, no floor; t = 0, DT, ... (N steps)."""
    t = np.arange(N) * DT
    return Band(t, np.zeros((N, 2)), np.full((N, 2), sd), AXIS_NAMES)


def inside(band: Band) -> np.ndarray:
    """A wrench (N, 2) well inside the band (within 1 sd), not constant."""
    return 0.9 * band.sd * np.sin(np.arange(N) / 3.0)[:, None]


def test_a_stretch_below_on_one_axis_is_one_reason_with_its_times():
    band = flat_band()
    wrench = inside(band)
    wrench[40:61, 1] = -0.5  # tz: 5 sd below from t = 2.0 s to 3.0 s
    (reason,) = find_reasons(band, wrench, z=3.0, min_steps=3)
    assert (reason.axis, reason.direction) == ("tz", "below")
    assert reason.t_start == pytest.approx(2.0, abs=DT)
    assert reason.t_end == pytest.approx(3.0, abs=DT)
    assert reason.peak_sd == pytest.approx(-5.0)
    assert reason.peak == pytest.approx(-0.5)
    assert reason.text == "Tz below the success band 2.0-3.0 s (peak 5.0 sd, -0.5 N·m)"
    assert reason.short == "Tz low 2.0-3.0 s"


def test_inside_the_band_there_is_no_reason():
    band = flat_band()
    assert find_reasons(band, inside(band), z=3.0, min_steps=3) == ()
    assert find_reasons(band, inside(band), z=0.5, min_steps=3) != ()  # the threshold counts


def test_a_short_blip_is_ignored():
    band = flat_band()
    wrench = inside(band)
    wrench[50, 0] = 2.0  # one step, 20 sd above
    wrench[70:72, 0] = 2.0  # two steps
    assert find_reasons(band, wrench, z=3.0, min_steps=3) == ()
    (long_enough,) = find_reasons(band, wrench, z=3.0, min_steps=2)
    assert long_enough.t_start == pytest.approx(70 * DT)


def test_two_stretches_one_step_apart_are_merged_two_steps_apart_are_not():
    band = flat_band()
    wrench = inside(band)
    wrench[20:30, 0] = 0.6
    wrench[31:40, 0] = 0.6  # a one-step gap at step 30
    (merged,) = find_reasons(band, wrench, z=3.0, min_steps=3)
    assert (merged.axis, merged.direction) == ("fz", "above")
    assert (merged.t_start, merged.t_end) == pytest.approx((20 * DT, 39 * DT))
    wrench[31, 0] = 0.0  # now two steps apart
    assert len(find_reasons(band, wrench, z=3.0, min_steps=3)) == 2


def test_reasons_are_ordered_by_severity():
    band = flat_band()
    wrench = inside(band)
    wrench[10:15, 0] = 0.5    # fz: short and shallow
    wrench[30:60, 1] = -0.8   # tz: long and deep
    wrench[70:80, 0] = -0.9   # fz below: short but deep
    reasons = find_reasons(band, wrench, z=3.0, min_steps=3)
    assert [(r.axis, r.direction) for r in reasons] == [("tz", "below"), ("fz", "below"),
                                                        ("fz", "above")]
    severities = [r.severity for r in reasons]
    assert severities == sorted(severities, reverse=True) and severities[-1] > 0


def test_the_floor_keeps_noise_sized_offsets_in_a_tight_band_quiet():
    band = flat_band(sd=0.001)
    wrench = np.zeros((N, 2))
    wrench[20:40, 0] = 0.01  # 10 sd, but tiny
    assert len(find_reasons(band, wrench)) == 1
    floored = Band(band.t, band.mean, band.sd, band.axes, floor=np.array([0.05, 0.05]))
    assert find_reasons(floored, wrench) == ()


# --- through the real CLI, on the shipped model and a held-out failed run -------


def test_a_failed_held_out_run_says_why_in_json_and_table():
    pinned = json.loads((GOLDEN / "sample_verdicts.json").read_text())
    failed = next(log for log, r in pinned.items()
                  if r["label"] == "failure" and r["verdict"] == "fail")
    model = REPO / "sample_logs" / "model"
    result = run_mapcli("assess", "-m", model, "--json", "-j", "1", failed, cwd=REPO)
    assert result.returncode == 1, result.stderr
    record = json.loads(result.stdout)
    assert record["verdict"] == "fail"
    reasons = record["reasons"]
    assert reasons, record
    modelled = json.loads((model / "manifest.json").read_text())["demos"]["default"].get(
        "axes") or list(AXES)
    assert {r["axis"] for r in reasons if r["kind"] != "conformity"} <= set(modelled)
    for r in reasons:
        assert r["direction"] in ("above", "below")
        if r["kind"] == "conformity":  # unlike the good runs (tests/test_conformity.py)
            assert abs(r["z"]) > r["limit"] and r["text"].startswith("unlike the good runs: ")
            assert (r["value"] > r["good_max"]) == (r["direction"] == "above")
            continue
        if r["kind"] == "transient":  # no time span (tests/test_transient_reasons.py)
            assert r["t_start_s"] is None and r["peak_sd"] is None
            assert r["change"] in ("rise", "drop")
            assert (r["value"] > r["good_max"]) == (r["direction"] == "above")
            assert r["text"].startswith(r["axis"].capitalize() + " " + r["change"])
            continue
        assert r["kind"] == "span"
        assert r["t_start_s"] <= r["t_end_s"]
        assert (r["peak_sd"] > 0) == (r["direction"] == "above")
        assert r["text"].startswith(r["axis"].capitalize() + " " + r["direction"])
    wide = {**station_env(), "COLUMNS": "250"}  # one table row per log, nothing folded
    table = run_mapcli("assess", "-m", model, "-j", "1", failed, cwd=REPO, env=wide)
    assert table.returncode == 1, table.stderr
    first = reasons[0]
    if first["kind"] == "conformity":  # its own sentence, in the operator's units
        assert first["text"] in table.stdout
        return
    if first["kind"] == "transient":
        verb = "rose" if first["change"] == "rise" else "dropped"
        manner = "sharply" if first["direction"] == "above" else "gently"
        assert (f"{first['axis'].capitalize()} {verb} more {manner} than any good run"
                in table.stdout)
        return
    assert (f"{first['axis'].capitalize()} was {first['direction']} the success band from "
            f"{first['t_start_s']:.1f} to " in table.stdout)


def test_the_why_cell_of_a_fail_without_reasons_says_who_decided() -> None:
    """A FAIL with no band or click reason is not 'in band': the guard's (review) or the
    classifier's call, said so; a PASS shows nothing."""
    from types import SimpleNamespace

    from mapcli.assess_table import why_text

    def result(verdict: str, review: str | None = None) -> SimpleNamespace:
        return SimpleNamespace(verdict=verdict, reasons=(), review=review)

    assert why_text(result("fail")) == "no clear reason: the classifier weighed the whole run"
    assert why_text(result("fail", review="unlike every training run (...)")) == \
        "unlike the good runs: failed for review"
    assert why_text(result("pass")) == ""
