"""``assess`` as a library call: a loaded model (:class:`Assessor`) and the verdict on
one log or run (:class:`Assessment`), composed by :mod:`mapcli.verdict`."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from mapcli.band import SuccessBand, band_features
from mapcli.classifier import NaiveBayes
from mapcli.conformity import (
    Conformity,
    conformity_reason,
    evidence_bases,
)
from mapcli.decision import (
    TrainingRate,
    click_text,
    rate_text,
    unlike_text,
)
from mapcli.demos import (
    Demo,
    ignored_axes_warning,
)
from mapcli.errors import (
    naming,
)
from mapcli.features import (
    feature_names,
)
from mapcli.ingest import aligned_to, prepare_run
from mapcli.model.axes import AXES, axis_columns
from mapcli.outcome import OUTCOME_KIND, Transfer, outcome_of
from mapcli.reasons import (
    Reason,
    TransientRange,
    TransientReason,
    weak_click,
)
from mapcli.runs import Run, transients_of

# --- assessment ---------------------------------------------------------------
from mapcli.station.kinds import evidence_of, run_inputs, run_reasons
from mapcli.verdict import CLICKS, CONFORMITY, RATE, Checks, Evidence, transfer_checks


@dataclass(frozen=True)
class Assessment:
    """The verdict on one log."""

    log: str
    verdict: str            # "pass" | "fail"
    p_success: float
    features: tuple[float, ...]  # named by :attr:`feature_names`: one per axis of ``axes``
    feature_kind: str
    demo: str
    model: str
    elapsed_s: float
    warnings: tuple[str, ...]
    axes: tuple[str, ...] = AXES  # the demo's live (modelled) axes
    threshold: float = 0.5        # the pass line that decided: pass when p >= threshold
    p_classifier: float | None = None  # Naive Bayes's p, before the checks (None: good-only)
    threshold_from: str = "model"  # "model" (train's, see --max-escape) or "--threshold"
    review: str | None = None     # why a run p(success) would pass was failed instead
    guard: str | None = None      # which check wrote ``review``: "rate", "conformity", "clicks"
    reasons: tuple[Reason, ...] = ()
    """Rises and drops unlike the good runs', then where the run left the band
    (:mod:`mapcli.reasons`, :func:`~mapcli.reasons.ordered`). What the band and the good
    runs' range say, not the verdict: a PASS can carry reasons and a FAIL none."""
    run: Run | None = field(default=None, repr=False, compare=False)
    """The run as assessed (aligned to the demo): what a report picture draws."""

    @property
    def feature_names(self) -> tuple[str, ...]:
        """What each of :attr:`features` is (the axes; and their rises and drops for
        ``transient``, :func:`~mapcli.features.feature_names`)."""
        return feature_names(self.feature_kind, self.axes)

    def to_json(self) -> dict[str, Any]:
        return {
            "log": self.log,
            "verdict": self.verdict,
            "p_success": self.p_success,
            "p_classifier": self.p_classifier,
            "threshold": self.threshold,
            "threshold_from": self.threshold_from,
            "review": self.review,
            "features": dict(zip(self.feature_names, self.features, strict=True)),
            "feature_kind": self.feature_kind,
            "demo": self.demo,
            "model": self.model,
            "elapsed_s": round(self.elapsed_s, 3),
            "warnings": list(self.warnings),
            "reasons": [reason.to_json() for reason in self.reasons],
        }


@dataclass(frozen=True)
class AssessFailure:
    """A log that could not be assessed, with the operator-facing reason."""

    log: str
    error: str

    def to_json(self) -> dict[str, Any]:
        return {"log": self.log, "error": self.error}


