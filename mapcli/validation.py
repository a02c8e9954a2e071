"""Held-out judgement: folds, cross-validation, Naive Bayes predictions, confusion.

One implementation for ``train`` (its leave-one-out accuracy and confusion) and for
``evaluate`` (every protocol, feature kinds and baselines alike). What ``train`` chooses
with these (the kind, the pass line) is :mod:`mapcli.decision`, above this module.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np

from mapcli.labels import SUCCESS

ASSESS_THRESHOLD = 0.5
"""``assess``'s default: a part fails when p(success) is below this."""


def split_kinds(x: np.ndarray, kinds: Sequence[str]) -> dict[str, np.ndarray]:
    """Rows (n, width) of several kinds' features side by side, in ``kinds`` order, back
    to kind -> (n, :func:`~mapcli.features.feature_width`)."""
    from mapcli.features import feature_width

    x = np.asarray(x)
    n_axes = x.shape[1] // sum(feature_width(k, 1) for k in kinds)
    out, start = {}, 0
    for kind in kinds:
        width = feature_width(kind, n_axes)
        out[kind] = x[:, start:start + width]
        start += width
    if start != x.shape[1]:
        raise ValueError(f"rows of width {x.shape[1]} are not the features of {kinds}")
    return out


Predict = Callable[[np.ndarray, Sequence[str], np.ndarray], np.ndarray]
"""``predict(train_x, train_y, test_x)``: p(success) (or pass 1/0) of each test row. (m,)"""


def nb_predict(train_x: np.ndarray, train_y: Sequence[str], test_x: np.ndarray, *,
               prior_runs: float = 0.0) -> np.ndarray:
    """p(success) of each row of ``test_x`` from Gaussian Naive Bayes (seed eqs. 7-8)
    fitted on the training rows, with a variance prior of ``prior_runs`` pseudo-runs
    (0: the seed's maximum likelihood; :mod:`mapcli.classifier`); a single training
    class (NB cannot be fitted) predicts that class. (m,)"""
    if len(set(train_y)) < 2:
        return np.full(len(test_x), 1.0 if train_y[0] == SUCCESS else 0.0)
    from mapcli.classifier import fit_naive_bayes

    return fit_naive_bayes(train_x, list(train_y), prior_runs=prior_runs).p_success(test_x)


def nb_predictor(kind: str) -> Predict:
    """:func:`nb_predict` as ``train`` fits feature ``kind``: with its variance prior
    (:func:`mapcli.classifier.prior_runs_for`)."""
    from mapcli.classifier import prior_runs_for

    return functools.partial(nb_predict, prior_runs=prior_runs_for(kind))


def folds(n: int, count: int | None) -> list[np.ndarray]:
    """Test indices of each fold: ``count`` interleaved folds, or one per example
    (leave-one-out) when ``count`` is None or at least ``n``."""
    if count is None or count >= n:
        return [np.array([i]) for i in range(n)]
    return [np.arange(n)[i::count] for i in range(count)]


def stratified_folds(labels: Sequence[str], count: int, shuffle: int | None = None
                     ) -> list[np.ndarray]:
    """Test indices of ``count`` stratified folds, deterministic.

    Each class's examples, in file order, are dealt round-robin to the folds, the
    failures continuing where the successes stopped (so fold sizes differ by one at
    most); with at least ``count`` examples of each class every fold holds both
    classes. ``count >= n`` is leave-one-out. Empty folds are dropped.

    Args:
        shuffle: None: deal in file order; a seed: deal in the order of a permutation
            drawn from it (:func:`deal_order`), for runs recorded in a repeating order
            of conditions, which the file-order deal puts in one fold when the period
            is ``count``.

    Returns:
        Sorted index arrays, one per fold, together a partition of ``range(n)``.
    """
    n = len(labels)
    if count >= n:
        return folds(n, None)
    assigned: list[list[int]] = [[] for _ in range(count)]
    turn = 0
    for is_success in (True, False):
        for i in deal_order(n, shuffle):
            if (labels[i] == SUCCESS) == is_success:
                assigned[turn % count].append(int(i))
                turn += 1
    return [np.array(sorted(f)) for f in assigned if f]


def deal_order(n: int, shuffle: int | None) -> np.ndarray:
    """The order ``n`` examples are dealt to folds in: file order, or for a ``shuffle``
    seed a permutation from numpy's default generator seeded with it (the same on every
    machine). (n,)"""
    if shuffle is None:
        return np.arange(n)
    return np.random.default_rng(shuffle).permutation(n)


def cross_validate(x: np.ndarray, labels: Sequence[str], count: int | None = None,
                   predict: Predict = nb_predict, *, stratified: bool = False,
                   shuffle: int | None = None) -> np.ndarray:
    """Held-out prediction of each example, from ``predict`` trained on the other folds.

    Args:
        x: (n, ...) one row per example (features, or wrenches for a baseline).
        labels: (n,) ``"success"`` / ``"failure"``.
        count: number of folds; None: leave-one-out.
        stratified: :func:`stratified_folds` rather than interleaved :func:`folds`.
        shuffle: the stratified folds' deal order (:func:`stratified_folds`).
    Returns:
        (n,) p(success) (or pass 1/0).
    """
    labels = list(labels)
    n = len(labels)
    out = np.empty(n)
    splits = (stratified_folds(labels, count, shuffle) if stratified and count is not None
              else folds(n, count))
    for test in splits:
        train = np.setdiff1d(np.arange(n), test)
        out[test] = predict(x[train], [labels[i] for i in train], x[test])
    return out


def confusion(labels: Sequence[str], p_success: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """(2, 2) counts: rows actual success/failure, columns predicted success/failure."""
    actual = np.array([label == SUCCESS for label in labels])
    predicted = p_success >= threshold
    return np.array([[np.sum(actual & predicted), np.sum(actual & ~predicted)],
                     [np.sum(~actual & predicted), np.sum(~actual & ~predicted)]])
