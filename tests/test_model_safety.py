"""A model directory never runs code: crafted joblib files with valid hashes are refused.

Every joblib file of a real model (the classifier and each demo's wrench model)
is replaced by a pickle whose ``__reduce__`` would create a marker file, and its
sha256 in manifest.json is updated the way the model store records it, so that
only the restricted loader stands between the file and the code. The gadgets
are shown to be live: plain ``joblib.load`` runs them.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import pickle
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import joblib
import numpy as np
import pytest
from helpers.cli import run_mapcli
from joblib.numpy_pickle import NumpyArrayWrapper, NumpyUnpickler

from mapcli.errors import UnsafeModelFile
from mapcli.model_store import MANIFEST, dump_joblib, load_joblib, sha256_bytes
from mapcli.safe_joblib import ALLOWED_GLOBALS

CLASSIFIER = "classifier.joblib"
DEFAULT_GPS = "demos/default/wrench_model.joblib"
SECOND_GPS = "demos/second/wrench_model.joblib"


@pytest.fixture(scope="module")
def two_demo_model(tmp_path_factory: pytest.TempPathFactory, toy_model: Path,
                   toy_dataset: Path) -> Path:
    """The toy model plus a second demo: three joblib files."""
    from mapcli.ingest import IngestSettings
    from mapcli.station import fit_demo

    model = tmp_path_factory.mktemp("safety") / "model"
    shutil.copytree(toy_model, model)
    fit_demo(model, toy_dataset / "demo.mcap", name="second",
             settings=IngestSettings(samples=40), jobs=1)
    return model


@pytest.fixture
def model(tmp_path: Path, two_demo_model: Path) -> Path:
    target = tmp_path / "model"
    shutil.copytree(two_demo_model, target)
    return target


class _System:
    """``os.system('touch marker')`` on unpickling."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, ...]:
        return os.system, (f"touch '{self.marker}'",)


class _PathTouch(_System):
    """``pathlib.Path(marker).touch()`` on unpickling."""

    def __reduce__(self) -> tuple[Any, ...]:
        return pathlib.Path.touch, (self.marker,)


GADGETS = {"os.system": _System, "Path.touch": _PathTouch}


def crafted(model: Path, rel: str, gadget: object) -> bytes:
    """The real payload of ``rel`` with one number replaced by ``gadget``, dumped by joblib."""
    payload = load_joblib((model / rel).read_bytes())
    if rel == CLASSIFIER:
        payload["naive_bayes"]["var_smoothing"] = gadget
    else:
        payload["axes"][0]["theta0"] = gadget
    buffer = io.BytesIO()
    joblib.dump(payload, buffer)
    return buffer.getvalue()


def plant(model: Path, rel: str, data: bytes) -> None:
    """Write ``data`` as ``rel`` and record its sha256 as the model store does."""
    (model / rel).write_bytes(data)
    manifest = json.loads((model / MANIFEST).read_text())
    manifest["files"][rel] = sha256_bytes(data)
    (model / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def snapshot(model: Path) -> dict[str, bytes]:
    return {str(p.relative_to(model)): p.read_bytes() for p in model.rglob("*") if p.is_file()}


def assert_refused(result: subprocess.CompletedProcess[str], path: Path) -> None:
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"Error: {path} holds a pickled object that is not model data")
    assert "refusing to load it" in lines[0] and "Traceback" not in result.stderr


def test_the_model_has_these_joblib_files(model: Path) -> None:
    manifest = json.loads((model / MANIFEST).read_text())
    assert sorted(rel for rel in manifest["files"] if rel.endswith(".joblib")) == [
        CLASSIFIER, DEFAULT_GPS, SECOND_GPS]


@pytest.mark.parametrize("gadget", GADGETS)
@pytest.mark.parametrize("rel", [CLASSIFIER, DEFAULT_GPS, SECOND_GPS])
def test_the_gadgets_are_live_under_plain_joblib(model: Path, tmp_path: Path, rel: str,
                                                 gadget: str) -> None:
    marker = tmp_path / "ran"
    joblib.load(io.BytesIO(crafted(model, rel, GADGETS[gadget](marker))))
    assert marker.exists()


