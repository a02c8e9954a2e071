"""`mapcli evaluate`: the shipped method, every feature kind and the baselines, held out.

A dataset directory holds one demonstration (``demo.mcap``) and a ``labels.csv``
of its reproductions (the ``sample_logs`` layout). Protocols (seed Section IV),
each a separate computation, each counted once in every mean:

* ``states``: within one dataset, stratified k-fold cross-validation over that
  demo's reproductions (:func:`mapcli.validation.stratified_folds`, k = 5 by
  default): the seed trains on some reproductions and assesses the others.
  The seed's "generalization to start & target states" (Table II).
* ``demos``: train on one dataset's reproductions (features relative to its demo)
  and assess the reproductions of every other dataset of the same task (features
  relative to their own demo). The seed's "generalization to demonstrations".
* ``loo``: leave-one-out over one dataset (the seed's Tables III, IV).
* ``modes``: leave one failure mode out, within a dataset whose failures name their
  mode (labels.csv's ``mode`` column, or the simulator's ``truth.csv``): per mode m,
  train on the other modes' failures and on the successes outside fold m (successes
  dealt round robin, one fold per mode), assess mode m's failures and fold m's
  successes (:func:`mode_splits`). A station meets failures nobody labelled: this is
  how often they pass. Datasets with fewer than two named modes are left out.

Methods (rows): ``mapcli`` is exactly what ``fit-demo`` + ``train`` + ``assess`` do
with their shipped defaults; ``good_only`` the same trained on each split's successes
alone (:func:`mapcli.verdict.good_only_predict`); both compose
:func:`mapcli.decision.station_classifier` with the checks of :mod:`mapcli.verdict`;
the feature kinds with the same classifier; and the baselines of
:mod:`mapcli.baselines` (``envelope``, ``dtw_1nn``, ``majority``, ``trivial``,
``minirocket``).
Every row is scored by :func:`mapcli.metrics.verdict_stats`, per dataset and
pooled over a protocol's datasets (:class:`Summary`).

Every run's GPs are fitted once (:mod:`mapcli.corpus`, which also reads the dataset
folders and caches the fits); all feature kinds come from the same fits.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from mapcli import validation
from mapcli.band import band_predict, stack
from mapcli.baselines import (
    DtwNearestNeighbour,
    EnvelopeCheck,
    MajorityClass,
    MiniRocket,
    trivial_features,
)
from mapcli.corpus import Dataset as Dataset  # the corpora, also from here
from mapcli.corpus import FeaturizedDataset as FeaturizedDataset
from mapcli.corpus import feature_modules as feature_modules
from mapcli.corpus import featurize as featurize
from mapcli.corpus import few_failures as few_failures
from mapcli.corpus import load_dataset as load_dataset
from mapcli.errors import UsageError
from mapcli.features import FEATURE_KINDS, LABEL_FREE_KINDS
from mapcli.labels import FAILURE, SUCCESS
from mapcli.metrics import VerdictStats, verdict_stats
from mapcli.validation import ASSESS_THRESHOLD, Predict, nb_predict, nb_predictor
from mapcli.verdict import good_only_predict, station_predict, station_rows

PROTOCOLS = ("states", "demos", "loo", "modes")
STATION = "mapcli"
"""The row every claim is about: the shipped fit-demo + train + assess."""
GOOD_ONLY = "good_only"
"""The shipped defaults trained on each split's successes alone (a good-only model)."""
BASELINES = ("envelope", "dtw_1nn", "majority", "trivial", "minirocket")
PASS_FAIL_ONLY = frozenset({"envelope", "dtw_1nn", GOOD_ONLY, "minirocket"})
OPTIONAL_BASELINES = {"minirocket": "pip install 'mapcli[baselines]'"}
"""Baselines that need an optional extra: the install line ``evaluate`` names when it
skips one (:func:`available_methods`)."""
"""Methods that say pass/fail without a probability: no Brier score."""
DEFAULT_FOLDS = 5