@dataclass(frozen=True)
class Assessor:
    """A loaded model ready to assess runs against one demo."""

    model_dir: Path
    demo: Demo
    classifier: NaiveBayes | None  # None: a good-only model (conformity alone)
    feature_kind: str
    threshold: float = 0.5   # the model's pass line (train, --max-escape)
    success_band: SuccessBand | None = None  # the training successes' band (``band`` kind)
    class_counts: Mapping[str, int] = field(default_factory=dict)  # label -> training runs
    transient_range: TransientRange | None = None  # the successes' rises and drops (reasons)
    training_rate: TrainingRate | None = None  # the training runs' wrench rate (None: no check)
    other_demo: str | None = None  # warning: the classifier was not trained against this demo
    conformity: Conformity | None = None  # the good runs' conformity (None: no check)
    trained_demos: tuple[str, ...] = ()  # the demos the training runs were against
    demo_logs: Mapping[str, str] = field(default_factory=dict)  # demo log sha256 -> demo name
    transfer: Transfer | None = None  # judges runs of another demo (:mod:`mapcli.outcome`)

    @property
    def across_demos(self) -> bool:
        """Runs are judged by the transfer classifier: the demo is not one the classifier
        was trained against."""
        return self.other_demo is not None and self.transfer is not None

    def checks(self, peak: np.ndarray | None = None) -> Checks:
        """The model's parts as the verdict composes them (:class:`mapcli.verdict.Checks`):
        against another demo, :func:`mapcli.verdict.transfer_checks` for a run of ``peak``
        (n_axes,) |wrench| (None: without the clicks check)."""
        if self.across_demos:
            assert self.transfer is not None
            return transfer_checks(self.transfer, self.threshold, self.training_rate, peak)
        return Checks(self.classifier, self.threshold, self.conformity, self.transient_range,
                      self.training_rate, rate_matters=self.feature_kind == "transient",
                      push=self.push)

    @property
    def push(self) -> int:
        """The push axis, among the demo's modelled axes, whose drop the click guard
        judges: the transfer's (:func:`mapcli.outcome.push_axis` of the training
        successes; :func:`~mapcli.station.load_assessor` refuses a model without one)."""
        assert self.transfer is not None, "load_assessor reads the transfer of every model"
        return self.transfer.push

    def transfer_conformity(self, run: Run, features: np.ndarray, outcome: np.ndarray
                            ) -> np.ndarray | None:
        """Against another demo: the run's conformity evidence across demos
        (:meth:`mapcli.outcome.Transfer.evidence` of its ``outcome``), or None when the
        check does not apply there (a model with a classifier)."""
        assert self.transfer is not None
        if not self.transfer.conformity_applies:
            return None
        transient = (features if self.feature_kind == "transient"
                     else run_inputs(self.demo, run, "transient"))
        return self.transfer.evidence(outcome, evidence_of(self.demo, run, transient))

    def conformity_evidence(self, run: Run, features: np.ndarray) -> np.ndarray | None:
        """The run's conformity evidence, or None when the check does not apply: no check
        in the model, or a demo the good runs were not recorded against."""
        if self.conformity is None or self.other_demo is not None:
            return None
        transient = (features if self.feature_kind == "transient"
                     else run_inputs(self.demo, run, "transient"))
        return evidence_of(self.demo, run, transient)

    def weak_click(self, run: Run) -> TransientReason | None:
        """The click guard (:func:`mapcli.reasons.weak_click`): the run's drop on the push
        axis far weaker than every good run's, or None (also without a range, or for a run
        file without transients)."""
        if self.transient_range is None:
            return None
        columns = list(axis_columns(self.demo.axes))
        return weak_click(self.transient_range, transients_of(run)[:, columns], self.push)

    def assess(self, path: str | Path, *, threshold: float | None = None,
               jobs: int | None = None, recover: bool = False) -> Assessment:
        """Assess one log (``.mcap``, rosbag2 directory or run ``.npz``); ``threshold``
        None: the model's pass line. Read with the demo's ingest settings, then
        :meth:`assess_run`.

        Raises:
            MapcliError: the log cannot be read or assessed (naming it).
        """
        started = time.perf_counter()
        with naming(path):
            run = prepare_run(path, self.demo, recover=recover)
            result = self.assess_run(run, log=str(path), threshold=threshold, jobs=jobs)
        return replace(result, elapsed_s=time.perf_counter() - started)

    def assess_run(self, run: Run, *, log: str | None = None, threshold: float | None = None,
                   jobs: int | None = None) -> Assessment:
        """Assess a run already in memory (:func:`mapcli.ingest.ingest` of a log, read with
        the demo's settings ``self.demo.settings``, or a loaded run ``.npz``): aligned onto
        the demo's steps unless it is already (:func:`~mapcli.ingest.aligned_to`), then
        judged as :meth:`assess` judges a log. ``log``: the name the assessment carries
        (default: the log the run was ingested from).

        Raises:
            MapcliError: the run cannot be assessed (e.g. a sensor fault).
        """
        started = time.perf_counter()
        name = run.meta.source.path if log is None else log
        feature_kind = OUTCOME_KIND if self.across_demos else self.feature_kind
        with naming(name or None):
            run = aligned_to(run, self.demo)
            features = assess_features(self, run, jobs=jobs)  # also the sensor check
            columns = list(axis_columns(self.demo.axes))
            clicks = transients_of(run)[:, columns]
            if self.across_demos:  # judged by how it ended, its clicks on the push axis
                assert self.transfer is not None
                ended = outcome_of(run, columns)
                conformity = self.transfer_conformity(run, features, ended.values)
                features, checks = ended.values, self.checks(ended.peak)
                clicks = clicks[:, [self.transfer.push]]
            else:
                checks = self.checks()
                conformity = self.conformity_evidence(run, features)
            evidence = Evidence(features, conformity, clicks, run.meta.wrench_rate_hz)
            off_rate = checks.off_rate(evidence)  # then the rises and drops are not comparable
            reasons = run_reasons(self.demo, run, self.success_band,
                                  None if off_rate else self.transient_range)
        warnings = list(run.warnings)
        demo_log = self.demo_logs.get(run.meta.source.sha256 or "")
        if demo_log is not None:
            warnings.append(demo_log_text(demo_log))
        if self.other_demo:
            warnings.append(self.other_demo)
        if run.meta.recovered:
            warnings.append("log was damaged: assessed what could be recovered (--recover)")
        ignored = ignored_axes_warning(self.demo, run)
        if ignored:
            warnings.append(ignored)
        source = "model" if threshold is None else "--threshold"
        judged = checks.judge(evidence, threshold)
        line, p = judged.threshold, judged.p_success
        p_nb = judged.p_classifier
        review, guard, rate_line = None, None, None
        rate, trained = run.meta.wrench_rate_hz, self.training_rate
        if off_rate and rate is not None and trained is not None:
            rated = self.feature_kind == "transient"
            consequence = ("the click features depend on the rate, so the run is failed for "
                           "review, not passed" if rated and (p_nb is None or p_nb >= line) else
                           "the click features depend on the rate, so its FAIL is not to "
                           "be trusted either" if rated else
                           "its rises and drops depend on the rate, so they are not "
                           "compared with the good runs'")
            rate_line = rate_text(rate, trained, consequence)
            warnings.append(rate_line)
        unlike = judged.finding(CONFORMITY)
        unlike_reason = None
        if unlike is not None:
            assert checks.conformity is not None
            bases = evidence_bases(self.demo.run, self.demo.axes)
            if self.across_demos and self.transfer is not None:
                bases = self.transfer.bases(bases)
            unlike_reason = conformity_reason(unlike.detail, checks.conformity.names, bases)
        if judged.findings and judged.findings[0].check == CLICKS:  # its reason first
            weak = judged.findings[0].detail
            rest = tuple(r for r in reasons if not (
                isinstance(r, TransientReason)
                and (r.axis, r.change, r.direction) == (weak.axis, weak.change, weak.direction)))
            reasons = (weak, *(() if unlike_reason is None else (unlike_reason,)), *rest)
        elif unlike_reason is not None:
            reasons = (unlike_reason, *reasons)
        if judged.findings and (p_nb is None or p_nb >= line):
            first = judged.findings[0]
            guard = first.check
            review = (rate_line if first.check == RATE
                      else click_text(first.detail) if first.check == CLICKS
                      else unlike_text(unlike_reason.text) if unlike_reason is not None
                      else None)
            if first.check != RATE and review is not None:
                warnings.append(review)
        return Assessment(
            log=name, verdict="pass" if judged.passed else "fail",
            p_success=p, p_classifier=p_nb, threshold=line, threshold_from=source,
            review=review, guard=guard,
            features=tuple(float(v) for v in features), feature_kind=feature_kind,
            demo=self.demo.name, model=str(self.model_dir),
            elapsed_s=time.perf_counter() - started, warnings=tuple(warnings),
            axes=self.demo.axes, reasons=reasons, run=run)


