"""`mapcli evaluate`: the seed's evaluation protocols, every feature kind and the baselines.

A dataset directory holds one demonstration (``demo.mcap``) and a ``labels.csv``
of its reproductions (the ``sample_logs`` layout). Protocols (seed Section IV):

* ``states``: within one dataset, cross-validation of the classifier over that
  demo's reproductions (leave-one-out, or ``folds`` stratified-free contiguous folds).
  The seed's "generalization to start & target states" (Table II).
* ``demos``: train on one dataset's reproductions (features relative to its demo)
  and assess the reproductions of every other dataset of the same task (features
  relative to their own demo). The seed's "generalization to demonstrations".
* ``loo``: leave-one-out over one dataset with its confusion matrix (Tables III, IV).

Every run's six GPs are fitted once; all feature kinds come from the same fits,
and the features are cached on disk per (log sha256, demo sha256, settings,
mapcli version) so that comparing kinds or protocols does not refit.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mapcli import __version__, validation
from mapcli.baselines import DtwNearestNeighbour, EnvelopeCheck
from mapcli.demos import Demo
from mapcli.errors import LabelsError, UsageError
from mapcli.features import FEATURE_KINDS, similarity_features
from mapcli.ingest import IngestSettings, ingest
from mapcli.labels import SUCCESS, read_labels
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import InputScaling
from mapcli.runs import Run
from mapcli.validation import confusion

PROTOCOLS = ("states", "demos", "loo")
BASELINES = ("envelope", "dtw_1nn")

# The seed's published accuracies (Table II: states / demos per dataset; Table III: loo).
SEED_RESULTS: dict[str, dict[str, list[float]]] = {
    "square_snap_fit": {"states": [0.90, 0.80, 0.95], "demos": [0.75, 0.75, 1.00]},
    "round_snap_fit": {"states": [0.80, 0.85, 0.75], "demos": [0.75, 0.75, 0.70]},
    "screwing": {"states": [0.80, 0.75, 0.75], "demos": [0.85, 0.75, 0.85]},
    "tweeter_snap_fit": {"loo": [0.9333]},
    "speaker_screwing": {"loo": [0.80]},
}


@dataclass(frozen=True)
class Dataset:
    """One demonstration and its labelled reproductions."""

    task: str
    name: str
    demo_path: Path
    logs: tuple[Path, ...]
    labels: tuple[str, ...]


def load_dataset(directory: str | Path) -> Dataset:
    """A dataset dir: ``demo.mcap`` (or ``demo.npz``) and ``labels.csv``; task = parent dir name."""
    path = Path(directory)
    demos = [p for p in (path / "demo.mcap", path / "demo.npz") if p.exists()]
    if not path.is_dir() or not demos:
        raise UsageError("not a dataset directory (no demo.mcap)", path=path,
                         hint="give folders holding demo.mcap and labels.csv")
    if not (path / "labels.csv").is_file():
        raise LabelsError("dataset has no labels.csv", path=path,
                          hint="add labels.csv with columns log,label")
    rows = read_labels(path / "labels.csv")
    return Dataset(task=path.resolve().parent.name, name=path.name, demo_path=demos[0],
                   logs=tuple(r.path for r in rows), labels=tuple(r.label for r in rows))


@dataclass(frozen=True)
class FeaturizedDataset:
    """A dataset with every reproduction's features (all kinds) and aligned wrench."""

    dataset: Dataset
    features: dict[str, np.ndarray]  # kind -> (n_runs, 6)
    wrenches: np.ndarray             # (n_runs, N, 6), aligned to the dataset's demo
    labels: tuple[str, ...]


_NOT_IN_FEATURES = ("cli.py", "__main__.py", "tables.py", "pictures.py", "metrics.py", "sim")
"""Parts of the package (files, or folders) that cannot change a cached feature:
the command line, presentation and the simulator."""


def feature_modules() -> list[Path]:
    """Every module of the package that could change a feature (all but
    :data:`_NOT_IN_FEATURES`), relative to the package, sorted."""
    package = Path(__file__).resolve().parent
    return sorted(path.relative_to(package) for path in package.rglob("*.py")
                  if path.relative_to(package).parts[0] not in _NOT_IN_FEATURES)


@functools.lru_cache(maxsize=1)
def _method_fingerprint() -> str:
    """sha256 over :func:`feature_modules`, each with its path: an edit to any refits."""
    package = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for rel in feature_modules():
        digest.update(rel.as_posix().encode() + b"\0" + (package / rel).read_bytes())
    return digest.hexdigest()


