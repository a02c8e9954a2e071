"""What train's own choices buy, measured on held-out runs of a TUNING corpus.

Compares, per dataset and protocol (stratified 5-fold ``states``, ``loo``), the fixed
feature kinds against ``auto`` (the kind with the best cross-validated accuracy on
the training split only, :func:`mapcli.decision.choose_kind`), ``auto`` with Platt
calibration fitted on the training split's own held-out log-odds, and ``auto``
with a pass line chosen for an escape rate of at most ``--max-escape`` on the
training split. Every choice is made inside the training split (nested), so the
numbers are what ``train`` would get on unseen parts.

    mapcli simulate /tmp/seed1 --seed 1
    python benchmarks/research_decision.py /tmp/seed1 --cache /tmp/seed1-cache

Prints pooled accuracy [Wilson 95 %], escape rate, false-reject rate and Brier.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from _common import stats_line

from mapcli.classifier import fit_naive_bayes
from mapcli.decision import choose_kind, escape_threshold
from mapcli.errors import ModelError
from mapcli.evaluation import featurize, load_dataset
from mapcli.labels import SUCCESS
from mapcli.metrics import verdict_stats
from mapcli.validation import folds as loo_folds
from mapcli.validation import station_predict, station_rows, stratified_folds

LOG_ODDS_LIMIT = 700.0
"""Log-odds are clipped to this magnitude before calibration (exp overflows beyond)."""


def sigmoid(x: np.ndarray) -> np.ndarray:
    """``1 / (1 + exp(-x))`` without overflow. Same shape as ``x``."""
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    positive = x >= 0
    out[positive] = 1.0 / (1.0 + np.exp(-x[positive]))
    e = np.exp(x[~positive])
    out[~positive] = e / (1.0 + e)
    return out


@dataclass(frozen=True)
class Calibration:
    """Platt scaling ``p = sigmoid(slope * log_odds + intercept)``; identity is (1, 0)."""

    slope: float = 1.0
    intercept: float = 0.0

    def p_success(self, log_odds: np.ndarray) -> np.ndarray:
        """Calibrated p(success) of log-odds (n,) -> (n,)."""
        clipped = np.clip(np.asarray(log_odds, dtype=float), -LOG_ODDS_LIMIT, LOG_ODDS_LIMIT)
        return sigmoid(self.slope * clipped + self.intercept)

    @classmethod
    def fit(cls, log_odds: np.ndarray, labels: Sequence[str], *,
            intercept: bool = True) -> Calibration:
        """Platt's maximum-likelihood fit on held-out log-odds (n,) and their labels (n,).

        ``intercept=False`` fits the slope only (temperature scaling): verdicts at
        p = 0.5 stay exactly those of the uncalibrated classifier.
        """
        x = np.clip(np.asarray(log_odds, dtype=float), -LOG_ODDS_LIMIT, LOG_ODDS_LIMIT)
        y = np.array([label == SUCCESS for label in labels], dtype=float)
        n_pos, n_neg = float(y.sum()), float(len(y) - y.sum())
        if n_pos == 0 or n_neg == 0:
            return cls()
        target = np.where(y > 0, (n_pos + 1) / (n_pos + 2), 1 / (n_neg + 2))
        # Newton on the two parameters in a scaled coordinate (log-odds can be ~1e2).
        scale = max(float(np.std(x)), 1e-12)
        design = np.column_stack([x / scale, np.ones_like(x)])
        if not intercept:
            design = design[:, :1]
        w = np.array([scale, 0.0])[:design.shape[1]]  # the identity: slope 1, intercept 0

        def loss(params: np.ndarray) -> float:
            z = design @ params
            return float(np.sum(np.logaddexp(0.0, z) - target * z))

        current = loss(w)
        for _ in range(100):
            p = sigmoid(design @ w)
            gradient = design.T @ (p - target)
            hessian = (design.T @ (design * (p * (1 - p))[:, None])
                       + 1e-9 * np.eye(design.shape[1]))
            step = np.linalg.solve(hessian, gradient)
            t = 1.0
            while t > 1e-10:
                trial = w - t * step
                value = loss(trial)
                if value <= current:
                    break
                t *= 0.5
            else:
                break
            converged = current - value < 1e-12 * max(1.0, abs(current))
            w, current = trial, value
            if converged:
                break
        return cls(slope=float(w[0] / scale), intercept=float(w[1]) if intercept else 0.0)

    def to_dict(self) -> dict[str, float]:
        return {"slope": self.slope, "intercept": self.intercept}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Calibration:
        """Raises ModelError for missing or non-finite parameters."""
        try:
            out = cls(float(data["slope"]), float(data["intercept"]))
        except (KeyError, TypeError, ValueError):
            raise ModelError("the calibration parameters are damaged; retrain the model") from None
        if not (math.isfinite(out.slope) and math.isfinite(out.intercept)):
            raise ModelError("the calibration parameters are not finite; retrain the model")
        return out


CANDIDATES = ("bhattacharyya", "residual", "predictive")


def _log_odds(train_x: np.ndarray, train_y: list[str], test_x: np.ndarray) -> np.ndarray:
    if len(set(train_y)) < 2:
        return np.full(len(test_x), 50.0 if train_y[0] == SUCCESS else -50.0)
    return fit_naive_bayes(train_x, train_y).log_odds(test_x)


def _held_out_log_odds(x: np.ndarray, labels: list[str], k: int) -> np.ndarray:
    out = np.empty(len(labels))
    for test in stratified_folds(labels, k):
        train = np.setdiff1d(np.arange(len(labels)), test)
        out[test] = _log_odds(x[train], [labels[i] for i in train], x[test])
    return out


def _from_log_odds(log_odds: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(log_odds, -700, 700)))


def predict(method: str, features: dict[str, np.ndarray], train: np.ndarray,
            test: np.ndarray, labels: list[str], max_escape: float,
            demo_transients: np.ndarray) -> np.ndarray:
    train_y = [labels[i] for i in train]
    if method == "shipped":  # exactly train's default (mapcli.validation.station_predict)
        x = station_rows(features, demo_transients)
        return station_predict(x[train], train_y, x[test])
    if method in CANDIDATES:
        return _from_log_odds(_log_odds(features[method][train], train_y,
                                        features[method][test]))
    inner = {kind: _held_out_log_odds(features[kind][train], train_y, 5)
             for kind in CANDIDATES}
    if method.startswith("auto-margin"):
        margin = int(method.removeprefix("auto-margin"))
        actual = np.array([y == SUCCESS for y in train_y])
        right = {k: int(np.sum((v >= 0) == actual)) for k, v in inner.items()}
        best = max(right, key=lambda k: right[k])
        kind = best if right[best] >= right["residual"] + margin else "residual"
        return _from_log_odds(_log_odds(features[kind][train], train_y, features[kind][test]))
    choice = choose_kind({k: _from_log_odds(v) for k, v in inner.items()}, train_y)
    x = features[choice.kind]
    raw = _log_odds(x[train], train_y, x[test])
    if method == "auto":
        return _from_log_odds(raw)
    if method == "auto+temp":
        return Calibration.fit(inner[choice.kind], train_y, intercept=False).p_success(raw)
    calibration = Calibration.fit(inner[choice.kind], train_y)
    p = calibration.p_success(raw)
    if method == "auto+cal":
        return p
    # auto+cal+esc: move the pass line; report p shifted so 0.5 is that line.
    line = escape_threshold(calibration.p_success(inner[choice.kind]), train_y, max_escape)
    return np.where(p >= line, np.maximum(p, 0.5), np.minimum(p, 0.4999))


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path)
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--max-escape", type=float, default=0.05)
    args = parser.parse_args(argv)
    datasets = sorted(args.root.glob("*/dataset*"))
    data = [featurize(load_dataset(d), cache=args.cache) for d in datasets]
    methods = [*CANDIDATES, "shipped", "auto", "auto-margin1", "auto-margin2", "auto-margin3",
               "auto+cal", "auto+temp", "auto+cal+esc"]
    for protocol in ("states", "loo"):
        print(f"== {protocol}")
        for method in methods:
            labels_all: list[str] = []
            p_all: list[np.ndarray] = []
            for d in data:
                labels = list(d.labels)
                splits = (stratified_folds(labels, 5) if protocol == "states"
                          else loo_folds(len(labels), None))
                p = np.empty(len(labels))
                for test in splits:
                    train = np.setdiff1d(np.arange(len(labels)), test)
                    p[test] = predict(method, d.features, train, test, labels,
                                      args.max_escape, d.demo_transients)
                labels_all += labels
                p_all.append(p)
            s = verdict_stats(labels_all, np.concatenate(p_all),
                              probabilistic=method != "auto+cal+esc")
            print(stats_line(f"{method:14s}", s))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