def assess_features(assessor: Assessor, run: Run, *, jobs: int | None = None) -> np.ndarray:
    """The (n_axes,) features of ``run`` (aligned to the assessor's demo) for its
    classifier: for ``band``, against the band of all the training successes."""
    inputs = run_inputs(assessor.demo, run, assessor.feature_kind, jobs=jobs)
    if assessor.success_band is None or assessor.feature_kind != "band":
        return inputs
    half = inputs.shape[-1] // 2
    return band_features(assessor.success_band, inputs[:, :half], inputs[:, half:])


def demo_log_text(name: str) -> str:
    """The warning for a log that is the model's demonstration ``name`` (the same bytes):
    it is the reference the runs are compared with, not a part (e.g. ``DIR/*.mcap``
    taking in ``demo.mcap``)."""
    return (f"this log is the model's demonstration (demo {name!r}, the same sha256): its "
            "verdict says nothing about a part; leave it out of the logs assessed (e.g. "
            "DIR/rep_*.mcap, not DIR/*.mcap)")


def other_demo_text(name: str, trained: Sequence[str]) -> str:
    """The warning for runs assessed against a demo the classifier was not trained
    against: they are judged by how they ended (:mod:`mapcli.outcome`; the numbers are
    docs/evaluation.md's ``demos`` rows)."""
    return (f"the classifier was trained against demo {', '.join(trained)}, not {name!r}: "
            "the run is judged by how it ended (distance to the goal, final wrench) against "
            "the training runs, not by the full check (the classifier's features and the "
            "good runs' conformity move with the demo; on "
            "simulated logs 1-5 % of another demo's failures passed and 10-18 % of its good "
            f"runs failed); label runs of {name!r} and train on them with the others "
            "(labels.csv's demo column) for the full check")