# The seed's published accuracies (Table II: states / demos per dataset; Table III: loo).
SEED_RESULTS: dict[str, dict[str, list[float]]] = {
    "square_snap_fit": {"states": [0.90, 0.80, 0.95], "demos": [0.75, 0.75, 1.00]},
    "round_snap_fit": {"states": [0.80, 0.85, 0.75], "demos": [0.75, 0.75, 0.70]},
    "screwing": {"states": [0.80, 0.75, 0.75], "demos": [0.85, 0.75, 0.85]},
    "tweeter_snap_fit": {"loo": [0.9333]},
    "speaker_screwing": {"loo": [0.80]},
}


def available_methods(methods: Sequence[str]) -> tuple[list[str], list[str]]:
    """``methods`` split into those that can run here and the optional baselines whose
    extra is not installed (each with the line that installs it)."""
    from mapcli.baselines import minirocket_available

    missing = {m for m in OPTIONAL_BASELINES if m == "minirocket" and not minirocket_available()}
    return ([m for m in methods if m not in missing],
            [f"{m} ({OPTIONAL_BASELINES[m]})" for m in methods if m in missing])


def method_names(kinds: Sequence[str] = FEATURE_KINDS, baselines: bool = False
                 ) -> tuple[str, ...]:
    """The rows, in table order: ``mapcli``, ``good_only``, the feature kinds, then the
    baselines."""
    return (STATION, GOOD_ONLY, *kinds, *(BASELINES if baselines else ()))


# --- protocols ----------------------------------------------------------------


@dataclass(frozen=True)
class Score:
    """One method on one split: the held-out verdicts of the runs a protocol assessed."""

    task: str
    protocol: str
    dataset: str          # the dataset assessed (states/loo) or trained on (demos)
    method: str           # mapcli, a feature kind or a baseline name
    stats: VerdictStats
    labels: tuple[str, ...] = ()                                   # (n,) of the assessed runs
    p_success: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (n,) held out
    modes: tuple[str | None, ...] = ()   # ``modes``: each assessed failure's held-out mode

    def escapes_by_mode(self) -> dict[str, tuple[int, int]]:
        """``modes`` only: held-out mode -> (its failures passed, its failures)."""
        out: dict[str, tuple[int, int]] = {}
        for mode, p in zip(self.modes, self.p_success, strict=True):
            if mode is not None:
                passed, n = out.get(mode, (0, 0))
                out[mode] = (passed + int(p >= ASSESS_THRESHOLD), n + 1)
        return out

    @property
    def accuracy(self) -> float:
        return self.stats.accuracy

    @property
    def n(self) -> int:
        return self.stats.n

    def to_json(self) -> dict[str, Any]:
        out = {"record": "score", "task": self.task, "protocol": self.protocol,
               "dataset": self.dataset, "method": self.method, **self.stats.to_json()}
        if self.protocol == "modes":
            out["escapes_by_mode"] = {m: {"passed": k, "failures": n}
                                      for m, (k, n) in sorted(self.escapes_by_mode().items())}
        return out


@dataclass(frozen=True)
class Summary:
    """One method over a protocol's datasets: the mean of their accuracies (what the
    seed's tables compare with) and the pooled verdicts (their confusions summed, the
    Brier score over every held-out prediction)."""

    protocol: str
    method: str
    n_datasets: int
    mean_accuracy: float
    pooled: VerdictStats

    def to_json(self) -> dict[str, Any]:
        return {"record": "summary", "protocol": self.protocol, "method": self.method,
                "n_datasets": self.n_datasets, "mean_accuracy": self.mean_accuracy,
                "pooled": self.pooled.to_json()}


def _baseline_predict(method: str, train_w: np.ndarray, train_y: Sequence[str],
                      test_w: np.ndarray) -> np.ndarray:
    if method == "minirocket":
        if len(set(train_y)) < 2:
            return np.full(len(test_w), 1.0 if list(train_y)[0] == SUCCESS else 0.0)
        return MiniRocket.fit(train_w, train_y).predict(test_w).astype(float)
    if method == "envelope":
        if sum(label == SUCCESS for label in train_y) < 2:
            return np.zeros(len(test_w))
        return EnvelopeCheck.fit(train_w, train_y).predict(test_w).astype(float)
    return DtwNearestNeighbour.fit(train_w, train_y).predict(test_w).astype(float)


