"""The verdict: the classifier's p(success), then the checks a pass must also survive.

One composition for ``train``, ``assess`` and ``evaluate``'s ``mapcli`` row. Each check
has one shape: the run's :class:`Evidence` in, a :class:`Finding` (its reason, and the
p(success) the run may at most report) or None out. In order:

1. **rate**: a run logged at another wrench rate than the training runs, when the
   classifier's features are the per-sample ``transient`` ones (they scale with the
   sample period); at another rate no click or conformity evidence is compared.
2. **clicks** (:func:`mapcli.reasons.weak_click`): a snap (the push axis's drop) far
   weaker than every good run's (the most specific sign, so it speaks first when both
   find something).
3. **conformity** (:mod:`mapcli.conformity`): the run must look like the training
   successes; a failure of a kind nobody labelled is unlike them.

PASS if and only if the classifier's p(success) is at or above the pass line and no
check found anything; the p(success) reported is the classifier's, capped below the
line by every finding (by the conformity p-value when that is lower), so the verdict
and the reported p never disagree. A good-only model (no labelled failures) has no
classifier: its p(success) is the conformity p-value and its pass line the rate the
conformity limit allows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mapcli.conformity import Conformity, Unconforming
from mapcli.decision import TrainingRate, rate_differs
from mapcli.reasons import TransientRange, TransientReason, weak_click

RATE, CONFORMITY, CLICKS = "rate", "conformity", "clicks"
"""The checks' names (:attr:`Finding.check`; ``guard`` in ``assess``'s record)."""


@dataclass(frozen=True)
class Evidence:
    """What the checks read of one run.

    Attributes:
        features: (n_features,) the classifier's features of the run.
        conformity: (d,) the run's conformity evidence (:func:`mapcli.conformity.evidence`),
            or None when it is not comparable with the good runs' (the run is against a
            demo the good runs were not recorded against).
        clicks: (2, n_axes) the run's rises and drops, in the units of the model's click
            range, or None (a run file without them).
        rate_hz: the run's wrench rate, or None when not known.
    """

    features: np.ndarray
    conformity: np.ndarray | None = None
    clicks: np.ndarray | None = None
    rate_hz: float | None = None


@dataclass(frozen=True)
class Finding:
    """One check's reason to fail a run: ``cap`` is the highest p(success) it lets the
    run report; ``detail`` the check's own record (an
    :class:`~mapcli.conformity.Unconforming`, a :class:`~mapcli.reasons.TransientReason`,
    or the run's rate)."""

    check: str
    cap: float
    detail: Any = None


@dataclass(frozen=True)
class Judgement:
    """The verdict on one run: ``p_classifier`` is Naive Bayes's (None for a good-only
    model), ``p_success`` what is reported, ``passed`` iff ``p_success >= threshold``."""

    p_classifier: float | None
    p_success: float
    threshold: float
    passed: bool
    findings: tuple[Finding, ...]

    def finding(self, check: str) -> Finding | None:
        return next((f for f in self.findings if f.check == check), None)


