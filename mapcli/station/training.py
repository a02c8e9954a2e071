"""``train`` as a library call: the classifier, the good runs' conformity and click
range, and the training rate, from labelled reproductions (seed eqs. 7-8)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from mapcli import numbers
from mapcli.conformity import (
    CONFORMITY_RATE,
    MIN_GOOD_RUNS,
    Conformity,
    evidence_names,
    fit_conformity,
)
from mapcli.decision import (
    KindChoice,
    held_out_warnings,
    odd_rates,
    station_classifier,
    station_feature_kinds,
    training_rate,
)
from mapcli.demos import (
    Demo,
    check_same_axes,
    load_demo,
)
from mapcli.errors import (
    LabelsError,
    ModelError,
    UsageError,
    naming,
)
from mapcli.features import (
    DEFAULT_FEATURE_KIND,
)
from mapcli.ingest import prepare_run
from mapcli.labels import FAILURE, SUCCESS, LabelledLog, check_training_set
from mapcli.metrics import ReliabilityBin, reliability, verdict_stats
from mapcli.model.axes import AXES, axis_columns
from mapcli.model_store import (
    CLASSIFIER_FILE,
    ClassifierEntry,
    dump_joblib,
    read_model,
    utc_now,
    write_model,
    writer_lock,
)
from mapcli.outcome import Outcome, fit_transfer, outcome_of
from mapcli.reasons import (
    click_guard_summary,
)
from mapcli.runs import transients_of

# --- training -----------------------------------------------------------------
from mapcli.station.kinds import (
    clicks_for,
    evidence_of,
    kind_features,
    reasons_band,
    relative_clicks,
    run_kind_inputs,
    transient_range_of,
    with_pose_tf,
)
from mapcli.validation import confusion


@dataclass(frozen=True)
class TrainSummary:
    """What ``train`` did and how well the classifier separates its own data."""

    model_dir: Path
    demo: str
    feature_kind: str
    n_success: int
    n_failure: int
    train_accuracy: float
    loo_accuracy: float
    loo_confusion: np.ndarray       # (2, 2) rows actual success/failure, cols predicted
    feature_means: dict[str, np.ndarray]  # label -> (n_axes,)
    elapsed_s: float
    axes: tuple[str, ...] = AXES    # the features' axes (the demo's live axes)
    threshold: float = 0.5          # the pass line stored in the model
    max_escape: float | None = None  # what the pass line was chosen for (--max-escape)
    choice: KindChoice | None = None  # the candidates' CV accuracies, the kind kept
    loo_reliability: tuple[ReliabilityBin, ...] = ()  # leave-one-out p against the labels
    loo_brier: float = float("nan")   # the Brier score of the leave-one-out p
    warnings: tuple[str, ...] = ()    # decision.held_out_warnings: what the operator must know
    demos: tuple[str, ...] = ()       # every demo the runs were against (labels' demo column)
    conformity: Conformity | None = None  # the good runs' conformity (None: too few of them)
    good_only: bool = False               # trained on good runs alone: conformity only
    push_axis: str | None = None          # another demo's runs: their click on this axis

    @property
    def demos_text(self) -> str:
        """``demo default``, or ``demos default, second`` for runs of several demos."""
        names = self.demos or (self.demo,)
        return f"demo{'s' if len(names) > 1 else ''} {', '.join(names)}"


def _display_path(path: Path) -> str:
    """``path`` relative to the working directory when below it (keeps models reproducible)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def train(model_dir: str | Path, examples: Sequence[LabelledLog], *, demo: str = "default",
          kind: str | None = None, max_escape: float | None = None, jobs: int | None = None,
          recover: bool = False, pose_tf: str | None = None,
          conformity_rate: float = CONFORMITY_RATE,
          progress: Callable[[LabelledLog], None] | None = None) -> TrainSummary:
    """Train the Naive Bayes classifier on labelled reproductions (seed eqs. 7-8).

    ``kind`` None or ``"auto"``: chosen among
    :func:`~mapcli.decision.station_feature_kinds` by
    :func:`~mapcli.decision.station_classifier` (what ``evaluate``'s ``mapcli`` row
    measures); ``max_escape``: the pass line (:func:`mapcli.decision.escape_threshold`).
    ``pose_tf``: the reproductions' pose is this TF chain (``PARENT:CHILD``), whatever
    the demo was ingested with; stored in the classifier entry, so ``assess`` reads
    its logs the same way. ``conformity_rate``: the false-reject rate the conformity
    check's limit allows (:mod:`mapcli.conformity`).
    """
    kinds = station_feature_kinds(kind)
    if not 0.0 < conformity_rate < 0.5:
        raise UsageError(f"--conformity-rate {conformity_rate:g} is not between 0 and 0.5",
                         hint="give the share of good parts the check may fail, e.g. 0.02")
    check_training_set(examples, good_only_min=MIN_GOOD_RUNS)
    started = time.perf_counter()
    directory = Path(model_dir)
    with writer_lock(directory):
        if not directory.exists():  # checked under the lock: no writer is mid-swap
            raise ModelError("no model directory", path=directory,
                             hint=f"run `mapcli fit-demo DEMO.mcap -m {directory}` first")
        snapshot = read_model(directory)
        demos: dict[str, Demo] = {}
        # The success band is kept for every kind: the reasons are judged against it.
        need = tuple(dict.fromkeys((*kinds, "band", "transient")))  # transient: conformity
        rows: dict[str, list[np.ndarray]] = {k: [] for k in need}
        logs: list[dict[str, Any]] = []
        clicks: list[np.ndarray] = []  # each success's (2, 6) transients relative to its
        # demo's: for the reasons and the click check
        rates: list[float | None] = []  # each run's wrench rate, Hz
        good_evidence: list[np.ndarray] = []  # each success's conformity evidence
        evidence: list[np.ndarray] = []  # every run's conformity evidence (the transfer)
        outcomes: list[Outcome] = []  # every run's outcome (the transfer classifier)
        transients: list[np.ndarray] = []  # every run's (2, n_axes) rises and drops
        for example in examples:
            name = example.demo or demo
            if name not in demos:
                demos[name] = with_pose_tf(load_demo(snapshot, name), pose_tf)
                check_same_axes(demos, snapshot.path)
            with naming(example.path):
                run = prepare_run(example.path, demos[name], recover=recover)
                for k, values in run_kind_inputs(demos[name], run, need, jobs=jobs).items():
                    rows[k].append(values)
            evidence.append(evidence_of(demos[name], run, rows["transient"][-1]))
            outcomes.append(outcome_of(run, axis_columns(demos[name].axes)))
            transients.append(transients_of(run)[:, list(axis_columns(demos[name].axes))])
            if example.label == SUCCESS:
                clicks.append(relative_clicks(run, demos[name]))
                good_evidence.append(evidence[-1])
            rates.append(run.meta.wrench_rate_hz)
            logs.append({"path": _display_path(example.path), "label": example.label, "demo": name,
                         "sha256": run.meta.source.sha256})
            if progress is not None:
                progress(example)
        check_one_rate(examples, rates)
        labels = [example.label for example in examples]
        axes = next(iter(demos.values())).axes
        conformity = fit_conformity(np.stack(good_evidence), evidence_names(axes),
                                    conformity_rate)
        good_only = FAILURE not in labels
        if good_only:
            assert conformity is not None  # check_training_set: at least MIN_GOOD_RUNS
            kind = DEFAULT_FEATURE_KIND
            features = np.stack(rows[kind])
            nb, threshold, max_escape = None, conformity.rate, None
            loo = conformity.held_out_p()
            train_p = np.array([conformity.p_value(float(conformity.score(e)))
                                for e in good_evidence])
            choice_dict: dict[str, Any] | None = None
            choice = None
        else:
            seen = {k: kind_features(k, rows[k], labels) for k in kinds}
            chosen = station_classifier(
                {k: v.features for k, v in seen.items()}, labels, max_escape=max_escape,
                held_out_by={k: (v.inputs, v.predict) for k, v in seen.items() if v.band})
            kind = chosen.kind
            features = seen[kind].features
            nb, threshold = chosen.naive_bayes, chosen.threshold
            loo = chosen.held_out_p
            train_p = nb.p_success(features)
            choice, choice_dict = chosen.choice, chosen.choice.to_dict()
        classifier_payload = {
            "naive_bayes": None if nb is None else nb.to_dict(),
            "feature_kind": kind,
            "threshold": threshold,
            "max_escape": max_escape,
            "feature_choice": choice_dict,
            "axes": list(axes),
            "features": features.tolist(),
            "labels": labels,
            "logs": logs,
            "loo_p_success": loo.tolist(),
        }
        band = (seen[kind].band if kind == "band" and not good_only
                else reasons_band(demos, rows["band"], labels))
        if band is not None:
            classifier_payload["band"] = band.to_dict()
            classifier_payload["band_demo"] = next(iter(demos))
        good_clicks = transient_range_of(clicks, axes)
        classifier_payload["transients"] = good_clicks.to_dict()
        guard_clicks = clicks_for(demos[demo], good_clicks) if demo in demos else None
        trained_rate = training_rate(rates)
        if trained_rate is not None:
            classifier_payload["wrench_rate"] = trained_rate.to_dict()
        if conformity is not None:
            classifier_payload["conformity"] = conformity.to_dict()
        transfer = fit_transfer(np.stack([o.values for o in outcomes]),
                                np.stack([o.peak for o in outcomes]), np.stack(evidence),
                                labels, axes, conformity_rate, np.stack(transients))
        classifier_payload["transfer"] = transfer.to_dict()
        classifier_payload["outcomes"] = np.stack([o.values for o in outcomes]).tolist()
        files = dict(snapshot.files)
        files[CLASSIFIER_FILE] = dump_joblib(classifier_payload)
        now = utc_now()
        classifier = ClassifierEntry(
            file=CLASSIFIER_FILE, feature_kind=kind, default_demo=demo,
            trained_against={name: d.fingerprint for name, d in sorted(demos.items())},
            n_success=labels.count(SUCCESS), n_failure=labels.count(FAILURE),
            loo_accuracy=float(np.mean((loo >= threshold) == (np.array(labels) == SUCCESS))),
            trained=now, threshold=threshold, max_escape=max_escape,
            feature_choice=choice_dict, pose_tf=pose_tf,
            wrench_rate_hz=None if trained_rate is None else trained_rate.median_hz,
            variance_prior_runs=None if nb is None else nb.prior_runs,
            click_guard=(None if guard_clicks is None
                         else click_guard_summary(guard_clicks, demo, transfer.push)),
            conformity=None if conformity is None else conformity_summary(conformity),
            transfer={"push": axes[transfer.push], "clicks": transfer.clicks is not None})
        manifest = replace(snapshot.manifest, updated=now, classifier=classifier)
        write_model(directory, manifest, files)
    actual = np.array(labels) == SUCCESS
    return TrainSummary(
        model_dir=directory, demo=demo, feature_kind=kind,
        n_success=int(actual.sum()), n_failure=int((~actual).sum()),
        train_accuracy=float(np.mean((train_p >= threshold) == actual)),
        loo_accuracy=float(np.mean((loo >= threshold) == actual)),
        loo_confusion=confusion(labels, loo, threshold),
        threshold=threshold, max_escape=max_escape, choice=choice,
        feature_means={label: features[np.array(labels) == label].mean(axis=0)
                       for label in (SUCCESS, FAILURE) if label in labels},
        elapsed_s=time.perf_counter() - started, axes=axes,
        loo_reliability=reliability(labels, loo),
        loo_brier=verdict_stats(labels, loo).brier,
        warnings=(*held_out_warnings(loo, labels, threshold),
                  *([] if conformity is not None else [_no_conformity_text(labels)]),
                  *([GOOD_ONLY_TEXT] if good_only else [])),
        good_only=good_only,
        demos=tuple(sorted(demos)), conformity=conformity,
        push_axis=axes[transfer.push],
    )


