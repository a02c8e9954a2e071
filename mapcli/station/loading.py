"""Loading a trained model for assessment: the one door through which a model file
is read, checked, and (for files from an older mapcli) accepted or refused with
"retrain"."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from mapcli.band import SuccessBand
from mapcli.classifier import NaiveBayes
from mapcli.conformity import (
    Conformity,
)
from mapcli.decision import (
    TrainingRate,
)
from mapcli.demos import (
    load_demo,
)
from mapcli.errors import (
    ModelError,
    UnknownFeatureKind,
    UnsafeModelFile,
    naming,
)
from mapcli.features import (
    check_feature_kind,
    feature_width,
)
from mapcli.model.axes import AXES
from mapcli.model_store import (
    CLASSIFIER_FILE,
    load_joblib,
    read_model,
)
from mapcli.outcome import Transfer
from mapcli.reasons import (
    TransientRange,
)
from mapcli.station.assessor import Assessor, other_demo_text
from mapcli.station.kinds import clicks_for, with_pose_tf


def load_assessor(model_dir: str | Path, *, demo: str | None = None,
                  pose_tf: str | None = None) -> Assessor:
    """Load and verify a trained model for assessment.

    ``pose_tf``: read the logs' pose from this TF chain (``PARENT:CHILD``); None: the
    chain the classifier was trained with (``train --pose-tf``), else the demo's settings.

    Raises:
        ModelError: no classifier yet, the demo re-fitted after training ("retrain"),
            unknown demo, or a damaged model.
    """
    snapshot = read_model(model_dir)
    entry = snapshot.classifier
    if not entry:
        raise ModelError("model has no classifier yet", path=snapshot.path,
                         hint="run `mapcli train` first")
    name = demo or entry.default_demo
    loaded = load_demo(snapshot, name)
    trained = entry.trained_against
    retrain = "retrain: run `mapcli train` again"
    if name in trained and trained[name] != loaded.fingerprint:
        raise ModelError(f"demo {name!r} was re-fitted after the classifier was trained",
                         path=snapshot.path, hint=retrain)
    try:
        payload = load_joblib(snapshot.files[CLASSIFIER_FILE], snapshot.path / CLASSIFIER_FILE)
        classifier = (None if payload["naive_bayes"] is None
                      else NaiveBayes.from_dict(payload["naive_bayes"]))
        kind = str(payload["feature_kind"])
        axes = tuple(str(a) for a in payload.get("axes", AXES))
        threshold = float(payload.get("threshold", 0.5))
    except UnsafeModelFile:
        raise
    except Exception:
        raise ModelError("classifier cannot be loaded (classifier.joblib is not what mapcli "
                         "writes)",
                         path=snapshot.path, hint=retrain) from None
    try:
        check_feature_kind(kind)
    except UnknownFeatureKind as exc:
        raise ModelError(f"the classifier was trained on features of unknown kind {kind!r} "
                         f"(this mapcli computes {', '.join(exc.known)})",
                         path=snapshot.path, hint=retrain) from None
    if kind != entry.feature_kind:
        raise ModelError(f"the classifier was trained on {kind!r} features but the manifest "
                         f"says {entry.feature_kind!r}", path=snapshot.path, hint=retrain)
    if classifier is None and "conformity" not in payload:
        raise ModelError("a good-only model (no classifier) holds no conformity of the good "
                         "runs", path=snapshot.path, hint=retrain)
    if classifier is not None and classifier.theta.shape[1] != feature_width(kind, len(axes)):
        raise ModelError(f"the classifier was trained on {classifier.theta.shape[1]} features "
                         f"per run, this mapcli computes {feature_width(kind, len(axes))}"
                         + (f" (one per axis {' '.join(axes)})" if axes != AXES else ""),
                         path=snapshot.path, hint=retrain)
    if axes != loaded.axes:
        raise ModelError(f"the classifier was trained on wrench axes {' '.join(axes)} but demo "
                         f"{name!r} models {' '.join(loaded.axes)}", path=snapshot.path,
                         hint="assess against a demo with the same axes, or retrain")
    if not 0.0 <= threshold <= 1.0:
        raise ModelError(f"the classifier's pass line {threshold!r} is not a probability",
                         path=snapshot.path, hint=retrain)
    if kind == "band":
        band: SuccessBand | None = _success_band(payload, snapshot.path)
    elif isinstance(payload.get("band"), dict) and payload.get("band_demo") == name:
        band = _success_band(payload, snapshot.path)  # for the reasons only
    else:
        band = None
    if band is not None and band.mean.shape != (loaded.model.n_steps, len(axes)):
        raise ModelError(f"the success band covers {band.mean.shape[0]} steps of "
                         f"{band.mean.shape[1]} axes but demo {name!r} has "
                         f"{loaded.model.n_steps} steps of {len(axes)}", path=snapshot.path,
                         hint=retrain)
    clicks = clicks_for(loaded, _stored_transient_range(payload, snapshot.path, axes))
    rate = _stored_training_rate(payload, snapshot.path)
    loaded = with_pose_tf(loaded, pose_tf or entry.pose_tf)
    counts = dict(Counter(str(label) for label in payload.get("labels", [])))
    # (a manifest from before trained_against was recorded names none: no warning)
    other = None if name in trained or not trained else other_demo_text(name, sorted(trained))
    conformity = None
    if "conformity" in payload:
        with naming(snapshot.path):
            conformity = Conformity.from_dict(payload["conformity"])
        if len(conformity.names) != 2 + 4 * len(axes):
            raise ModelError("the good runs' conformity in classifier.joblib does not match "
                             "the classifier's axes", path=snapshot.path, hint=retrain)
    # runs of another demo are judged by the transfer classifier (mapcli.outcome); the
    # station's own runs' click guard by its push axis
    _refuse_older(payload, "transfer", "transfer classifier (it judges runs of another "
                  "demo, and its push axis is the one the click guard judges)", snapshot.path)
    with naming(snapshot.path):
        transfer = Transfer.from_dict(payload["transfer"])
    if len(transfer.scale) != len(axes):
        raise ModelError("the transfer classifier in classifier.joblib does not match "
                         "the classifier's axes", path=snapshot.path, hint=retrain)
    demo_logs = {str(d.source["sha256"]): demo_name
                 for demo_name, d in sorted(snapshot.manifest.demos.items())
                 if d.source.get("sha256")}
    return Assessor(Path(model_dir), loaded, classifier, kind, threshold, band, counts,
                    clicks, rate, other, conformity, tuple(sorted(trained)), demo_logs,
                    transfer)


def _stored_training_rate(payload: Any, model_dir: Path) -> TrainingRate:
    """The training runs' wrench rate ``train`` stored.

    Raises:
        ModelError: none (a model trained by an older mapcli: retrain), or damaged.
    """
    _refuse_older(payload, "wrench_rate", "record of the training runs' wrench rate", model_dir)
    try:
        return TrainingRate.from_dict(payload["wrench_rate"])
    except ValueError:
        raise ModelError("the training runs' wrench rate in classifier.joblib is damaged",
                         path=model_dir, hint="retrain: run `mapcli train` again") from None


def _refuse_older(payload: Any, key: str, what: str, model_dir: Path) -> None:
    """The one door for a classifier from an older mapcli: what it lacks (the good runs'
    rises and drops relative to their demo, the training rate) is refused here, with
    "retrain", instead of each check doing without it."""
    if key not in payload:
        raise ModelError(f"the classifier was trained by an older mapcli: it holds no {what}",
                         path=model_dir, hint="retrain: run `mapcli train` again")


def _stored_transient_range(payload: Any, model_dir: Path, axes: tuple[str, ...]
                            ) -> TransientRange:
    """The good runs' rises and drops ``train`` stored, relative to their demos'.

    Raises:
        ModelError: none or in newtons (a model trained by an older mapcli), or damaged.
    """
    _refuse_older(payload, "transients", "range of the good runs' rises and drops", model_dir)
    retrain = "retrain: run `mapcli train` again"
    try:
        stored = TransientRange.from_dict(payload["transients"])
    except ModelError:
        raise ModelError("the good runs' rises and drops in classifier.joblib are damaged "
                         "(wrong shapes or values)", path=model_dir, hint=retrain) from None
    if stored.axes != axes:
        raise ModelError(f"the good runs' rises and drops cover axes {' '.join(stored.axes)} "
                         f"but the classifier {' '.join(axes)}", path=model_dir, hint=retrain)
    if not stored.relative:
        raise ModelError("the classifier was trained by an older mapcli: its good runs' rises "
                         "and drops are in newtons, not relative to their demo",
                         path=model_dir, hint=retrain)
    return stored


def _success_band(payload: Any, model_dir: Path) -> SuccessBand:
    """The ``band`` classifier's success band, checked (shapes, finite, var >= 0)."""
    retrain = "retrain: run `mapcli train` again"
    if not isinstance(payload, dict) or not isinstance(payload.get("band"), dict):
        raise ModelError("the classifier was trained on band features but classifier.joblib "
                         "holds no success band", path=model_dir, hint=retrain)
    try:
        return SuccessBand.from_dict(payload["band"])
    except ModelError:
        raise ModelError("the success band in classifier.joblib is damaged (wrong shapes or "
                         "values)", path=model_dir, hint=retrain) from None