@dataclass(frozen=True)
class Checks:
    """A station model's parts, composed into verdicts.

    Attributes:
        naive_bayes: the fitted :class:`~mapcli.classifier.NaiveBayes`, or None (a
            good-only model: conformity alone).
        threshold: the classifier's pass line.
        conformity: the good runs' conformity, or None (fewer than
            :data:`~mapcli.conformity.MIN_GOOD_RUNS` good runs, or a model from before it).
        clicks: the good runs' rises and drops, in the units of :attr:`Evidence.clicks`.
        training_rate: the training runs' wrench rate, or None (not known).
        rate_matters: the classifier's features depend on the wrench rate (``transient``).
        push: the column of :attr:`clicks` (and :attr:`Evidence.clicks`) the clicks check
            judges: the push axis (:func:`mapcli.outcome.push_axis`).
    """

    naive_bayes: Any
    threshold: float
    conformity: Conformity | None = None
    clicks: TransientRange | None = None
    training_rate: TrainingRate | None = None
    rate_matters: bool = True
    push: int = 0

    @property
    def pass_line(self) -> float:
        """The line p(success) is judged against: the classifier's, or for a good-only
        model the conformity rate."""
        if self.naive_bayes is None and self.conformity is not None:
            return self.conformity.rate
        return self.threshold

    def off_rate(self, evidence: Evidence) -> bool:
        """The run was logged at another wrench rate than the training runs."""
        return (self.training_rate is not None and evidence.rate_hz is not None
                and rate_differs(evidence.rate_hz, self.training_rate.median_hz))

    def check_rate(self, evidence: Evidence, line: float) -> Finding | None:
        if self.rate_matters and self.off_rate(evidence):
            return Finding(RATE, _below(line), evidence.rate_hz)
        return None

    def check_conformity(self, evidence: Evidence, line: float) -> Finding | None:
        if (self.conformity is None or evidence.conformity is None
                or self.off_rate(evidence)):
            return None
        unlike: Unconforming | None = self.conformity.check(evidence.conformity)
        if unlike is None:
            return None
        return Finding(CONFORMITY, min(unlike.p_value, _below(line)), unlike)

    def check_clicks(self, evidence: Evidence, line: float) -> Finding | None:
        if self.clicks is None or evidence.clicks is None or self.off_rate(evidence):
            return None
        weak: TransientReason | None = weak_click(self.clicks, evidence.clicks, self.push)
        return None if weak is None else Finding(CLICKS, _below(line), weak)

    def judge(self, evidence: Evidence, threshold: float | None = None) -> Judgement:
        """The verdict on one run; ``threshold`` None: :attr:`pass_line`."""
        line = self.pass_line if threshold is None else float(threshold)
        if self.naive_bayes is not None:
            p_nb: float | None = float(self.naive_bayes.p_success(
                np.asarray(evidence.features, dtype=float)[None, :])[0])
            p = float(p_nb)  # type: ignore[arg-type]
        else:
            p_nb = None
            p = (1.0 if self.conformity is None or evidence.conformity is None
                 else self.conformity.p_value(float(self.conformity.score(
                     evidence.conformity))))
        findings = tuple(f for f in (self.check_rate(evidence, line),
                                     self.check_clicks(evidence, line),
                                     self.check_conformity(evidence, line)) if f is not None)
        for finding in findings:
            p = min(p, finding.cap)
        return Judgement(p_nb, p, line, p >= line and not findings, findings)


def _below(line: float) -> float:
    """The largest p(success) that fails at ``line``."""
    return float(np.nextafter(line, 0.0))


# --- the evaluation's rows: train + assess on arrays -----------------------------


def station_rows(features: Any, demo_transients: np.ndarray, rates: np.ndarray | None = None,
                 evidence: np.ndarray | None = None, outcome: np.ndarray | None = None,
                 axes: Any = None) -> np.ndarray:
    """The rows :func:`station_predict` takes, one per run: the features of
    :func:`~mapcli.decision.station_feature_kinds` side by side, in order; ``ln`` of
    the rises and drops of the demo the run's features are against (``demo_transients``
    (2, n_axes), floored as the ``transient`` features are), for the click check and to
    tell demos apart; the run's conformity evidence (``evidence`` (n, 2 + 4 n_axes), nan:
    not known); its outcome and peak |wrench| (``outcome`` (n, 1 + 2 n_axes),
    :func:`mapcli.outcome.outcome_of`, nan: not known); which of the demo's ``axes`` are
    forces (1) or torques (0) (None: all forces); then its wrench rate in Hz (``rates``
    (n,), nan or None: not known). (n, width)"""
    from mapcli.decision import station_feature_kinds
    from mapcli.features import TRANSIENT_FLOOR

    x = np.concatenate([features[k] for k in station_feature_kinds()], axis=1)
    n_axes = np.asarray(demo_transients).shape[1]
    demo = np.log(np.maximum(np.asarray(demo_transients, dtype=float), TRANSIENT_FLOOR))
    rate = (np.full(len(x), np.nan) if rates is None else np.asarray(rates, dtype=float))
    conf = (np.full((len(x), 2 + 4 * n_axes), np.nan) if evidence is None
            else np.asarray(evidence, dtype=float))
    ended = (np.full((len(x), 1 + 2 * n_axes), np.nan) if outcome is None
             else np.asarray(outcome, dtype=float))
    forces = np.array([1.0 if axes is None else float(str(a).startswith("f"))
                       for a in (range(n_axes) if axes is None else axes)])
    return np.concatenate([x, np.tile(demo.ravel(), (len(x), 1)), conf, ended,
                           np.tile(forces, (len(x), 1)), rate[:, None]], axis=1)


