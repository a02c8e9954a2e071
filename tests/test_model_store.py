"""The model directory: hashes, versions, atomic replacement and the writers' lock."""

import dataclasses
import json

import pytest

from mapcli import model_store
from mapcli.errors import ModelError
from mapcli.model_store import read_model, write_model, writer_lock


def manifest(**extra):
    return dataclasses.replace(model_store.new_manifest(), **extra)


def make(tmp_path, files=None, **extra):
    directory = tmp_path / "model"
    with writer_lock(directory):
        write_model(directory, manifest(**extra), files or {"a.bin": b"A", "d/b.bin": b"B"})
    return directory


def test_round_trip(tmp_path):
    directory = make(tmp_path)
    snap = read_model(directory)
    assert snap.files == {"a.bin": b"A", "d/b.bin": b"B"}
    assert snap.manifest.files["a.bin"] == model_store.sha256_bytes(b"A")


def test_replacement_keeps_no_staging_dirs(tmp_path):
    directory = make(tmp_path)
    with writer_lock(directory):
        write_model(directory, manifest(), {"a.bin": b"A2"})
    assert read_model(directory).files == {"a.bin": b"A2"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model", "model.lock"]


def test_hash_mismatch_is_refused(tmp_path):
    directory = make(tmp_path)
    (directory / "d" / "b.bin").write_bytes(b"tampered")
    with pytest.raises(ModelError, match="d/b.bin does not match its hash"):
        read_model(directory, attempts=1)


def test_missing_file_is_refused(tmp_path):
    directory = make(tmp_path)
    (directory / "a.bin").unlink()
    with pytest.raises(ModelError, match="a.bin is missing"):
        read_model(directory, attempts=1)


@pytest.mark.parametrize(("version", "hint"), [(0, "re-create"), (2, "upgrade mapcli")])
def test_other_format_versions(tmp_path, version, hint):
    directory = make(tmp_path)
    data = json.loads((directory / "manifest.json").read_text())
    data["format_version"] = version
    (directory / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(ModelError, match=f"format version {version}.*{hint}"):
        read_model(directory)


def test_missing_and_empty_dirs(tmp_path):
    with pytest.raises(ModelError, match="no model directory"):
        read_model(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ModelError, match="no manifest.json"):
        read_model(tmp_path / "empty", attempts=1)


def test_failure_mid_write_leaves_the_old_model(tmp_path, monkeypatch):
    directory = make(tmp_path)
    before = read_model(directory)
    calls = []
    real = model_store._write_file

    def failing(path, data):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real(path, data)

    monkeypatch.setattr(model_store, "_write_file", failing)
    with pytest.raises(OSError), writer_lock(directory):
        write_model(directory, manifest(), {"a.bin": b"new", "d/b.bin": b"new"})
    after = read_model(directory)
    assert after.files == before.files
    assert after.manifest == before.manifest
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model", "model.lock"]


def test_leftovers_of_a_killed_writer_are_removed_and_ignored(tmp_path):
    directory = make(tmp_path)
    leftover = tmp_path / f"{model_store._TMP_PREFIX}model-abc"
    leftover.mkdir()
    (leftover / "manifest.json").write_text("{garbage")
    assert read_model(directory).files["a.bin"] == b"A"
    with writer_lock(directory):
        pass
    assert not leftover.exists()


def test_second_writer_is_refused(tmp_path):
    directory = tmp_path / "model"
    with writer_lock(directory), pytest.raises(ModelError, match="another mapcli"), \
            writer_lock(directory):
        pass


def test_resolve_model_dir(monkeypatch, tmp_path):
    monkeypatch.delenv("MAPCLI_MODEL_DIR", raising=False)
    assert str(model_store.resolve_model_dir(None)) == "mapcli-model"
    monkeypatch.setenv("MAPCLI_MODEL_DIR", str(tmp_path))
    assert model_store.resolve_model_dir(None) == tmp_path
    assert str(model_store.resolve_model_dir("x")) == "x"
