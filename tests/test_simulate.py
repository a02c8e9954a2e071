"""The synthetic sample logs: regeneration, streams, labels, goal-relative outcomes, size.

The committed ``sample_logs/`` come from :func:`mapcli.sim.generate_dataset_tree`
with seed 0; these tests regenerate one dataset of each task and read the
committed files back with the real MCAP reader and ROS 2 decoder.
"""

from __future__ import annotations

import csv
import hashlib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from mapcli import sim
from mapcli.errors import UsageError
from mapcli.sim import GOAL_TOPIC, LAYOUT, POSE_TOPIC, TASKS, WRENCH_TOPIC

SAMPLE_LOGS = Path(__file__).resolve().parents[1] / "sample_logs"
BUDGET_BYTES = 15_000_000
REGENERATE_HINT = "regenerate with: mapcli simulate sample_logs --seed 0"


def datasets() -> list[Path]:
    return [SAMPLE_LOGS / task / f"dataset{k}" for task in TASKS
            for k in range(1, LAYOUT[task][0] + 1)]


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read(path: Path, topics: list[str] | None = None) -> dict[str, list]:
    """topic -> [(log_time_ns, stamp_ns, decoded message)]; also the channels' schemas."""
    out: dict[str, list] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(topics=topics):
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            out.setdefault(channel.topic, []).append((message.log_time, stamp, msg))
    return out


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w), computed here independently."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def goal_frame(log: dict[str, list]) -> np.ndarray:
    """Positions (n, 3) of the pose stream in the frame of the last goal message."""
    g = log[GOAL_TOPIC][-1][2].pose
    p_goal = np.array([g.position.x, g.position.y, g.position.z])
    r_goal = quat_matrix(np.array([g.orientation.x, g.orientation.y, g.orientation.z,
                                   g.orientation.w]))
    p = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                  for _, _, m in log[POSE_TOPIC]])
    return (p - p_goal) @ r_goal  # rows of R^T (p - p_goal)


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sample_logs")
    sim.generate_dataset_tree(out, seed=0, datasets=[1])
    return out


def test_committed_tree_is_complete() -> None:
    for ds in datasets():
        assert (ds / "labels.csv").is_file(), f"{ds} missing; {REGENERATE_HINT}"


def test_regenerated_subset_is_byte_identical(regenerated: Path) -> None:
    files = sorted(p.relative_to(regenerated) for p in regenerated.rglob("*") if p.is_file())
    assert len(files) == sum(LAYOUT[t][1] + sum(LAYOUT[t][2].values()) + 3 for t in TASKS)
    for rel in files:
        assert sha256(regenerated / rel) == sha256(SAMPLE_LOGS / rel), \
            f"{rel} differs from the committed file; {REGENERATE_HINT}"


def test_simulate_run_is_deterministic() -> None:
    runs = [sim.simulate_run("tweeter_snap_fit", kind="demo", success=True, demo_style=1,
                             rng=np.random.default_rng(7)) for _ in range(2)]
    for name in ("wrench", "wrench_log_ns", "position_m", "orientation_xyzw", "goal_position_m"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name))


@pytest.mark.parametrize("ds", datasets(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_labels_follow_the_layout(ds: Path) -> None:
    _, n_success, failures = LAYOUT[ds.parent.name]
    labels = rows(ds / "labels.csv")
    assert (ds / "labels.csv").read_text().splitlines()[0] == "log,label"
    assert Counter(r["label"] for r in labels) == {"success": n_success,
                                                   "failure": sum(failures.values())}
    assert [r["log"] for r in labels] == [f"rep_{i:02d}.mcap" for i in range(1, len(labels) + 1)]
    assert all((ds / r["log"]).is_file() for r in labels) and (ds / "demo.mcap").is_file()
    truth = rows(ds / "truth.csv")
    assert [(r["log"], r["label"]) for r in truth] == [(r["log"], r["label"]) for r in labels]
    assert Counter(r["failure_mode"] for r in truth if r["failure_mode"]) == failures
    # shuffled: not all successes first
    assert [r["label"] for r in labels] != sorted((r["label"] for r in labels), reverse=True)


@pytest.mark.parametrize("task", TASKS)
def test_streams_as_ros2_bag_record_writes_them(task: str) -> None:
    for name in ("demo.mcap", "rep_01.mcap"):
        path = SAMPLE_LOGS / task / "dataset1" / name
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == {WRENCH_TOPIC, POSE_TOPIC, GOAL_TOPIC}
        for topic, type_name in ((WRENCH_TOPIC, "geometry_msgs/msg/WrenchStamped"),
                                 (POSE_TOPIC, "geometry_msgs/msg/PoseStamped"),
                                 (GOAL_TOPIC, "geometry_msgs/msg/PoseStamped")):
            schema = summary.schemas[channels[topic].schema_id]
            assert channels[topic].message_encoding == "cdr"
            assert (schema.name, schema.encoding) == (type_name, "ros2msg")
            assert b"MSG: std_msgs/Header" in schema.data
            assert b"MSG: builtin_interfaces/Time" in schema.data

        log = read(path)
        w_log, w_stamp, wrench = zip(*log[WRENCH_TOPIC], strict=True)
        p_log, p_stamp, poses = zip(*log[POSE_TOPIC], strict=True)
        assert 1e9 / np.median(np.diff(w_stamp)) >= 249.9
        assert 1e9 / np.median(np.diff(p_stamp)) == pytest.approx(100, rel=0.02)
        assert np.median(np.subtract(w_stamp, w_log)) * 1e-9 == pytest.approx(0.8, abs=0.03)
        # One sensor clock stamps both streams: the same offset from log time.
        assert np.median(np.subtract(p_stamp, p_log)) * 1e-9 == pytest.approx(
            np.median(np.subtract(w_stamp, w_log)) * 1e-9, abs=0.005)
        assert np.all(np.diff(w_log) >= 0) and np.all(np.diff(p_log) >= 0)
        assert 2 <= len(log[GOAL_TOPIC]) <= 20
        assert {m.header.frame_id for m in wrench} == {"ft_sensor"}
        # quaternion signs flip between consecutive messages, the rotation does not jump
        q = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                       m.pose.orientation.w] for m in poses])
        dots = np.sum(q[1:] * q[:-1], axis=1)
        assert np.any(dots < 0) and np.all(np.abs(dots) > 0.99)
        assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-5)
        # realistic sensor resolution: F on a 1/64 N grid, T on 1/1024 N m
        w = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                       m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for m in wrench])
        np.testing.assert_array_equal(w[:, :3] * 64, np.round(w[:, :3] * 64))
        np.testing.assert_array_equal(w[:, 3:] * 1024, np.round(w[:, 3:] * 1024))
        assert 0.03 < np.median(np.abs(np.diff(w[:, 2]))) < 0.5  # sensor noise