@dataclass(frozen=True)
class StationRows:
    """:func:`station_rows` taken apart.

    Attributes:
        features: kind -> (n, feature width).
        demo: (n, 2 n_axes) ``ln`` of each run's demo's rises and drops.
        clicks: (n, 2, n_axes) each run's rises and drops as ratios to its demo's
            (:func:`mapcli.reasons.relative_transients`); (n, 0, n_axes) when
            ``transient`` is not among the kinds.
        evidence: (n, 2 + 4 n_axes) conformity evidence, nan where not known.
        outcome: (n, 1 + n_axes) outcome values (:func:`mapcli.outcome.outcome_of`).
        peaks: (n, n_axes) peak |wrench| (the outcome's).
        rates: (n,) wrench rate, Hz, nan where not known.
        forces: (n_axes,) which axes are forces (the others torques).
    """

    features: dict[str, np.ndarray]
    demo: np.ndarray
    clicks: np.ndarray
    evidence: np.ndarray
    outcome: np.ndarray
    peaks: np.ndarray
    rates: np.ndarray
    forces: tuple[bool, ...] = ()


def split_station_rows(x: np.ndarray, kinds: Any) -> StationRows:
    """:func:`station_rows` back to its parts."""
    from mapcli.features import feature_width
    from mapcli.validation import split_kinds

    x = np.asarray(x)
    n_axes = (x.shape[1] - 4) // (sum(feature_width(k, 1) for k in kinds) + 9)
    forces_start = x.shape[1] - 1 - n_axes
    outcome_start = forces_start - (1 + 2 * n_axes)
    conf_start = outcome_start - (2 + 4 * n_axes)
    demo_start = conf_start - 2 * n_axes
    demo = x[:, demo_start:conf_start]
    features = split_kinds(x[:, :demo_start], kinds)
    if "transient" not in features:
        clicks = np.zeros((len(x), 0, n_axes))
    else:
        own = features["transient"][:, n_axes:]   # ln R_k, ln D_k (features.py)
        clicks = np.exp(own - demo).reshape(len(x), 2, n_axes)
    ended = x[:, outcome_start:forces_start]
    forces = tuple(bool(v) for v in x[0, forces_start:-1]) if len(x) else (True,) * n_axes
    return StationRows(features, demo, clicks, x[:, conf_start:outcome_start],
                       ended[:, :1 + n_axes], ended[:, 1 + n_axes:], x[:, -1], forces)


def _good_runs_checks(train: StationRows, good: np.ndarray) -> Checks:
    """What ``train`` keeps of the good runs (``good`` (n,) bool over the rows), as a
    good-only model's :class:`Checks`: their conformity, their click range on the rows'
    (relative) scale judged on the push axis, and every run's rate."""
    from mapcli.conformity import CONFORMITY_RATE, evidence_names, fit_conformity
    from mapcli.decision import training_rate
    from mapcli.outcome import good_peaks, push_axis
    from mapcli.reasons import transient_range

    n_axes = train.demo.shape[1] // 2
    axes = tuple(str(k) for k in range(n_axes))
    known = good & np.all(np.isfinite(train.evidence), axis=1)
    conformity = fit_conformity(train.evidence[known], evidence_names(axes), CONFORMITY_RATE)
    clicks = (transient_range(train.clicks[good], axes, relative=True)
              if train.clicks.shape[1] and good.any() else None)
    rates = [None if np.isnan(r) else float(r) for r in train.rates]
    peaks = np.nan_to_num(train.peaks, nan=0.0)
    push = push_axis(good_peaks(peaks, good), _axis_names(train))
    return Checks(None, CONFORMITY_RATE, conformity, clicks, training_rate(rates), push=push)


