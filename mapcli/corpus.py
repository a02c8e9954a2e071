"""The corpora ``evaluate`` runs on: a dataset folder (a demo and its labelled
reproductions, ``labels.csv``, failure modes from a ``mode`` column or the simulator's
``truth.csv``), and each run fitted once into what every method needs
(:class:`FeaturizedDataset`), cached on disk per (log sha256, demo sha256, settings,
mapcli version, feature modules) so that comparing kinds or protocols does not refit.
The ``band`` kind learns from the training successes, so what is cached for it is each
run's residual and predictive variance; every split refits the band on its own
training successes (:func:`mapcli.band.band_predict`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from mapcli import __version__
from mapcli.alignment import align_run
from mapcli.band import residuals
from mapcli.baselines import (
    raw_series,
)
from mapcli.cluster import Cluster
from mapcli.conformity import run_evidence
from mapcli.demos import Demo, check_sensor
from mapcli.errors import LabelsError, UsageError, naming
from mapcli.features import LABEL_FREE_KINDS, similarity_features
from mapcli.ingest import IngestSettings, ingest, prepare_run
from mapcli.labels import FAILURE, LabelledLog, read_labels
from mapcli.model.axes import axis_columns, live_axes
from mapcli.model.gp import WrenchModel
from mapcli.model.kernel import InputScaling
from mapcli.outcome import outcome_of
from mapcli.run_files import load_run
from mapcli.runs import Run, transients_of


@dataclass(frozen=True)
class Dataset:
    """One demonstration and its labelled reproductions."""

    task: str
    name: str
    demo_path: Path
    logs: tuple[Path, ...]
    labels: tuple[str, ...]
    modes: tuple[str | None, ...] = ()
    """Per log, how a failed run failed (None for a success or where not known): the
    labels' ``mode`` column, else ``truth.csv``'s ``failure_mode`` (the simulator's)."""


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
    modes = tuple(r.mode for r in rows)
    if not any(modes) and (path / "truth.csv").is_file():
        modes = _truth_modes(path / "truth.csv", rows)
    return Dataset(task=path.resolve().parent.name, name=path.name, demo_path=demos[0],
                   logs=tuple(r.path for r in rows), labels=tuple(r.label for r in rows),
                   modes=modes)


def _truth_modes(truth: Path, rows: Sequence[LabelledLog]) -> tuple[str | None, ...]:
    """Each failed log's ``failure_mode`` from the simulator's ``truth.csv`` (None for
    a success, or a log it does not list)."""
    import csv

    with open(truth, newline="", encoding="utf-8") as f:
        known = {(truth.parent / r["log"]).resolve(): (r.get("failure_mode") or "").strip()
                 for r in csv.DictReader(f) if r.get("log")}
    return tuple((known.get(r.path) or None) if r.label == FAILURE else None for r in rows)


def few_failures(dataset: Dataset, failures: int) -> Dataset:
    """``dataset`` with every success and only its first ``failures`` failures (in
    labels.csv order): a station that has labelled few failed parts, as most real ones
    have (``evaluate --failures K``)."""
    if failures < 1:
        raise UsageError(f"--failures {failures} keeps no failed run",
                         hint="give 1 or more (the model needs failures to learn from)")
    kept = [i for i, label in enumerate(dataset.labels) if label != FAILURE]
    kept += [i for i, label in enumerate(dataset.labels) if label == FAILURE][:failures]
    kept.sort()
    return replace(dataset, logs=tuple(dataset.logs[i] for i in kept),
                   labels=tuple(dataset.labels[i] for i in kept),
                   modes=tuple(dataset.modes[i] for i in kept) if dataset.modes else ())


@dataclass(frozen=True)
class FeaturizedDataset:
    """A dataset with what every method needs of each reproduction."""

    dataset: Dataset
    features: dict[str, np.ndarray]  # label-free kind -> (n_runs, n_axes), against its demo
    wrenches: np.ndarray             # (n_runs, N, 6), aligned to the dataset's demo
    labels: tuple[str, ...]
    durations: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (n_runs,) s, as logged
    peaks: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))  # (n_runs, n_axes)
    axes: tuple[str, ...] = ()       # the demo's live (modelled) axes
    residuals: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))
    """(n_runs, N, n_axes) wrench less the demo GP's mean at the run's inputs (``band``)."""
    residual_var: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))
    """(n_runs, N, n_axes) the demo's predictive variance there: the ``band`` kind's
    features depend on the training split, so these are kept, not features."""
    rates: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(n_runs,) each run's wrench rate, Hz, nan where not known: the rate guard."""
    demo_transients: np.ndarray = field(default_factory=lambda: np.ones((2, 0)))
    """(2, n_axes) the demo's own rises and drops: the click guard judges runs' relative
    to their demo's (:func:`mapcli.validation.station_rows`)."""
    evidence: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    """(n_runs, d) each run's conformity evidence against its demo
    (:func:`mapcli.conformity.run_evidence`)."""
    outcome: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    """(n_runs, 1 + 2 n_axes) each run's outcome values and peak |wrench| on the demo's axes
    (:func:`mapcli.outcome.outcome_of`): the transfer classifier's inputs."""
    raw: np.ndarray = field(default_factory=lambda: np.zeros((0, 9, 0)))
    """(n_runs, 9, steps) each run's wrench and position as logged, resampled in its own
    time (:func:`mapcli.baselines.raw_series`): what ``minirocket`` sees."""