CASES = {
    "assess-classifier": (CLASSIFIER, ("assess", "{log}")),
    "assess-default-demo": (DEFAULT_GPS, ("assess", "{log}")),
    "train-default-demo": (DEFAULT_GPS, ("train", "{labels}")),
    "assess-second-demo": (SECOND_GPS, ("assess", "--demo", "second", "{log}")),
    "train-second-demo": (SECOND_GPS, ("train", "--demo", "second", "{labels}")),
}


@pytest.mark.parametrize("gadget", GADGETS)
@pytest.mark.parametrize("case", CASES)
def test_a_crafted_file_is_refused_and_nothing_runs(model: Path, toy_dataset: Path,
                                                    tmp_path: Path, case: str,
                                                    gadget: str) -> None:
    rel, command = CASES[case]
    marker = tmp_path / "ran"
    plant(model, rel, crafted(model, rel, GADGETS[gadget](marker)))
    before = snapshot(model)
    args = [a.format(log=toy_dataset / "rep_01.mcap", labels=toy_dataset / "labels.csv")
            for a in command]
    result = run_mapcli(*args, "-m", model, cwd=tmp_path)
    assert_refused(result, model / rel)
    assert not marker.exists()
    assert snapshot(model) == before  # a refused train writes nothing


def test_info_on_a_crafted_model_runs_nothing(model: Path, tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    for rel in (CLASSIFIER, DEFAULT_GPS, SECOND_GPS):
        plant(model, rel, crafted(model, rel, _System(marker)))
    result = run_mapcli("info", model, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "second" in result.stdout
    assert not marker.exists()


def test_an_object_array_is_refused_before_its_nested_pickle_is_read(
        model: Path, toy_dataset: Path, tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    objects = np.empty(2, dtype=object)
    objects[:] = [_System(marker), 1.0]
    payload = load_joblib((model / CLASSIFIER).read_bytes())
    payload["features"] = objects
    buffer = io.BytesIO()
    joblib.dump(payload, buffer)
    plant(model, CLASSIFIER, buffer.getvalue())
    result = run_mapcli("assess", "-m", model, toy_dataset / "rep_01.mcap", cwd=tmp_path)
    assert_refused(result, model / CLASSIFIER)
    assert "dtype('O')" in result.stderr
    assert not marker.exists()


def test_a_legit_model_loads_as_joblib_loads_it(model: Path) -> None:
    for rel in (CLASSIFIER, DEFAULT_GPS, SECOND_GPS):
        data = (model / rel).read_bytes()
        # By content hash: the payloads hold arrays (a success band), which == cannot compare.
        assert joblib.hash(load_joblib(data, model / rel)) == joblib.hash(
            joblib.load(io.BytesIO(data)))


def test_a_legit_model_assesses_through_the_cli(model: Path, toy_dataset: Path,
                                                tmp_path: Path) -> None:
    from mapcli.labels import read_labels

    rows = read_labels(toy_dataset / "labels.csv")
    result = run_mapcli("assess", "-m", model, "--json", *[r.path for r in rows], cwd=tmp_path)
    assert result.returncode == 1, result.stderr  # the toy failures fail
    verdicts = [json.loads(line)["verdict"] for line in result.stdout.splitlines()]
    assert verdicts == ["pass" if r.label == "success" else "fail" for r in rows]


# --- the allow-list is exactly what a dump of model data names ----------------------


def model_data_sample() -> dict[str, Any]:
    """One value of every kind dump_joblib accepts."""
    return {
        "plain": [None, True, 1, 2.5, "text", ("a", 1), {"nested": [1.0]}],
        "arrays": [np.arange(3.0), np.arange(4, dtype=np.int32), np.array([True, False]),
                   np.arange(3, dtype=np.uint8), np.zeros((2, 3), order="F"), np.zeros(0),
                   np.array(2.0), np.arange(3, dtype=">f8"), np.arange(6.0).reshape(2, 3)],
        "scalars": [np.float64(1.5), np.float32(0.25), np.int64(-3), np.uint16(7),
                    np.bool_(True)],
    }


def globals_named(data: bytes) -> set[tuple[str, str]]:
    """Every (module, name) a joblib file looks up, read by joblib's own unrestricted loader."""
    named: set[tuple[str, str]] = set()

    class Recording(NumpyUnpickler):  # type: ignore[misc]
        def find_class(self, module: str, name: str) -> Any:
            named.add((module, name))
            return super().find_class(module, name)

    Recording("", io.BytesIO(data), True).load()
    return named


def test_the_allow_list_is_what_model_data_needs() -> None:
    assert globals_named(dump_joblib(model_data_sample())) == set(ALLOWED_GLOBALS)


def test_the_real_files_name_only_allowed_globals(model: Path) -> None:
    for rel in (CLASSIFIER, DEFAULT_GPS, SECOND_GPS):
        assert globals_named((model / rel).read_bytes()) <= set(ALLOWED_GLOBALS)


def test_model_data_round_trips() -> None:
    sample = model_data_sample()
    loaded = load_joblib(dump_joblib(sample))
    assert loaded["plain"] == sample["plain"]
    for got, want in zip(loaded["arrays"], sample["arrays"], strict=True):
        assert type(got) is np.ndarray and got.shape == want.shape
        assert got.dtype == want.dtype.newbyteorder("=") and np.array_equal(got, want)
    assert loaded["arrays"][4].flags.f_contiguous
    for got, want in zip(loaded["scalars"], sample["scalars"], strict=True):
        assert type(got) is type(want) and got == want


# --- what the loader refuses, in process ----------------------------------------------


def _dumped(value: object, **kwargs: Any) -> bytes:
    buffer = io.BytesIO()
    joblib.dump(value, buffer, **kwargs)
    return buffer.getvalue()


def _wrapper(shape: tuple[int, ...], dtype: str = "f8", **extra: Any) -> bytes:
    wrapper = NumpyArrayWrapper(np.ndarray, shape, "C", np.dtype(dtype))
    wrapper.__dict__.update(extra)
    return pickle.dumps(wrapper, protocol=4) + b"\x00" * 64


NDARRAY_CALL = (pickle.PROTO + b"\x04" + pickle.SHORT_BINUNICODE + b"\x05numpy"
                + pickle.SHORT_BINUNICODE + b"\x07ndarray" + pickle.STACK_GLOBAL
                + pickle.BININT1 + b"\x08" + pickle.TUPLE1 + pickle.REDUCE + pickle.STOP)

REFUSED = {
    "compressed": (_dumped({"a": 1.0}, compress=3), "not an uncompressed joblib pickle"),
    "protocol 0": (pickle.dumps({"a": 1.0}, protocol=0), "not an uncompressed joblib pickle"),
    "in-band ndarray": (pickle.dumps(np.zeros(3), protocol=4), "_reconstruct"),
    "calls ndarray": (NDARRAY_CALL, "it calls <class 'numpy.ndarray'>"),
    "string array": (_dumped(np.array(["ab"])), "dtype('<U2')"),
    "structured array": (_dumped(np.zeros(2, dtype="f8,i4")), "dtype([("),
    "complex array": (_dumped(np.zeros(2, dtype=complex)), "dtype('complex128')"),
    "array larger than the file": (_wrapper((10**12,)), "larger than the file"),
    "wrapper with extra state": (_wrapper((1,), extend=np.ndarray), "sets the state"),
    "bare wrapper": (pickle.dumps(NumpyArrayWrapper.__new__(NumpyArrayWrapper), protocol=4),
                     "NumpyArrayWrapper"),
    "a dtype": (_dumped(np.dtype("f8")), "it holds a value of type numpy.dtypes"),
    "a numpy type": (pickle.dumps(np.float64, protocol=4), "it names numpy.float64"),
    "non-str key": (_dumped({1: 2.0}), "a dict key 1"),
    "set": (_dumped({1.0}), "a value of type builtins.set"),
}


@pytest.mark.parametrize("case", REFUSED)
def test_the_loader_refuses(case: str) -> None:
    data, detail = REFUSED[case]
    with pytest.raises(UnsafeModelFile) as refused:
        load_joblib(data, "model/classifier.joblib")
    message = str(refused.value)
    assert message.startswith("model/classifier.joblib holds a pickled object that is not "
                              "model data"), message
    assert detail in message and "\n" not in message


@pytest.mark.parametrize("value", [
    {"scaling": object()}, {"x": np.array([1, "a"], dtype=object)}, {1: 2.0},
    {"m": np.ma.masked_array([1.0])}, {"p": Path("x")}, {"s": {1, 2}}, {"b": b"bytes"},
    {"a": np.array(["ab"])},
], ids=lambda value: re.sub(r" at 0x[0-9a-f]+", "", repr(value)))  # the same in every process
def test_dump_joblib_refuses_what_is_not_model_data(value: object) -> None:
    with pytest.raises(TypeError, match="not model data"):
        dump_joblib(value)
