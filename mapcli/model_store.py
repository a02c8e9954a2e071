"""The model directory: manifest, hashes, atomic replacement, a writers' lock.

Layout (default ``./mapcli-model``)::

    manifest.json                    format version, settings, demos, classifier,
                                     the sha256 of every file
    demos/<name>/run.npz             the demo's normalized run
    demos/<name>/wrench_model.joblib the six GPs' hyperparameters, input scaling, log likelihoods
    classifier.joblib                NB parameters, training features, labels, log paths and hashes

Loading a model directory never executes code from it. The joblib files hold
model data only (dicts, lists, strings, numbers, numpy arrays of numbers),
:func:`dump_joblib` refuses to write anything else, and :func:`load_joblib`
reads them with a restricted unpickler (:mod:`mapcli.safe_joblib`) that names,
calls and builds nothing else: a file that does raises
:class:`~mapcli.errors.UnsafeModelFile` before anything in it runs. The hashes
in the manifest catch damage; the restricted loader holds even when a file
and its hash were both replaced.

Writes are atomic: a new version of the whole directory is built in a sibling
temporary directory and swapped in with one ``renameat2(RENAME_EXCHANGE)``
(Linux), falling back to two renames elsewhere. Readers read every file
through one directory descriptor and check every hash against the manifest;
a reader that races a swap retries, so it sees the old model or the new one,
never a mix. Writers hold ``<dir>.lock`` (``flock``); a second writer is
refused at once. Leftover temporary directories of a killed writer are
removed by the next writer and never read.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import datetime as _dt
import errno
import fcntl
import glob
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from mapcli import __version__
from mapcli.errors import ModelError, ModelSwappedError, UnsafeModelFile

MODEL_FORMAT = "mapcli-model"
MODEL_FORMAT_VERSION = 1
DEFAULT_MODEL_DIR = "mapcli-model"
MANIFEST = "manifest.json"
CLASSIFIER_FILE = "classifier.joblib"
_TMP_PREFIX = ".mapcli-tmp-"


def demo_files(name: str) -> tuple[str, str]:
    """Relative paths of a demo's run and wrench model files."""
    return f"demos/{name}/run.npz", f"demos/{name}/wrench_model.joblib"


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def dump_joblib(payload: Any) -> bytes:
    """Serialise model data (see :mod:`mapcli.safe_joblib`) with joblib.

    Raises:
        TypeError: the payload holds anything else (a bug: the loader would refuse it).
    """
    from mapcli import safe_joblib

    return safe_joblib.dump(payload)


def load_joblib(data: bytes, path: str | os.PathLike[str] | None = None) -> Any:
    """Load what :func:`dump_joblib` wrote, executing nothing from ``data``.

    Args:
        data: the file's bytes.
        path: the file, for the error message.

    Raises:
        UnsafeModelFile: ``data`` holds anything but model data.
        Exception: a damaged pickle, as from joblib (callers report it).
    """
    from mapcli import safe_joblib

    try:
        return safe_joblib.load(data)
    except safe_joblib.NotModelData as exc:
        raise UnsafeModelFile(path if path is not None else "a joblib file", str(exc)
                              ) from None


_DAMAGED_HINT = "re-create the model with `mapcli fit-demo` and `mapcli train`"


@dataclass(frozen=True)
class DemoEntry:
    """A fitted demo as the manifest lists it (what ``mapcli info`` shows without unpickling).

    Attributes:
        run, wrench_model: its files, relative to the model directory.
        source: the demo log's provenance (``path``, ``sha256``...) as its run recorded it.
        ingest: the ingest settings (``samples``, ``time_base``, topics) as a dict.
        scaling: the GP input scaling (``t_scale``, ``x_scale``) as a dict.
        axes: the live (modelled) axes; None: all six (the key is then not written,
            so six-axis entries stay as they always were).
    """

    run: str
    wrench_model: str
    source: Mapping[str, Any]
    goal_source: str | None
    ingest: Mapping[str, Any]
    n_steps: int
    scaling: Mapping[str, float]
    kernel: str
    fitted: str
    axes: tuple[str, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "run": self.run, "wrench_model": self.wrench_model, "source": dict(self.source),
            "goal_source": self.goal_source, "ingest": dict(self.ingest),
            "n_steps": self.n_steps, "scaling": dict(self.scaling), "kernel": self.kernel,
            "fitted": self.fitted,
        }
        if self.axes is not None:
            data["axes"] = list(self.axes)
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DemoEntry:
        axes = data.get("axes")
        if axes is not None and (not isinstance(axes, list)
                                 or not all(isinstance(a, str) for a in axes)):
            raise ValueError(f"the demo's axes are {axes!r}")
        return cls(run=str(data["run"]), wrench_model=str(data["wrench_model"]),
                   source=dict(data.get("source") or {}), goal_source=data.get("goal_source"),
                   ingest=dict(data.get("ingest") or {}), n_steps=int(data["n_steps"]),
                   scaling=dict(data.get("scaling") or {}), kernel=str(data.get("kernel")),
                   fitted=str(data.get("fitted")),
                   axes=None if axes is None else tuple(axes))