GOOD_ONLY_TEXT = ("trained on good runs only: a part passes when it looks like them "
                  "(conformity alone, no classifier); label failed runs too and train again "
                  "to add the classifier")


def _no_conformity_text(labels: Sequence[str]) -> str:
    n = list(labels).count(SUCCESS)
    return (f"only {n} good runs: the conformity check (PASS only for runs like the good "
            f"ones) needs at least {MIN_GOOD_RUNS}, so a failure unlike every labelled one "
            "may pass; label more good runs and train again")


def conformity_summary(conformity: Conformity) -> dict[str, Any]:
    """The manifest's summary of the conformity check (what ``info`` shows)."""
    return {"rate": conformity.rate, "limit": conformity.limit, "n_runs": conformity.n_runs,
            "held_out_failed": conformity.held_out_failed}


def check_one_rate(examples: Sequence[LabelledLog], rates: Sequence[float | None]) -> None:
    """Refuse training runs logged at different wrench rates (more than
    :data:`~mapcli.decision.RATE_TOLERANCE` from their median): their rises and drops
    (the ``transient`` features and the reasons' range) are per sample, so not
    comparable. Runs without a rate (older run files) are not checked.

    Raises:
        LabelsError: naming the odd logs and their rates.
    """
    known = [(example, rate) for example, rate in zip(examples, rates, strict=True)
             if rate is not None]
    if not known:
        return
    odd = odd_rates([rate for _, rate in known])
    if not odd:
        return
    median = numbers.median([rate for _, rate in known])
    named = ", ".join(f"{known[i][0].path} ({known[i][1]:.4g} Hz)" for i in odd[:3])
    more = f" and {len(odd) - 3} more" if len(odd) > 3 else ""
    sources = {example.source for example in examples}
    raise LabelsError(
        f"{len(odd)} of {len(known)} training runs were logged at another wrench rate than "
        f"the others' {median:.4g} Hz: {named}{more}; their rises and drops (the click "
        "features) are not comparable", path=next(iter(sources)) if len(sources) == 1 else None,
        hint="train on runs logged at one rate (leave those out, or log them again)")
