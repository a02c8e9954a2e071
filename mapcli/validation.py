"""The station's classifier and its held-out judgement: folds, cross-validation, confusion.

One implementation for ``train`` (its classifier, its leave-one-out accuracy and
confusion) and for ``evaluate`` (every protocol, feature kinds and baselines
alike). :func:`station_feature_kind`, :func:`station_classifier` and
:data:`ASSESS_THRESHOLD` are what ``fit-demo`` + ``train`` + ``assess`` do with
their shipped defaults; ``evaluate``'s ``mapcli`` row calls the same functions,
so a change to what ``train`` chooses changes that row with it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from mapcli.labels import SUCCESS

if TYPE_CHECKING:
    from mapcli.classifier import NaiveBayes

ASSESS_THRESHOLD = 0.5
"""``assess``'s default: a part fails when p(success) is below this."""


def station_feature_kind(requested: str | None = None) -> str:
    """The feature kind ``train`` uses: ``requested`` (``--features``), else the shipped
    default :data:`mapcli.features.DEFAULT_FEATURE_KIND`."""
    from mapcli.features import DEFAULT_FEATURE_KIND, check_feature_kind

    return check_feature_kind(requested or DEFAULT_FEATURE_KIND)


def station_classifier(features: np.ndarray, labels: Sequence[str]) -> NaiveBayes:
    """The classifier ``train`` fits: Gaussian Naive Bayes (seed eqs. 7-8) on
    ``features`` (n_runs, n_axes) with ``labels`` (n_runs,)."""
    from mapcli.classifier import fit_naive_bayes

    return fit_naive_bayes(features, list(labels))

Predict = Callable[[np.ndarray, Sequence[str], np.ndarray], np.ndarray]
"""``predict(train_x, train_y, test_x)``: p(success) (or pass 1/0) of each test row. (m,)"""


def nb_predict(train_x: np.ndarray, train_y: Sequence[str], test_x: np.ndarray) -> np.ndarray:
    """p(success) of each row of ``test_x`` from :func:`station_classifier` fitted on the
    training rows; a single training class (NB cannot be fitted) predicts that class. (m,)"""
    if len(set(train_y)) < 2:
        return np.full(len(test_x), 1.0 if train_y[0] == SUCCESS else 0.0)
    return station_classifier(train_x, train_y).p_success(test_x)


def folds(n: int, count: int | None) -> list[np.ndarray]:
    """Test indices of each fold: ``count`` interleaved folds, or one per example
    (leave-one-out) when ``count`` is None or at least ``n``."""
    if count is None or count >= n:
        return [np.array([i]) for i in range(n)]
    return [np.arange(n)[i::count] for i in range(count)]


def stratified_folds(labels: Sequence[str], count: int) -> list[np.ndarray]:
    """Test indices of ``count`` stratified folds, deterministic.

    Each class's examples, in file order, are dealt round-robin to the folds, the
    failures continuing where the successes stopped (so fold sizes differ by one at
    most); with at least ``count`` examples of each class every fold holds both
    classes. ``count >= n`` is leave-one-out. Empty folds are dropped.

    Returns:
        Sorted index arrays, one per fold, together a partition of ``range(n)``.
    """
    n = len(labels)
    if count >= n:
        return folds(n, None)
    assigned: list[list[int]] = [[] for _ in range(count)]
    turn = 0
    for is_success in (True, False):
        for i, label in enumerate(labels):
            if (label == SUCCESS) == is_success:
                assigned[turn % count].append(i)
                turn += 1
    return [np.array(sorted(f)) for f in assigned if f]


def cross_validate(x: np.ndarray, labels: Sequence[str], count: int | None = None,
                   predict: Predict = nb_predict, *, stratified: bool = False) -> np.ndarray:
    """Held-out prediction of each example, from ``predict`` trained on the other folds.

    Args:
        x: (n, ...) one row per example (features, or wrenches for a baseline).
        labels: (n,) ``"success"`` / ``"failure"``.
        count: number of folds; None: leave-one-out.
        stratified: :func:`stratified_folds` rather than interleaved :func:`folds`.
    Returns:
        (n,) p(success) (or pass 1/0).
    """
    labels = list(labels)
    n = len(labels)
    out = np.empty(n)
    splits = (stratified_folds(labels, count) if stratified and count is not None
              else folds(n, count))
    for test in splits:
        train = np.setdiff1d(np.arange(n), test)
        out[test] = predict(x[train], [labels[i] for i in train], x[test])
    return out


def leave_one_out(features: np.ndarray, labels: Sequence[str]) -> np.ndarray:
    """p(success) of each example from a classifier trained on all the others. (n,)"""
    return cross_validate(features, labels, None, nb_predict)


def confusion(labels: Sequence[str], p_success: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """(2, 2) counts: rows actual success/failure, columns predicted success/failure."""
    actual = np.array([label == SUCCESS for label in labels])
    predicted = p_success >= threshold
    return np.array([[np.sum(actual & predicted), np.sum(actual & ~predicted)],
                     [np.sum(~actual & predicted), np.sum(~actual & ~predicted)]])
