"""Shared fixtures: small snap-fit-like datasets written with the real ROS 2 writer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from writers import write_ros2_log

T0_NS = 1_700_000_000_000_000_000
QDOWN = np.array([1.0, 0.0, 0.0, 0.0])  # tool pointing down: 180 degrees about x


def snap_fit_arrays(rng: np.random.Generator, *, success: bool, duration_s: float = 2.0,
                    wrench_hz: int = 250, pose_hz: int = 50) -> dict:
    """A toy snap-fit: min-jerk approach to the goal, then a snap (success) or a jam."""
    goal_pos = np.array([0.5, 0.1, 0.2]) + rng.normal(0, 0.02, 3)
    goal = np.concatenate([goal_pos, QDOWN])
    start = goal_pos + np.array([*rng.normal(0, 0.05, 2), 0.08 + rng.uniform(0, 0.04)])
    stop_depth = 0.0 if success else 0.003 + rng.uniform(0, 0.002)  # jam: stops short

    def position(t: np.ndarray) -> np.ndarray:
        s = np.clip(t / (0.8 * duration_s), 0, 1)
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        end = goal_pos + np.array([0, 0, stop_depth])
        return start + (end - start) * blend[:, None]

    wt = np.arange(0, duration_s, 1 / wrench_hz)
    pt = np.arange(0, duration_s, 1 / pose_hz)
    height = position(wt)[:, 2] - goal_pos[2]  # metres above the goal
    contact = np.clip((0.006 - height) / 0.006, 0, None)  # last 6 mm
    fz = 25 * contact
    if success:
        fz = np.where(height < 0.0005, 3.0, fz)  # the snap: force drops at the bottom
        fx = 0.5 * contact
    else:
        fx = 4.0 * contact
    wrench = np.column_stack([fx, 0.2 * contact, fz, 0.05 * contact, 0.3 * fx / 4,
                              0.01 * contact])
    wrench = wrench + rng.normal(0, 0.05, wrench.shape)
    q = np.tile(QDOWN, (len(pt), 1))
    q[::4] *= -1  # sign flips
    return dict(
        wrench_t_ns=T0_NS + np.round(wt * 1e9).astype(np.int64), wrench=wrench,
        pose_t_ns=T0_NS + np.round(pt * 1e9).astype(np.int64),
        pose=np.column_stack([position(pt), q]), goal=goal,
    )


def write_dataset(root: Path, *, n_success: int = 4, n_failure: int = 4, seed: int = 0) -> Path:
    """demo.mcap, rep_XX.mcap and labels.csv under ``root``."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    write_ros2_log(root / "demo.mcap", **snap_fit_arrays(rng, success=True, duration_s=2.5))
    labels = ["success"] * n_success + ["failure"] * n_failure
    rows = []
    for i, label in enumerate(labels):
        name = f"rep_{i + 1:02d}.mcap"
        write_ros2_log(root / name, **snap_fit_arrays(rng, success=label == "success"))
        rows.append(f"{name},{label}")
    (root / "labels.csv").write_text("log,label\n" + "\n".join(rows) + "\n")
    return root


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