_NOT_IN_FEATURES = ("cli.py", "cli_parsing.py", "__main__.py", "tables.py", "pictures.py",
                    "assess_picture.py", "picture_words.py", "train_picture.py", "picture_parts.py",
                    "annotate.py", "metrics.py", "sim", "decision.py", "validation.py",
                    "classifier.py", "reasons.py", "labels.py", "model_store.py",
                    "safe_joblib.py", "station", "pool.py", "cluster.py", "verdict.py",
                    "assess_table.py")
"""Parts of the package (files, or folders) that cannot change a cached feature: the
command line, presentation, the simulator, and what acts on features once they are
computed (the classifier, the decision rules, the baselines, reasons, the model
files, the station): an edit there re-scores from the cache instead of refitting."""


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
              progress: Callable[[], None] | None = None,
              cluster: Cluster | None = None) -> FeaturizedDataset:
    """Fit the demo (its live axes, as ``fit-demo``) and every reproduction once (on the
    demo's axes, as ``train``); compute all feature kinds and the trivial baseline's inputs.

    With a ``cluster`` (:mod:`mapcli.cluster`) the reproductions not in the cache are
    fitted there (one thread each); the demo is fitted here.

    Raises:
        SensorFaultError: a run's axis is dead where the demo's is live (as ``train``).
    """
    path = dataset.demo_path
    demo_run = load_run(path) if path.suffix == ".npz" else ingest(path, settings)
    scaling = InputScaling.from_demo(demo_run.t, demo_run.position)
    with naming(path):
        demo_model = WrenchModel.fit(demo_run.t, demo_run.position, demo_run.orientation,
                                     demo_run.wrench, scaling, jobs=jobs,
                                     axes=live_axes(demo_run.wrench))
    demo = Demo("default", demo_run, demo_model, settings, "")
    demo_sha = _file_sha(dataset.demo_path)
    rows: dict[str, list[np.ndarray]] = {kind: [] for kind in (*LABEL_FREE_KINDS, "wrench",
                                                               "duration", "peak", "band_r",
                                                               "band_v", "rate",
                                                               "evidence", "outcome",
                                                               "raw")}
    cache_files = [None if cache is None else
                   cache / f"{_cache_key(_file_sha(log), demo_sha, settings)}.npz"
                   for log in dataset.logs]
    cached = [f is not None and f.exists() for f in cache_files]
    fitted = (iter(()) if cluster is None else  # the cluster's, in order, as they come
              cluster.map_logs(_log_entry, demo,
                               [log for log, hit in zip(dataset.logs, cached, strict=True)
                                if not hit]))
    for log, cache_file, hit in zip(dataset.logs, cache_files, cached, strict=True):
        entry = None
        if hit:
            assert cache_file is not None
            with np.load(cache_file) as data:
                entry = {name: data[name] for name in data.files}
        else:
            entry = next(fitted) if cluster is not None else _log_entry(demo, log, jobs=jobs)
            if cache_file is not None:
                cache_file.parent.mkdir(parents=True, exist_ok=True)
                tmp = cache_file.with_suffix(".tmp.npz")
                np.savez(tmp, allow_pickle=False, **entry)
                tmp.replace(cache_file)
        for name, values in rows.items():
            values.append(entry[name])
        if progress is not None:
            progress()
    columns = list(axis_columns(demo.axes))
    return FeaturizedDataset(dataset, {k: np.vstack(rows[k]) for k in LABEL_FREE_KINDS},
                             np.stack(rows["wrench"]), dataset.labels,
                             durations=np.array([float(d) for d in rows["duration"]]),
                             peaks=np.vstack(rows["peak"])[:, columns], axes=demo.axes,
                             residuals=np.stack(rows["band_r"]),
                             residual_var=np.stack(rows["band_v"]),
                             demo_transients=_demo_transients(demo_run, columns),
                             rates=np.array([float(r) for r in rows["rate"]]),
                             evidence=np.vstack(rows["evidence"]),
                             outcome=np.vstack(rows["outcome"]), raw=np.stack(rows["raw"]))


