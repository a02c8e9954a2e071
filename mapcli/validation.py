"""Held-out judgement of a classifier: cross-validation, leave-one-out, confusion.

One implementation for ``train`` (its leave-one-out accuracy and confusion) and
for ``evaluate`` (every protocol, feature kinds and baselines alike).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from mapcli.labels import SUCCESS

Predict = Callable[[np.ndarray, Sequence[str], np.ndarray], np.ndarray]
"""``predict(train_x, train_y, test_x)``: p(success) (or pass 1/0) of each test row. (m,)"""


def nb_predict(train_x: np.ndarray, train_y: Sequence[str], test_x: np.ndarray) -> np.ndarray:
    """p(success) of each row of ``test_x`` from Naive Bayes fitted on the training rows;
    a single training class (NB cannot be fitted) predicts that class. (m,)"""
    from mapcli.classifier import fit_naive_bayes

    if len(set(train_y)) < 2:
        return np.full(len(test_x), 1.0 if train_y[0] == SUCCESS else 0.0)
    return fit_naive_bayes(train_x, list(train_y)).p_success(test_x)


def folds(n: int, count: int | None) -> list[np.ndarray]:
    """Test indices of each fold: ``count`` interleaved folds, or one per example
    (leave-one-out) when ``count`` is None or at least ``n``."""
    if count is None or count >= n:
        return [np.array([i]) for i in range(n)]
    return [np.arange(n)[i::count] for i in range(count)]


def cross_validate(x: np.ndarray, labels: Sequence[str], count: int | None = None,
                   predict: Predict = nb_predict) -> np.ndarray:
    """Held-out prediction of each example, from ``predict`` trained on the other folds.

    Args:
        x: (n, ...) one row per example (features, or wrenches for a baseline).
        labels: (n,) ``"success"`` / ``"failure"``.
        count: number of folds; None: leave-one-out.
    Returns:
        (n,) p(success) (or pass 1/0).
    """
    labels = list(labels)
    n = len(labels)
    out = np.empty(n)
    for test in folds(n, count):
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
