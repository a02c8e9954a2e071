"""Shared fixtures: small snap-fit-like datasets written with the real ROS 2 writer.

Builders live in ``tests/helpers``; this file holds only fixtures.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers.toy import write_dataset


@pytest.fixture(scope="session")
def toy_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("toy") / "dataset1")


@pytest.fixture(scope="session")
def toy_model(tmp_path_factory: pytest.TempPathFactory, toy_dataset: Path) -> Path:
    """A model trained on the toy dataset (built once per session; copy before changing)."""
    from mapcli.ingest import IngestSettings
    from mapcli.labels import read_labels
    from mapcli.station import fit_demo, train

    model = tmp_path_factory.mktemp("models") / "model"
    settings = IngestSettings(samples=40)
    fit_demo(model, toy_dataset / "demo.mcap", settings=settings, jobs=1)
    train(model, read_labels(toy_dataset / "labels.csv"), kind="predictive", jobs=1)
    return model
