"""The two baselines mapcli is compared with (``mapcli.baselines``), on small aligned runs.

Runs are built here: a snap-fit whose force along z rises, then drops at the
click (success), or rises and stays (a jam: failure), with a lateral force that
is small on a success and large on a jam. Wrenches are (N, 6): fx, fy, fz, tx,
ty, tz over N aligned steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from mapcli.baselines import DtwNearestNeighbour, EnvelopeCheck
from mapcli.labels import FAILURE, SUCCESS

N = 60
FZ = 2  # the column of the force along the tool


def snap_fit(rng: np.random.Generator, *, success: bool, n: int = N,
             noise: float = 0.02) -> np.ndarray:
    """One run's wrench (n, 6): contact from 30 % to 70 % of the run, then a click or a jam."""
    t = np.linspace(0.0, 1.0, n)
    contact = np.clip((t - 0.3) / 0.4, 0.0, 1.0)
    fz = 20.0 * contact
    if success:
        fz = np.where(t > 0.7, 3.0, fz)  # the click: the force drops
    lateral = (0.5 if success else 4.0) * contact
    wrench = np.column_stack([lateral, 0.3 * lateral, fz, 0.02 * fz, 0.05 * lateral,
                              0.01 * fz])
    return wrench + rng.normal(0.0, noise, wrench.shape)


def training_set(seed: int = 0, *, n_success: int = 5,
                 n_failure: int = 3) -> tuple[np.ndarray, list[str]]:
    rng = np.random.default_rng(seed)
    runs = [snap_fit(rng, success=True) for _ in range(n_success)]
    runs += [snap_fit(rng, success=False) for _ in range(n_failure)]
    return np.stack(runs), [SUCCESS] * n_success + [FAILURE] * n_failure


def delayed(wrench: np.ndarray, steps: int) -> np.ndarray:
    """The same run ``steps`` samples later (the first sample held), same length."""
    return np.concatenate([np.repeat(wrench[:1], steps, axis=0), wrench[:len(wrench) - steps]])


# --------------------------------------------------------------------------- envelope


def test_envelope_passes_the_training_successes_and_fails_the_jams() -> None:
    wrenches, labels = training_set()
    check = EnvelopeCheck.fit(wrenches, labels)
    assert check.lower.shape == check.upper.shape == (N, 6) and check.scale.shape == (6,)
    assert np.all(check.lower <= check.upper)
    assert check.predict(wrenches).tolist() == [label == SUCCESS for label in labels]


def test_a_success_inside_the_envelope_passes() -> None:
    wrenches, labels = training_set()
    check = EnvelopeCheck.fit(wrenches, labels)
    between = 0.5 * (wrenches[0] + wrenches[1])  # inside the per-step min/max of the successes
    assert check.score(between) == 0.0
    fresh = snap_fit(np.random.default_rng(99), success=True)  # a new success, new noise
    assert check.predict(np.stack([between, fresh])).tolist() == [True, True]
    assert check.predict(snap_fit(np.random.default_rng(98), success=False)[None]).tolist() \
        == [False]


def test_an_excursion_is_scored_at_its_own_sample() -> None:
    wrenches, labels = training_set()
    check = EnvelopeCheck.fit(wrenches, labels)
    assert check.margin > 1.0
    top = 40  # contact phase: the band sits high
    quiet = 10  # before contact: the band sits near zero
    value = float(check.upper[top, FZ])
    base = 0.5 * (wrenches[0] + wrenches[1])
    at_top, at_quiet = base.copy(), base.copy()
    at_top[top, FZ] = value  # the band's own top at that step: inside
    at_quiet[quiet, FZ] = value  # the same force where the band is low: far outside
    assert check.score(at_top) == 0.0
    expected = (value - check.upper[quiet, FZ]) / check.scale[FZ]
    assert check.score(at_quiet) == pytest.approx(expected, rel=1e-12)
    assert expected > check.margin
    assert check.predict(np.stack([at_top, at_quiet])).tolist() == [True, False]


def test_the_margin_decides_a_small_excursion() -> None:
    wrenches, labels = training_set()
    check = EnvelopeCheck.fit(wrenches, labels)
    base = 0.5 * (wrenches[0] + wrenches[1])
    step, axis = 25, 0
    runs = []
    for excess in (check.margin - 0.5, check.margin + 0.5):  # in noise-scale units
        run = base.copy()
        run[step, axis] = check.upper[step, axis] + excess * check.scale[axis]
        runs.append(run)
        assert check.score(run) == pytest.approx(excess, rel=1e-9)
    below = base.copy()
    below[step, axis] = check.lower[step, axis] - (check.margin + 0.5) * check.scale[axis]
    runs.append(below)  # under the band counts like over it
    assert check.predict(np.stack(runs)).tolist() == [True, False, False]


def test_envelope_needs_two_successes() -> None:
    wrenches, labels = training_set(n_success=1, n_failure=2)
    with pytest.raises(ValueError, match="at least two successful runs"):
        EnvelopeCheck.fit(wrenches, labels)
    wrenches, labels = training_set(n_success=2, n_failure=1)  # the least it accepts
    check = EnvelopeCheck.fit(wrenches, labels)
    assert np.isfinite(check.margin)
    assert check.predict(wrenches).tolist() == [True, True, False]


def test_envelope_refuses_a_run_of_another_length() -> None:
    wrenches, labels = training_set()
    check = EnvelopeCheck.fit(wrenches, labels)
    shorter = snap_fit(np.random.default_rng(5), success=True, n=N - 7)
    with pytest.raises(ValueError):  # not aligned: no silent score
        check.score(shorter)


# --------------------------------------------------------------------------- DTW 1-NN


def test_dtw_1nn_gives_the_label_of_the_nearest_run() -> None:
    wrenches, labels = training_set()
    model = DtwNearestNeighbour.fit(wrenches, labels)
    assert model.scale.shape == (6,) and np.all(model.scale > 0)
    assert model.predict(wrenches).tolist() == [label == SUCCESS for label in labels]
    rng = np.random.default_rng(42)
    fresh = np.stack([snap_fit(rng, success=True), snap_fit(rng, success=False)])
    assert model.predict(fresh).tolist() == [True, False]


def test_dtw_1nn_is_one_neighbour_not_a_vote() -> None:
    wrenches, labels = training_set(n_success=5, n_failure=1)
    model = DtwNearestNeighbour.fit(wrenches, labels)
    jam = wrenches[-1] + np.random.default_rng(3).normal(0.0, 0.01, (N, 6))
    assert model.predict(jam[None]).tolist() == [False]  # a 3-NN vote would say success


@pytest.mark.parametrize("steps", [3, 8, 12])
def test_dtw_1nn_is_invariant_to_a_time_shift(steps: int) -> None:
    wrenches, labels = training_set()
    model = DtwNearestNeighbour.fit(wrenches, labels)
    late = np.stack([delayed(w, steps) for w in wrenches])
    assert np.abs(late[:, :, FZ] - wrenches[:, :, FZ]).max() > 10.0  # a real shift, in N
    assert model.predict(late).tolist() == [label == SUCCESS for label in labels]


def test_dtw_1nn_compares_runs_of_different_lengths() -> None:
    wrenches, labels = training_set()
    model = DtwNearestNeighbour.fit(wrenches, labels)
    rng = np.random.default_rng(11)
    short_ok, long_jam = snap_fit(rng, success=True, n=45), snap_fit(rng, success=False, n=80)
    assert model.predict([short_ok, long_jam]).tolist() == [True, False]  # type: ignore[arg-type]