def _majority_predict(train_x: np.ndarray, train_y: Sequence[str],
                      test_x: np.ndarray) -> np.ndarray:
    return MajorityClass.fit(train_y).predict(len(test_x))


def _inputs(data: FeaturizedDataset, method: str) -> np.ndarray:
    """What ``method`` is trained on and applied to, one row per run. (n, ...)

    ``mapcli``: the features of every kind ``train`` chooses between, side by side, then
    what assess's guards read (the demo's clicks, the run's wrench rate)
    (n, width) (:func:`mapcli.validation.station_rows`). ``band``: the
    runs' residuals and variances, (n, N, 2 n_axes) (:func:`mapcli.band.stack`), from
    which each split fits its own band (:func:`mapcli.band.band_predict`)."""
    if method in (STATION, GOOD_ONLY):
        return station_rows(data.features, data.demo_transients, data.rates, data.evidence,
                            data.outcome if len(data.outcome) else None, data.axes or None)
    if method == "band":
        return stack(data.residuals, data.residual_var)
    if method in LABEL_FREE_KINDS:
        return data.features[method]
    if method == "trivial":
        return trivial_features(data.durations, data.peaks)
    if method in ("envelope", "dtw_1nn", "majority"):
        return data.wrenches
    if method == "minirocket":
        return data.raw
    raise UsageError(f"unknown method {method!r}",
                     hint=f"use {', '.join(method_names(FEATURE_KINDS, True))}")


def _predictor(method: str) -> Predict:
    if method == GOOD_ONLY:
        return good_only_predict
    if method in PASS_FAIL_ONLY:
        return functools.partial(_baseline_predict, method)
    if method == "majority":
        return _majority_predict
    if method == STATION:
        return station_predict
    if method == "band":
        return band_predict  # the band refitted on each split's training successes
    if method == "trivial":
        # the seed's maximum-likelihood Naive Bayes, not the station's variance prior:
        # on the tuning seeds the prior lowered trivial's states and loo accuracy
        # (804a9ed:benchmarks/research_classifier.py), and a baseline is kept at its strongest
        return nb_predict
    return nb_predictor(method)  # a label-free feature kind, as train fits it


def held_out(data: FeaturizedDataset, method: str, protocol: str,
             folds: int = DEFAULT_FOLDS, shuffle: int | None = None) -> np.ndarray:
    """Held-out p(success) (or pass 1/0) of each run of one dataset. (n,)

    ``protocol``: ``states`` (stratified ``folds``-fold, dealt in file order or for a
    ``shuffle`` seed in a seeded random order) or ``loo`` (leave-one-out).
    """
    x, predict = _inputs(data, method), _predictor(method)
    if protocol == "loo":
        return validation.cross_validate(x, data.labels, None, predict)
    return validation.cross_validate(x, data.labels, folds, predict, stratified=True,
                                     shuffle=shuffle)


def mode_splits(dataset: Dataset, shuffle: int | None = None
                ) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """The ``modes`` protocol's splits: (train indices, test indices, held-out mode) per
    failure mode, in sorted mode order; none with fewer than two named modes. The
    successes are dealt round robin in file order, or for a ``shuffle`` seed in the order
    of :func:`mapcli.validation.deal_order`."""
    labels, modes = dataset.labels, dataset.modes or (None,) * len(dataset.labels)
    named = sorted({m for m, label in zip(modes, labels, strict=True)
                    if label == FAILURE and m})
    if len(named) < 2:
        return []
    successes = [int(i) for i in validation.deal_order(len(labels), shuffle)
                 if labels[i] == SUCCESS]
    out = []
    for k, mode in enumerate(named):
        held = {i for j, i in enumerate(successes) if j % len(named) == k}
        held |= {i for i, (label, m) in enumerate(zip(labels, modes, strict=True))
                 if label == FAILURE and m == mode}
        train = [i for i in range(len(labels)) if i not in held]
        out.append((np.array(train), np.array(sorted(held)), mode))
    return out