@dataclass(frozen=True)
class ClassifierEntry:
    """The trained classifier as the manifest lists it.

    Attributes:
        trained_against: demo name -> sha256 of the wrench model it was trained on
            (a demo re-fitted since makes the classifier stale).
    """

    file: str
    feature_kind: str
    default_demo: str
    trained_against: Mapping[str, str]
    n_success: int
    n_failure: int
    loo_accuracy: float
    trained: str
    threshold: float = 0.5
    max_escape: float | None = None
    feature_choice: Mapping[str, Any] | None = None  # decision.KindChoice.to_dict()
    pose_tf: str | None = None  # train --pose-tf: the TF chain the runs' pose came from
    wrench_rate_hz: float | None = None  # the training runs' median wrench rate (for `info`)
    variance_prior_runs: float | None = None  # classifier.prior_runs_for(kind); None: older
    click_guard: Mapping[str, Any] | None = None  # reasons.click_guard_summary(); None: no guard
    conformity: Mapping[str, Any] | None = None  # {"rate", "limit", "n_runs", "held_out_failed"}
    """The conformity check's summary (for ``info``); None: no check (too few good runs, or
    a model trained before mapcli had it)."""
    transfer: Mapping[str, Any] | None = None  # {"push", "clicks"}: mapcli.outcome, for info
    """What judges runs of another demo (for ``info``); None: a model from before it."""

    def to_dict(self) -> dict[str, Any]:
        data = self._to_dict()
        if self.pose_tf is not None:  # the key only when set: older manifests stay as they were
            data["pose_tf"] = self.pose_tf
        if self.wrench_rate_hz is not None:
            data["wrench_rate_hz"] = self.wrench_rate_hz
        if self.variance_prior_runs is not None:
            data["variance_prior_runs"] = self.variance_prior_runs
        if self.click_guard is not None:
            data["click_guard"] = dict(self.click_guard)
        if self.conformity is not None:
            data["conformity"] = dict(self.conformity)
        if self.transfer is not None:
            data["transfer"] = dict(self.transfer)
        return data

    def _to_dict(self) -> dict[str, Any]:
        return {"file": self.file, "feature_kind": self.feature_kind,
                "default_demo": self.default_demo, "trained_against": dict(self.trained_against),
                "n_success": self.n_success, "n_failure": self.n_failure,
                "loo_accuracy": self.loo_accuracy, "trained": self.trained,
                "threshold": self.threshold, "max_escape": self.max_escape,
                "feature_choice": (dict(self.feature_choice) if self.feature_choice
                                   else None)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ClassifierEntry:
        trained = data.get("trained_against") or {}
        if not isinstance(trained, dict):
            raise ValueError("trained_against is not a mapping")
        return cls(file=str(data.get("file", CLASSIFIER_FILE)),
                   feature_kind=str(data["feature_kind"]),
                   default_demo=str(data.get("default_demo", "default")),
                   trained_against={str(k): str(v) for k, v in trained.items()},
                   n_success=int(data["n_success"]), n_failure=int(data["n_failure"]),
                   loo_accuracy=float(data.get("loo_accuracy", float("nan"))),
                   trained=str(data.get("trained")),
                   threshold=float(data.get("threshold", 0.5)),
                   max_escape=(None if data.get("max_escape") is None
                               else float(data["max_escape"])),
                   feature_choice=(dict(data["feature_choice"]) if isinstance(
                       data.get("feature_choice"), dict) else None),
                   pose_tf=None if data.get("pose_tf") is None else str(data["pose_tf"]),
                   wrench_rate_hz=(None if data.get("wrench_rate_hz") is None
                                   else float(data["wrench_rate_hz"])),
                   variance_prior_runs=(None if data.get("variance_prior_runs") is None
                                        else float(data["variance_prior_runs"])),
                   click_guard=_click_guard(data.get("click_guard")),
                   conformity=(dict(data["conformity"]) if isinstance(data.get("conformity"),
                                                                      dict) else None),
                   transfer=(dict(data["transfer"]) if isinstance(data.get("transfer"), dict)
                             else None))


def _click_guard(data: Any) -> dict[str, Any] | None:
    """The manifest's ``click_guard`` (mapcli.reasons.click_guard_summary), checked: the
    push axis, and finite numbers for its line and the good runs' range. None: no guard,
    or a manifest from before the guard judged the push axis alone (``axes`` lists of
    every axis: retrain to see it).

    Raises:
        ValueError: a malformed entry.
    """
    if data is None or (isinstance(data, dict) and "axes" in data and "axis" not in data):
        return None
    if (not isinstance(data, dict) or not isinstance(data.get("demo"), str)
            or not isinstance(data.get("n_success"), int)
            or not isinstance(data.get("axis"), str)):
        raise ValueError("click_guard is malformed")
    for key in ("drop_below", "drop_lo", "drop_hi"):
        value = data.get(key)
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"click_guard {key} is malformed")
    return dict(data)