def _cache_key(log_sha: str, demo_sha: str, settings: IngestSettings) -> str:
    text = json.dumps([log_sha, demo_sha, settings.__dict__, __version__, _method_fingerprint()],
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _file_sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def featurize(dataset: Dataset, *, settings: IngestSettings = IngestSettings(),
              jobs: int | None = None, cache: Path | None = None,
              progress: Callable[[], None] | None = None) -> FeaturizedDataset:
    """Fit the demo and every reproduction once; compute all feature kinds."""
    demo_run = ingest(dataset.demo_path, settings)
    scaling = InputScaling.from_demo(demo_run.t, demo_run.position)
    demo_model = WrenchModel.fit(demo_run.t, demo_run.position, demo_run.orientation,
                                 demo_run.wrench, scaling, jobs=jobs)
    demo = Demo("default", demo_run, demo_model, settings, "")
    demo_sha = _file_sha(dataset.demo_path)
    rows: dict[str, list[np.ndarray]] = {kind: [] for kind in FEATURE_KINDS}
    wrenches = []
    for log in dataset.logs:
        entry = None
        cache_file = None
        if cache is not None:
            cache_file = cache / f"{_cache_key(_file_sha(log), demo_sha, settings)}.npz"
            if cache_file.exists():
                with np.load(cache_file) as data:
                    entry = {name: data[name] for name in data.files}
        if entry is None:
            run = ingest(log, settings, align_to=demo.run)
            entry = _features_of(demo, run, jobs)
            if cache_file is not None:
                cache_file.parent.mkdir(parents=True, exist_ok=True)
                tmp = cache_file.with_suffix(".tmp.npz")
                np.savez(tmp, allow_pickle=False, **entry)
                tmp.replace(cache_file)
        for kind in FEATURE_KINDS:
            rows[kind].append(entry[kind])
        wrenches.append(entry["wrench"])
        if progress is not None:
            progress()
    return FeaturizedDataset(dataset, {k: np.vstack(v) for k, v in rows.items()},
                             np.stack(wrenches), dataset.labels)


def _features_of(demo: Demo, run: Run, jobs: int | None) -> dict[str, np.ndarray]:
    model = WrenchModel.fit(run.t, run.position, run.orientation, run.wrench,
                            demo.model.scaling, jobs=jobs)
    out = {kind: similarity_features(demo.model, model, kind) for kind in FEATURE_KINDS}
    out["wrench"] = run.wrench
    return out


# --- protocols ----------------------------------------------------------------


@dataclass(frozen=True)
class Score:
    """Accuracy of one method on one split."""

    task: str
    protocol: str
    dataset: str          # the dataset assessed (states/loo) or trained on (demos)
    method: str           # a feature kind or a baseline name
    accuracy: float
    confusion: np.ndarray  # (2, 2) rows actual success/failure, cols predicted
    n: int

    def to_json(self) -> dict[str, Any]:
        return {"task": self.task, "protocol": self.protocol, "dataset": self.dataset,
                "method": self.method, "accuracy": self.accuracy,
                "confusion": self.confusion.tolist(), "n": self.n}


def _baseline_predict(method: str, train_w: np.ndarray, train_y: Sequence[str],
                      test_w: np.ndarray) -> np.ndarray:
    if method == "envelope":
        if sum(label == SUCCESS for label in train_y) < 2:
            return np.zeros(len(test_w))
        return EnvelopeCheck.fit(train_w, train_y).predict(test_w).astype(float)
    return DtwNearestNeighbour.fit(train_w, train_y).predict(test_w).astype(float)


def cross_validate(data: FeaturizedDataset, method: str, folds: int | None = None) -> np.ndarray:
    """Held-out p(success) (or pass 1/0 for baselines) of each run. (n,)"""
    if method in FEATURE_KINDS:
        return validation.cross_validate(data.features[method], data.labels, folds)
    return validation.cross_validate(data.wrenches, data.labels, folds,
                                     functools.partial(_baseline_predict, method))


def _score(task: str, protocol: str, dataset: str, method: str, labels: Sequence[str],
           p: np.ndarray) -> Score:
    actual = np.array([label == SUCCESS for label in labels])
    return Score(task, protocol, dataset, method, float(np.mean((p >= 0.5) == actual)),
                 confusion(labels, p), len(labels))


def evaluate(data: Sequence[FeaturizedDataset], *, protocols: Sequence[str] = PROTOCOLS,
             methods: Sequence[str] = FEATURE_KINDS, folds: int | None = None) -> list[Score]:
    """Run the protocols over featurized datasets; ``methods``: feature kinds and/or baselines."""
    scores: list[Score] = []
    by_task: dict[str, list[FeaturizedDataset]] = {}
    for d in data:
        by_task.setdefault(d.dataset.task, []).append(d)
    for task, group in by_task.items():
        for d in group:
            for method in methods:
                loo_p = None
                if "loo" in protocols or ("states" in protocols and folds is None):
                    loo_p = cross_validate(d, method, None)
                if "states" in protocols:
                    p = loo_p if folds is None else cross_validate(d, method, folds)
                    assert p is not None
                    scores.append(_score(task, "states", d.dataset.name, method, d.labels, p))
                if "loo" in protocols:
                    assert loo_p is not None
                    scores.append(_score(task, "loo", d.dataset.name, method, d.labels, loo_p))
                if "demos" in protocols and len(group) > 1:
                    others = [o for o in group if o is not d]
                    labels = [label for o in others for label in o.labels]
                    if method in FEATURE_KINDS:
                        p = validation.nb_predict(d.features[method], d.labels,
                                        np.vstack([o.features[method] for o in others]))
                    else:
                        p = _baseline_predict(method, d.wrenches, d.labels,
                                              np.concatenate([o.wrenches for o in others]))
                    scores.append(_score(task, "demos", d.dataset.name, method, labels, p))
    return scores


@dataclass(frozen=True)
class EvaluationTables:
    """Scores plus the seed's published numbers: what the evaluation tables show."""

    scores: list[Score]
    seed: dict[str, dict[str, list[float]]] = field(default_factory=lambda: SEED_RESULTS)

    def mean_accuracy(self, method: str) -> float:
        values = [s.accuracy for s in self.scores if s.method == method]
        return float(np.mean(values)) if values else float("nan")

    def best_kind(self) -> str:
        """The feature kind with the best mean accuracy over every score; ties go to paper."""
        means = {kind: self.mean_accuracy(kind) for kind in FEATURE_KINDS}
        best = max(means.values())
        return "paper" if np.isclose(means["paper"], best) else max(means, key=lambda k: means[k])