def held_out_modes(data: FeaturizedDataset, method: str, shuffle: int | None = None
                   ) -> tuple[np.ndarray, np.ndarray, list[str | None]]:
    """Every run a ``modes`` split assesses, once: (indices, p(success), the held-out
    mode of each (None for a success))."""
    x, predict = _inputs(data, method), _predictor(method)
    index, p, held = [], [], []
    for train, test, mode in mode_splits(data.dataset, shuffle):
        index.append(test)
        p.append(predict(x[train], [data.labels[i] for i in train], x[test]))
        held += [mode if data.labels[i] == FAILURE else None for i in test]
    if not index:
        return np.zeros(0, dtype=int), np.zeros(0), []
    return np.concatenate(index), np.concatenate(p), held


def _score(task: str, protocol: str, dataset: str, method: str, labels: Sequence[str],
           p: np.ndarray) -> Score:
    stats = verdict_stats(labels, p, threshold=ASSESS_THRESHOLD,
                          probabilistic=method not in PASS_FAIL_ONLY)
    return Score(task, protocol, dataset, method, stats, tuple(labels), np.asarray(p))


def evaluate(data: Sequence[FeaturizedDataset], *, protocols: Sequence[str] = PROTOCOLS,
             methods: Sequence[str] = method_names(), folds: int = DEFAULT_FOLDS,
             shuffle: int | None = None) -> list[Score]:
    """Run the protocols over featurized datasets; ``methods``: see :func:`method_names`;
    ``shuffle``: None, or the seed of the order runs are dealt to ``states`` folds and
    ``modes`` splits in (:func:`mapcli.validation.stratified_folds`)."""
    scores: list[Score] = []
    by_task: dict[str, list[FeaturizedDataset]] = {}
    for d in data:
        by_task.setdefault(d.dataset.task, []).append(d)
    for task, group in by_task.items():
        for d in group:
            others = [o for o in group if o is not d]
            for method in methods:
                for protocol in ("states", "loo"):
                    if protocol in protocols:
                        scores.append(_score(task, protocol, d.dataset.name, method, d.labels,
                                             held_out(d, method, protocol, folds,
                                                      shuffle)))
                if "modes" in protocols and mode_splits(d.dataset):
                    index, p, held = held_out_modes(d, method, shuffle)
                    labels = [d.labels[i] for i in index]
                    scores.append(replace(_score(task, "modes", d.dataset.name, method,
                                                 labels, p), modes=tuple(held)))
                if "demos" in protocols and others:
                    labels = [label for o in others for label in o.labels]
                    p = _predictor(method)(_inputs(d, method), d.labels,
                                           np.concatenate([_inputs(o, method) for o in others]))
                    scores.append(_score(task, "demos", d.dataset.name, method, labels, p))
    return scores


def distinct_runs(rows: Sequence[Score]) -> int:
    """The runs behind ``demos`` scores: a task of k datasets assesses each run k - 1 times
    (once by each other dataset's model), so its verdicts count ``n / (k - 1)`` runs."""
    by_task: dict[str, list[Score]] = {}
    for s in rows:
        by_task.setdefault(s.task, []).append(s)
    return sum(sum(s.n for s in group) // max(1, len(group) - 1)
               for group in by_task.values())


def summarize(scores: Sequence[Score]) -> list[Summary]:
    """Per (protocol, method), in protocol then first-seen method order."""
    out = []
    for protocol in PROTOCOLS:
        mine = [s for s in scores if s.protocol == protocol]
        for method in dict.fromkeys(s.method for s in mine):
            rows = [s for s in mine if s.method == method]
            labels = [label for s in rows for label in s.labels]
            p = np.concatenate([s.p_success for s in rows])
            pooled = verdict_stats(labels, p, threshold=ASSESS_THRESHOLD,
                                   probabilistic=method not in PASS_FAIL_ONLY,
                                   n_runs=distinct_runs(rows) if protocol == "demos" else None)
            out.append(Summary(protocol, method, len(rows),
                               float(np.mean([s.accuracy for s in rows])), pooled))
    return out


SIGNIFICANCE = 0.05
"""A difference between two methods counts when McNemar's exact test rejects a tie at this level."""


