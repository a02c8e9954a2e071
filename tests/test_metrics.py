"""Verdict statistics: Wilson intervals against scipy's binomial test, rates by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import binomtest

from mapcli.metrics import verdict_stats, wilson_interval


@pytest.mark.parametrize(("k", "n"), [(0, 15), (13, 15), (15, 15), (7, 20), (39, 40)])
def test_wilson_interval_matches_scipy(k: int, n: int) -> None:
    expected = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    low, high = wilson_interval(k, n)
    assert low == pytest.approx(expected.low, abs=1e-12)
    assert high == pytest.approx(expected.high, abs=1e-12)
    assert 0.0 <= low <= k / n <= high <= 1.0


def test_wilson_interval_of_nothing_is_nan() -> None:
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_rates_follow_their_definitions() -> None:
    labels = ["success"] * 6 + ["failure"] * 4
    #          4 pass, 2 fail              1 pass (escape), 3 fail
    p = np.array([0.9, 0.8, 0.7, 0.6, 0.2, 0.1, 0.55, 0.3, 0.2, 0.0])
    stats = verdict_stats(labels, p)
    assert stats.confusion.tolist() == [[4, 2], [1, 3]]
    assert stats.accuracy == pytest.approx(0.7)
    assert stats.escape_rate == pytest.approx(1 / 4)
    assert stats.false_reject_rate == pytest.approx(2 / 6)
    assert stats.balanced_accuracy == pytest.approx(0.5 * (4 / 6 + 3 / 4))
    y = np.array([1.0] * 6 + [0.0] * 4)
    assert stats.brier == pytest.approx(float(np.mean((p - y) ** 2)))
    assert (stats.correct, stats.escapes, stats.false_rejects) == (7, 1, 2)


def test_always_pass_has_balanced_accuracy_one_half_and_every_escape() -> None:
    labels = ["success"] * 13 + ["failure"] * 2
    stats = verdict_stats(labels, np.ones(15), probabilistic=False)
    assert stats.accuracy == pytest.approx(13 / 15)
    assert stats.balanced_accuracy == pytest.approx(0.5)
    assert stats.escape_rate == 1.0
    assert math.isnan(stats.brier)
    assert stats.to_json()["brier"] is None


def test_threshold_moves_verdicts() -> None:
    labels = ["success", "failure"]
    assert verdict_stats(labels, np.array([0.6, 0.4]), threshold=0.5).accuracy == 1.0
    assert verdict_stats(labels, np.array([0.6, 0.4]), threshold=0.3).escape_rate == 1.0


def test_a_class_that_is_absent_has_no_rate() -> None:
    stats = verdict_stats(["success", "success"], np.array([1.0, 0.0]))
    assert math.isnan(stats.escape_rate)
    assert stats.balanced_accuracy == pytest.approx(0.5)


def test_reliability_bins_hold_their_runs_mean_p_and_success_share() -> None:
    from mapcli.metrics import reliability, wilson_interval

    p = np.array([0.0, 0.05, 0.1, 0.5, 0.55, 0.99, 1.0, 1.0])
    labels = ["failure", "failure", "success", "failure", "success", "success", "success",
              "failure"]
    table = reliability(labels, p, bins=5)
    assert [(b.low, b.high, b.n) for b in table] == [(0.0, 0.2, 3), (0.4, 0.6, 2),
                                                     (0.8, 1.0, 3)]   # empty bins left out
    first, middle, last = table
    assert first.mean_p == pytest.approx(0.05) and first.success_share == pytest.approx(1 / 3)
    assert middle.success_share == 0.5
    assert last.mean_p == pytest.approx(0.99 / 3 + 2 / 3)           # p = 1 is in the last bin
    assert last.success_share == pytest.approx(2 / 3)
    assert (last.share_low, last.share_high) == wilson_interval(2, 3)
    assert sum(b.n for b in table) == len(p)
    with pytest.raises(ValueError, match="3 predictions for 2 labels"):
        reliability(["success", "failure"], np.zeros(3))