def _axis_names(rows: StationRows) -> tuple[str, ...]:
    """Stand-in names of the rows' axes that say which are forces (``f0``) and which
    torques (``t3``), as :func:`mapcli.outcome.push_axis` reads them; ``0``, ``1``, ...
    when the rows do not say."""
    n_axes = rows.demo.shape[1] // 2
    return (tuple(f"f{k}" if force else f"t{k}" for k, force in enumerate(rows.forces))
            or tuple(str(k) for k in range(n_axes)))


def fit_station_checks(train: StationRows, labels: Any) -> tuple[str, Checks]:
    """What ``train`` keeps, from training rows: the chosen kind and its :class:`Checks`
    (the classifier, then :func:`_good_runs_checks` of the successes)."""
    from mapcli.decision import station_classifier
    from mapcli.labels import SUCCESS

    chosen = station_classifier(train.features, list(labels))
    good = _good_runs_checks(train, np.asarray(labels) == SUCCESS)
    return chosen.kind, replace(good, naive_bayes=chosen.naive_bayes,
                                threshold=chosen.threshold,
                                rate_matters=chosen.kind == "transient")


def good_only_predict(train_x: np.ndarray, train_y: Any, test_x: np.ndarray) -> np.ndarray:
    """:data:`~mapcli.validation.Predict` of the ``good_only`` row: ``train`` on the
    training rows' successes alone (a good-only model: conformity, clicks and rate, no
    classifier), then assess's verdict on each test row, as pass 1 / fail 0 (its
    p(success) is the conformity p-value, judged against the rate, not 0.5). Test runs
    against a demo the successes were not recorded against are judged by the good runs'
    conformity across demos (:mod:`mapcli.outcome`), as assess judges them. (m,)"""
    from mapcli.decision import station_feature_kinds
    from mapcli.labels import SUCCESS

    good = np.asarray(train_y) == SUCCESS
    kinds = station_feature_kinds()
    train = split_station_rows(np.asarray(train_x)[good], kinds)
    test = split_station_rows(test_x, kinds)
    checks = _good_only_checks(train)
    if checks is None:
        return np.ones(len(test_x))
    demos = {row.tobytes() for row in train.demo}
    transfer = _fit_transfer(train, [SUCCESS] * len(train.rates))
    transients = _transients(test)
    out = np.empty(len(test_x))
    for i in range(len(test_x)):
        if transfer is not None and test.demo[i].tobytes() not in demos:
            judged = _transfer_judge(test, i, transfer, checks, transients)
        else:
            judged = checks.judge(_row_evidence(test, i, "transient", demos))
        out[i] = float(judged.passed)
    return out


def _good_only_checks(train: StationRows) -> Checks | None:
    """A good-only model of rows that are all successes; None with too few of them."""
    checks = _good_runs_checks(train, np.ones(len(train.rates), dtype=bool))
    return None if checks.conformity is None else checks


def _row_evidence(rows: StationRows, i: int, kind: str, demos: set[bytes]) -> Evidence:
    """Test row ``i`` as the checks read it; conformity only against a training demo."""
    same_demo = rows.demo[i].tobytes() in demos
    known = same_demo and bool(np.all(np.isfinite(rows.evidence[i])))
    return Evidence(rows.features[kind][i], rows.evidence[i] if known else None,
                    rows.clicks[i] if rows.clicks.shape[1] else None,
                    None if np.isnan(rows.rates[i]) else float(rows.rates[i]))


def station_predict(train_x: np.ndarray, train_y: Any, test_x: np.ndarray) -> np.ndarray:
    """:data:`~mapcli.validation.Predict` of the ``mapcli`` row: ``train`` with its
    defaults on the training rows, then ``assess``'s verdict (:meth:`Checks.judge`) on
    each test row: the p(success) assess reports, a pass when ``>= ASSESS_THRESHOLD``.
    Rows (n, width) are :func:`station_rows`. Test runs against a demo the training runs
    were not against are judged as assess judges them, by :func:`transfer_checks`. (m,)"""
    from mapcli.decision import station_feature_kinds
    from mapcli.labels import SUCCESS

    if len(set(train_y)) < 2:
        return np.full(len(test_x), 1.0 if list(train_y)[0] == SUCCESS else 0.0)
    kinds = station_feature_kinds()
    train, test = split_station_rows(train_x, kinds), split_station_rows(test_x, kinds)
    kind, checks = fit_station_checks(train, train_y)
    demos = {row.tobytes() for row in train.demo}
    transfer = _fit_transfer(train, train_y)
    transients = _transients(test)
    out = np.empty(len(test_x))
    for i in range(len(test_x)):
        if transfer is not None and test.demo[i].tobytes() not in demos:
            out[i] = _transfer_judge(test, i, transfer, checks, transients).p_success
        else:
            out[i] = checks.judge(_row_evidence(test, i, kind, demos)).p_success
    return out


