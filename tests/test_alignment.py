import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mapcli.alignment import align_run, dtw
from mapcli.runs import Run, RunMeta, Source

series = st.integers(1, 25).flatmap(
    lambda n: arrays(np.float64, (n, 3), elements=st.floats(-1, 1)))


@settings(max_examples=80, deadline=None)
@given(series, series)
def test_path_is_monotone_continuous_and_anchored(a, b):
    warp = dtw(a, b)
    path = warp.path
    assert tuple(path[0]) == (0, 0)
    assert tuple(path[-1]) == (len(a) - 1, len(b) - 1)
    steps = np.diff(path, axis=0)
    assert np.all((steps == [1, 0]).all(1) | (steps == [0, 1]).all(1) | (steps == [1, 1]).all(1))
    # The cost is the sum of the distances along the path.
    dist = np.linalg.norm(a[path[:, 0]] - b[path[:, 1]], axis=1).sum()
    assert np.isclose(warp.cost, dist, rtol=1e-9, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(series)
def test_identical_series_cost_zero(a):
    warp = dtw(a, a)
    assert warp.cost == 0.0


def test_dtw_matches_brute_force_minimum_on_small_case():
    a = np.array([[0.0], [1.0], [2.0], [3.0]])
    b = np.array([[0.0], [0.0], [1.0], [3.0], [3.0]])
    # Optimal: 0-0,0-1,1-2,2-3 (cost 1),3-4 -> total 1
    assert dtw(a, b).cost == 1.0


def plain_dtw(a, b):
    """DTW written out: distances from the (n, m, d) squares summed over their last axis,
    the accumulated cost row by row, the same tie rule on the way back."""
    dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))
    n, m = dist.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            acc[i, j] = dist[i - 1, j - 1] + min(acc[i - 1, j - 1], acc[i - 1, j],
                                                 acc[i, j - 1])
    i, j, steps = n, m, [(n - 1, m - 1)]
    while i > 1 or j > 1:
        _, i, j = min(((acc[i - 1, j - 1], i - 1, j - 1), (acc[i - 1, j], i - 1, j),
                       (acc[i, j - 1], i, j - 1)), key=lambda c: c[0])
        steps.append((i - 1, j - 1))
    return acc[n, m], np.array(steps[::-1])


wide_series = st.tuples(st.integers(1, 20), st.integers(1, 20), st.integers(1, 6)).flatmap(
    lambda s: st.tuples(arrays(np.float64, (s[0], s[2]), elements=st.floats(-1e3, 1e3)),
                        arrays(np.float64, (s[1], s[2]), elements=st.floats(-1e3, 1e3))))


@settings(max_examples=80, deadline=None)
@given(wide_series)
def test_dtw_is_the_plain_recurrence_bit_for_bit(pair):
    """The vectorised distances and anti-diagonals give the written-out DTW's cost and
    path exactly (models aligned by either have the same bytes), 1 to 6 dimensions
    (positions, and the DTW baseline's wrenches)."""
    a, b = pair
    cost, path = plain_dtw(a, b)
    warp = dtw(a, b)
    assert warp.cost == cost
    np.testing.assert_array_equal(warp.path, path)


def _run(t, position, wrench):
    n = len(t)
    return Run(t, position, np.tile([0.0, 0, 0, 1], (n, 1)), wrench,
               RunMeta(source=Source(path="p", sha256="x")))


def test_align_run_expresses_on_reference_steps_and_recovers_time_warp():
    n = 60
    s = np.linspace(0, 1, n)
    ref_pos = np.column_stack([np.zeros(n), np.zeros(n), 0.1 * (1 - s) ** 2])
    ref = _run(np.linspace(0, 3, n), ref_pos, np.column_stack([ref_pos[:, 2]] * 6))
    # Same path traversed with a different speed profile and more steps.
    m = 90
    u = np.linspace(0, 1, m) ** 1.5
    pos = np.column_stack([np.zeros(m), np.zeros(m), 0.1 * (1 - u) ** 2])
    run = _run(np.linspace(0, 5, m), pos, np.column_stack([pos[:, 2]] * 6))
    aligned = align_run(run, ref)
    assert aligned.n_steps == n
    np.testing.assert_array_equal(aligned.t, ref.t)
    np.testing.assert_allclose(aligned.position, ref_pos, atol=3e-3)
    np.testing.assert_allclose(np.linalg.norm(aligned.orientation, axis=1), 1.0)
    assert aligned.meta.alignment.own_steps == m
    assert aligned.meta.alignment.dtw_mean_cost_m < 3e-3