@dataclass(frozen=True)
class Manifest:
    """manifest.json as a record; dicts only at the JSON boundary (:meth:`to_dict`).

    Attributes:
        ingest: the last fitted demo's ingest settings as a dict (None before any).
        files: relative path -> sha256, filled in by :func:`write_model`.
    """

    mapcli_version: str = __version__
    created: str | None = None
    updated: str | None = None
    ingest: Mapping[str, Any] | None = None
    demos: Mapping[str, DemoEntry] = field(default_factory=dict)
    classifier: ClassifierEntry | None = None
    files: Mapping[str, str] = field(default_factory=dict)
    format_version: int = MODEL_FORMAT_VERSION

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "format": MODEL_FORMAT, "format_version": self.format_version,
            "mapcli_version": self.mapcli_version, "created": self.created,
            "ingest": None if self.ingest is None else dict(self.ingest),
            "demos": {name: entry.to_dict() for name, entry in self.demos.items()},
            "classifier": None if self.classifier is None else self.classifier.to_dict(),
            "files": dict(self.files),
        }
        if self.updated is not None:
            data["updated"] = self.updated
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Manifest:
        """Raises: ValueError, KeyError, TypeError: a malformed entry."""
        classifier = data.get("classifier")
        return cls(
            mapcli_version=str(data.get("mapcli_version")), created=data.get("created"),
            updated=data.get("updated"), ingest=data.get("ingest"),
            demos={str(name): DemoEntry.from_dict(entry)
                   for name, entry in data.get("demos", {}).items()},
            classifier=None if classifier is None else ClassifierEntry.from_dict(classifier),
            files=dict(data["files"]), format_version=int(data["format_version"]))


@dataclass(frozen=True)
class ModelSnapshot:
    """A whole model directory, read consistently into memory.

    Attributes:
        path: the model directory.
        manifest: the parsed manifest.json.
        files: relative path -> bytes of every file listed in the manifest.
    """

    path: Path
    manifest: Manifest
    files: Mapping[str, bytes]

    @property
    def demos(self) -> Mapping[str, DemoEntry]:
        return self.manifest.demos

    @property
    def classifier(self) -> ClassifierEntry | None:
        return self.manifest.classifier


def new_manifest() -> Manifest:
    return Manifest()


def utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


def resolve_model_dir(path: str | os.PathLike[str] | None) -> Path:
    """The model directory: the argument, else ``$MAPCLI_MODEL_DIR``, else ``./mapcli-model``."""
    if path is not None:
        return Path(path)
    return Path(os.environ.get("MAPCLI_MODEL_DIR") or DEFAULT_MODEL_DIR)


# --- reading ------------------------------------------------------------------


def read_model(path: str | os.PathLike[str], *, attempts: int = 20) -> ModelSnapshot:
    """Read and verify a whole model directory.

    A read that fails because a writer swapped the directory while we read it
    (the directory we opened is no longer the one at ``path``) is retried, up
    to ``attempts`` times; any other failure is reported at once.

    Raises:
        ModelError: missing, empty, unreadable, unknown format version, a file
            missing or altered (hash mismatch).
    """
    directory = Path(path)
    error: ModelError | None = None
    for attempt in range(attempts):
        try:
            return _read_once(directory)
        except ModelError as exc:
            error = exc
            if not isinstance(exc, ModelSwappedError):
                raise
            time.sleep(min(0.01 * (attempt + 1), 0.1))
    assert error is not None
    raise error