def mcnemar_p(only_first: int, only_second: int) -> float:
    """Two-sided exact McNemar p-value: of the runs exactly one method got right,
    ``only_first`` went to the first and ``only_second`` to the second; under a tie
    each is Binomial(b + c, 1/2). 1.0 when no run tells them apart."""
    total = only_first + only_second
    if total == 0:
        return 1.0
    from scipy.stats import binomtest

    return float(binomtest(only_first, total, 0.5).pvalue)


@dataclass(frozen=True)
class Standing:
    """Where ``mapcli`` stands against one other method in one protocol: the pooled
    numbers of both, and a paired comparison on the same held-out runs (both methods
    assess the same runs of the same splits, so the right test is McNemar's, not a
    comparison of two intervals)."""

    protocol: str
    method: str
    station: VerdictStats
    other: VerdictStats
    station_only: int = 0   # runs only mapcli got right
    other_only: int = 0     # runs only the other method got right

    @property
    def points(self) -> float:
        """``mapcli``'s pooled accuracy less the other method's, in percentage points."""
        return 100.0 * (self.station.accuracy - self.other.accuracy)

    @property
    def p_value(self) -> float:
        """McNemar's exact p; with runs assessed several times (``demos``) on the counts
        scaled to runs (``n_runs / n``), as if a run's verdicts agreed."""
        scale = (self.station.n_runs or self.station.n) / max(1, self.station.n)
        return mcnemar_p(int(self.station_only * scale), int(self.other_only * scale))

    @property
    def verdict(self) -> str:
        """``ahead`` / ``behind`` (``mapcli`` against the other method) when McNemar's
        exact test rejects a tie at :data:`SIGNIFICANCE`, else ``tie``."""
        if self.p_value >= SIGNIFICANCE:
            return "tie"
        return "ahead" if self.station_only > self.other_only else "behind"


def _correct(scores: Sequence[Score]) -> np.ndarray:
    """(n,) True where a held-out verdict agrees with its label, scores concatenated."""
    if not scores:
        return np.zeros(0, dtype=bool)
    return np.concatenate([(s.p_success >= ASSESS_THRESHOLD)
                           == np.array([label == SUCCESS for label in s.labels])
                           for s in scores])


@dataclass(frozen=True)
class EvaluationTables:
    """Scores, their summaries and the seed's published numbers: what the tables show."""

    scores: list[Score]
    corpus: str = ""
    folds: int = DEFAULT_FOLDS
    shuffle: int | None = None
    seed: dict[str, dict[str, list[float]]] = field(default_factory=lambda: SEED_RESULTS)
    summaries: list[Summary] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "summaries", summarize(self.scores))

    @property
    def protocols(self) -> list[str]:
        """The protocols that ran, in :data:`PROTOCOLS` order."""
        return [p for p in PROTOCOLS if any(s.protocol == p for s in self.scores)]

    def summary(self, protocol: str, method: str) -> Summary | None:
        found = [s for s in self.summaries if (s.protocol, s.method) == (protocol, method)]
        return found[0] if found else None

    def protocol_mean(self, protocol: str, method: str) -> float:
        """Mean of the method's per-dataset accuracies in one protocol."""
        summary = self.summary(protocol, method)
        return summary.mean_accuracy if summary else math.nan

    def mean_accuracy(self, method: str) -> float:
        """Mean of the method's protocol means, each protocol that ran counted once."""
        means = [s.mean_accuracy for s in self.summaries if s.method == method]
        return float(np.mean(means)) if means else math.nan

    def standings(self, protocol: str) -> list[Standing]:
        """``mapcli`` against every other method of one protocol."""
        station = self.summary(protocol, STATION)
        if station is None:
            return []
        def rows(method: str) -> list[Score]:
            return sorted((s for s in self.scores if (s.protocol, s.method) == (protocol, method)),
                          key=lambda s: (s.task, s.dataset))

        mine = _correct(rows(STATION))
        out = []
        for s in self.summaries:
            if s.protocol != protocol or s.method == STATION:
                continue
            theirs = _correct(rows(s.method))
            paired = theirs.shape == mine.shape
            out.append(Standing(protocol, s.method, station.pooled, s.pooled,
                                int(np.sum(mine & ~theirs)) if paired else 0,
                                int(np.sum(theirs & ~mine)) if paired else 0))
        return out