@pytest.mark.parametrize("ds", datasets(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_outcome_relative_to_the_commanded_goal(ds: Path) -> None:
    demo = goal_frame(read(ds / "demo.mcap", [POSE_TOPIC, GOAL_TOPIC]))
    assert np.linalg.norm(demo[-1]) < 1e-3
    assert np.linalg.norm(demo[0]) > 0.1  # starts tens of centimetres away
    for r in rows(ds / "truth.csv"):
        s = goal_frame(read(ds / r["log"], [POSE_TOPIC, GOAL_TOPIC]))
        assert np.linalg.norm(s[0]) > 0.1
        end = np.linalg.norm(s[-1])
        if r["label"] == "success":
            assert end < 1e-3, f"{ds / r['log']} ends {end * 1e3:.2f} mm from its goal"
        elif r["failure_mode"] == "jam":
            assert end > 1e-3, f"{ds / r['log']}: a jam ends {end * 1e3:.2f} mm from its goal"


@pytest.mark.parametrize("task", [t for t in TASKS if t != "speaker_screwing"])
def test_no_contact_far_from_the_goal(task: str) -> None:
    """Away from the part the wrench is bias, inertia and noise (the seed's GP premise)."""
    ds = SAMPLE_LOGS / task / "dataset1"
    successes = [r["log"] for r in rows(ds / "labels.csv") if r["label"] == "success"]
    for name in ["demo.mcap", *successes[:2]]:
        log = read(ds / name)
        dist = np.linalg.norm(goal_frame(log), axis=1)
        t_pose = np.array([s for _, s, _ in log[POSE_TOPIC]])  # one clock stamps both
        t_w = np.array([s for _, s, _ in log[WRENCH_TOPIC]])
        w = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                       m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]
                      for _, _, m in log[WRENCH_TOPIC]])
        far = np.interp(t_w, t_pose, dist) > 0.05
        assert far.sum() > 100
        assert np.abs(w[far, :3]).max() < 3.0 and np.abs(w[far, 3:]).max() < 0.3
        assert np.abs(w[~far, 2]).max() > 5.0  # and a contact near it


def test_size_budget() -> None:
    files = [p for p in SAMPLE_LOGS.rglob("*") if p.is_file() and "model" not in p.parts]
    assert sum(p.stat().st_size for p in files) <= BUDGET_BYTES


def test_errors_speak_to_the_operator(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="unknown task 'peg_in_hole'; available: square_snap"):
        sim.generate_dataset_tree(tmp_path, tasks=["peg_in_hole"])
    with pytest.raises(UsageError, match="available: jam, partial_snap"):
        sim.simulate_run("square_snap_fit", kind="reproduction", success=False,
                         demo_style=1, rng=np.random.default_rng(0), failure_mode="melted")
    with pytest.raises(UsageError, match="demos are successes"):
        sim.simulate_run("screwing", kind="demo", success=False, demo_style=1,
                         rng=np.random.default_rng(0))
    with pytest.raises(UsageError, match="datasets 1..1, not 2"):
        sim.generate_dataset(tmp_path, "tweeter_snap_fit", 2)
    assert not any(tmp_path.iterdir())