def _transient(exc: ModelError) -> ModelError:
    """``exc`` as a read to retry (see :func:`read_model`)."""
    return ModelSwappedError(exc.message, path=exc.path, hint=exc.hint)


def _swapped(directory: Path, dir_fd: int) -> bool:
    """Whether ``directory`` is no longer the directory open as ``dir_fd`` (a writer swapped it)."""
    try:
        now = os.stat(directory)
    except OSError:
        return True
    opened = os.fstat(dir_fd)
    return (now.st_dev, now.st_ino) != (opened.st_dev, opened.st_ino)


def _mid_swap(directory: Path) -> bool:
    """A two-rename swap (no renameat2) is between its renames: the old model is aside."""
    return any(directory.parent.glob(glob.escape(f"{_TMP_PREFIX}{directory.name}-old-") + "*"))


def _read_once(directory: Path) -> ModelSnapshot:
    if not directory.exists():
        error = ModelError("no model directory", path=directory,
                           hint="create one with `mapcli fit-demo` and `mapcli train`, "
                                "or pass -m/--model-dir (or set MAPCLI_MODEL_DIR)")
        raise _transient(error) if _mid_swap(directory) else error
    if not directory.is_dir():
        raise ModelError("not a directory", path=directory, hint="pass a model directory with -m")
    try:
        dir_fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    except FileNotFoundError:
        raise _transient(ModelError("no model directory", path=directory)) from None
    except OSError as exc:
        raise ModelError(f"cannot open the model directory ({exc.strerror})", path=directory,
                         hint="check its permissions") from None
    try:
        try:
            try:
                manifest_bytes = _read_at(dir_fd, MANIFEST, directory)
            except FileNotFoundError:
                raise ModelError(
                    "no manifest.json: not a mapcli model directory (or an empty one)",
                    path=directory, hint="create it with `mapcli fit-demo`") from None
            manifest = _parse_manifest(manifest_bytes, directory)
            files: dict[str, bytes] = {}
            for rel, digest in manifest.files.items():
                try:
                    data = _read_at(dir_fd, rel, directory)
                except FileNotFoundError:
                    raise ModelError(f"model file {rel} is missing", path=directory,
                                     hint="re-create the model with `mapcli fit-demo` "
                                          "and `mapcli train`") from None
                if sha256_bytes(data) != digest:
                    raise ModelError(
                        f"model file {rel} does not match its hash in manifest.json "
                        "(damaged or edited)", path=directory,
                        hint="re-create the model with `mapcli fit-demo` and `mapcli train`")
                files[rel] = data
            return ModelSnapshot(directory, manifest, files)
        except ModelError as exc:
            # Read what a writer swapped away mid-read (and is deleting): try again.
            raise (_transient(exc) if _swapped(directory, dir_fd) else exc) from None
    finally:
        os.close(dir_fd)


def _read_at(dir_fd: int, rel: str, directory: Path) -> bytes:
    try:
        fd = os.open(rel, os.O_RDONLY, dir_fd=dir_fd)
        with os.fdopen(fd, "rb") as handle:
            return handle.read()
    except FileNotFoundError:
        raise
    except OSError as exc:  # a directory where a file should be, no permission...
        raise ModelError(f"cannot read model file {rel} ({exc.strerror})", path=directory,
                         hint="check its permissions, or re-create the model with "
                              "`mapcli fit-demo` and `mapcli train`") from None