def _demo_transients(demo_run: Run, columns: list[int]) -> np.ndarray:
    """The demo's rises and drops on its live axes (2, n_axes)."""
    return transients_of(demo_run)[:, columns]


def _log_entry(demo: Demo, log: Path, given: str | None = None, *, jobs: int | None = 1
               ) -> dict[str, np.ndarray]:
    """One reproduction's cache entry (:func:`_features_of`), its errors naming
    ``given`` (default: ``log``)."""
    with naming(given or log):
        return _features_of(demo, *_raw_and_aligned(log, demo), jobs)


def _raw_and_aligned(log: Path, demo: Demo) -> tuple[Run, Run]:
    """The run as logged (resampled, not aligned) and aligned to the demo, as ``train``
    reads it (:func:`mapcli.ingest.prepare_run`)."""
    if log.suffix == ".npz":
        return load_run(log), prepare_run(log, demo)
    raw = ingest(log, demo.settings)
    return raw, align_run(raw, demo.run)


def _duration(raw: Run) -> float:
    """Seconds the run lasted as logged (for a stored aligned run: its own duration)."""
    if raw.meta.alignment is not None:
        return raw.meta.alignment.own_duration_s
    return float(raw.t[-1] - raw.t[0]) + float(raw.t[1] - raw.t[0])


def _features_of(demo: Demo, raw: Run, run: Run, jobs: int | None) -> dict[str, np.ndarray]:
    """The cache entry of one run: every label-free feature kind (n_axes,) as
    :func:`mapcli.demos.run_features` computes them, the ``band`` kind's residual and
    predictive variance (N, n_axes) (:func:`mapcli.band.residuals`), the aligned wrench
    (N, 6), the logged duration () and peak |wrench| (6,) of the unaligned run, and its
    wrench rate () in Hz (nan: not known)."""
    check_sensor(demo, run)
    model = WrenchModel.fit(run.t, run.position, run.orientation, run.wrench,
                            demo.model.scaling, jobs=jobs, axes=demo.axes)
    out = {kind: similarity_features(demo.model, model, kind, run.transients)
           for kind in LABEL_FREE_KINDS}
    out["band_r"], out["band_v"] = residuals(demo.model, run)
    out["wrench"] = run.wrench
    out["duration"] = np.array(_duration(raw))
    out["peak"] = np.max(np.abs(raw.wrench), axis=0)
    rate = run.meta.wrench_rate_hz
    out["rate"] = np.array(math.nan if rate is None else float(rate))
    out["evidence"] = run_evidence(run, demo.run, demo.axes, out["transient"]).values
    ended = outcome_of(run, axis_columns(demo.axes))
    out["outcome"] = np.concatenate([ended.values, ended.peak])
    out["raw"] = raw_series(raw.t, raw.position, raw.wrench)
    return out