def _fit_transfer(train: StationRows, labels: Any) -> Any:
    """What assess judges another demo's runs by: the :class:`~mapcli.outcome.Transfer`
    of the training rows; None when their outcomes are not known."""
    from mapcli.conformity import CONFORMITY_RATE
    from mapcli.outcome import fit_transfer

    if not np.all(np.isfinite(train.outcome)):
        return None
    return fit_transfer(train.outcome, train.peaks, train.evidence, list(labels),
                        _axis_names(train), CONFORMITY_RATE, _transients(train))


def transfer_checks(transfer: Any, threshold: float, training_rate: TrainingRate | None = None,
                    peak: np.ndarray | None = None) -> Checks:
    """The :class:`Checks` another demo's runs are judged by (a
    :class:`~mapcli.outcome.Transfer`): its classifier on the runs' outcomes at the
    model's pass line, or for a good-only model the good runs' conformity across demos;
    then the clicks check against the good runs' rises and drops scaled to this run's
    ``peak`` |wrench| (n_axes,) on the push axis, the one column of its clicks (None: no
    clicks check); the rate check only keeps clicks from being compared at another rate
    (the outcome is not per sample)."""
    return Checks(transfer.naive_bayes, threshold,
                  transfer.conformity if transfer.conformity_applies else None,
                  None if peak is None else transfer.clicks_for(peak),
                  training_rate, rate_matters=False, push=0)


def _transfer_judge(rows: StationRows, i: int, transfer: Any, checks: Checks,
                    transients: np.ndarray | None) -> Judgement:
    """Test row ``i`` of another demo judged as assess judges it: the transfer checks
    (:func:`transfer_checks`, at ``checks``' line and rate, for this run's peak) on its
    outcome and clicks (``transients``: :func:`_transients` of the rows)."""
    conf = rows.evidence[i]
    known = transfer.conformity_applies and bool(np.all(np.isfinite(conf)))
    clicks = None if transients is None else transients[i][:, [transfer.push]]
    across = transfer_checks(transfer, checks.threshold, checks.training_rate,
                             None if clicks is None else rows.peaks[i])
    return across.judge(Evidence(rows.outcome[i],
                                 transfer.evidence(rows.outcome[i], conf) if known else None,
                                 clicks, None if np.isnan(rows.rates[i]) else float(rows.rates[i])))


def _transients(rows: StationRows) -> np.ndarray | None:
    """Each row's rises and drops in N or N·m (floored), from its conformity evidence and
    its demo's (n, 2, n_axes); None when the evidence is not known."""
    n_axes = rows.demo.shape[1] // 2
    own = rows.evidence[:, 2 + n_axes:2 + 3 * n_axes] + rows.demo
    if not np.all(np.isfinite(own)):
        return None
    return np.exp(own).reshape(len(own), 2, n_axes)


def weak_clicks(train_x: np.ndarray, train_y: Any, test_x: np.ndarray) -> np.ndarray:
    """Which test rows the clicks check fails, against the training successes' range of
    rises and drops relative to their demos', on their push axis (as ``train`` keeps it
    and ``assess`` applies it). Rows are :func:`station_rows`. (m,) bool"""
    from mapcli.decision import station_feature_kinds
    from mapcli.labels import SUCCESS

    kinds = station_feature_kinds()
    train, test = split_station_rows(train_x, kinds), split_station_rows(test_x, kinds)
    good = _good_runs_checks(train, np.asarray(train_y) == SUCCESS)
    if good.clicks is None:
        return np.zeros(len(test_x), dtype=bool)
    return np.array([weak_click(good.clicks, row, good.push) is not None
                     for row in test.clicks], dtype=bool)