def _parse_manifest(data: bytes, directory: Path) -> Manifest:
    try:
        manifest = json.loads(data)
    except ValueError:
        raise ModelError("manifest.json is not valid JSON", path=directory,
                         hint="re-create the model with `mapcli fit-demo` and `mapcli train`"
                         ) from None
    if not isinstance(manifest, dict) or manifest.get("format") != MODEL_FORMAT:
        raise ModelError("manifest.json is not a mapcli model manifest", path=directory,
                         hint="pass a directory made by `mapcli fit-demo`")
    version = manifest.get("format_version")
    if version != MODEL_FORMAT_VERSION:
        newer = isinstance(version, int) and version > MODEL_FORMAT_VERSION
        raise ModelError(
            f"model format version {version!r}, this mapcli {__version__} reads version "
            f"{MODEL_FORMAT_VERSION}",
            path=directory,
            hint="upgrade mapcli" if newer else "re-create the model with this mapcli "
                                                "(`mapcli fit-demo`, `mapcli train`)",
        )
    if not isinstance(manifest.get("demos", {}), dict) or not all(
            isinstance(entry, dict) for entry in manifest.get("demos", {}).values()) or not (
            manifest.get("classifier") is None or isinstance(manifest["classifier"], dict)):
        raise ModelError("manifest.json has malformed demos or classifier entries",
                         path=directory, hint="re-create the model with `mapcli fit-demo` "
                                              "and `mapcli train`")
    files = manifest.get("files")
    if not isinstance(files, dict) or not all(
        isinstance(k, str) and isinstance(v, str) and _safe_rel(k) for k, v in files.items()
    ):
        raise ModelError("manifest.json has no valid file list", path=directory,
                         hint="re-create the model with `mapcli fit-demo`")
    try:
        return Manifest.from_dict(manifest)
    except (ValueError, KeyError, TypeError) as exc:
        raise ModelError(f"manifest.json has a malformed entry ({exc})", path=directory,
                         hint=_DAMAGED_HINT) from None


def _safe_rel(rel: str) -> bool:
    parts = Path(rel).parts
    return bool(parts) and not Path(rel).is_absolute() and ".." not in parts


# --- writing ------------------------------------------------------------------


@contextmanager
def writer_lock(directory: Path) -> Iterator[None]:
    """Hold the model's writer lock (``<dir>.lock``) or refuse at once."""
    directory.parent.mkdir(parents=True, exist_ok=True)
    lock_path = directory.parent / f"{directory.name}.lock"
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ModelError("another mapcli fit-demo or train is writing this model",
                             path=directory, hint="wait for it to finish and retry") from None
        _remove_leftovers(directory)
        yield
    finally:
        os.close(fd)


def _remove_leftovers(directory: Path) -> None:
    """Remove what a killed writer left; put back a model it had set aside mid-swap."""
    prefix = glob.escape(f"{_TMP_PREFIX}{directory.name}-")
    aside = sorted(directory.parent.glob(f"{prefix}old-*"))
    if aside and not directory.exists():
        os.rename(aside[0], directory)  # killed between the two renames of the fallback
    for entry in directory.parent.glob(f"{prefix}*"):
        shutil.rmtree(entry, ignore_errors=True)


def write_model(directory: Path, manifest: Manifest, files: Mapping[str, bytes]) -> None:
    """Replace the model directory atomically with ``files`` plus a manifest.

    The caller holds :func:`writer_lock`. The manifest's ``files`` are filled in here.
    """
    hashes = {rel: sha256_bytes(data) for rel, data in sorted(files.items())}
    full_manifest = replace(manifest, files=hashes).to_dict()
    manifest_bytes = (json.dumps(full_manifest, indent=2, sort_keys=True) + "\n").encode()
    staging = Path(tempfile.mkdtemp(prefix=f"{_TMP_PREFIX}{directory.name}-",
                                    dir=directory.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(staging, 0o777 & ~umask)  # mkdtemp makes 0700; a model dir is an ordinary dir
    try:
        for rel, data in files.items():
            _write_file(staging / rel, data)
        _write_file(staging / MANIFEST, manifest_bytes)
        _fsync_dir(staging)
        if directory.exists():
            _exchange(staging, directory)  # staging now holds the old model
        else:
            os.rename(staging, directory)
        _fsync_dir(directory.parent)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _write_file(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> None:
    """Swap two directories atomically (Linux renameat2), else rename twice."""
    libc_name = ctypes.util.find_library("c")
    libc = ctypes.CDLL(libc_name, use_errno=True) if libc_name else None
    renameat2 = getattr(libc, "renameat2", None) if libc is not None else None
    if renameat2 is not None:
        result = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b),
                           _RENAME_EXCHANGE)
        if result == 0:
            return
        err = ctypes.get_errno()
        if err not in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
            raise OSError(err, os.strerror(err), str(b))
    # Fallback: b -> old, a -> b, old -> a (readers retry through the gap).
    old = b.parent / f"{_TMP_PREFIX}{b.name}-old-{os.getpid()}"
    os.rename(b, old)
    os.rename(a, b)
    os.rename(old, a)
