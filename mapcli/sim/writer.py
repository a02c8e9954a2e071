"""Writing a simulated run as ``ros2 bag record -s mcap`` would.

cdr messages with full ros2msg schemas: ``geometry_msgs/msg/WrenchStamped`` on
``/ft_sensor/wrench`` (250 Hz, sensor frame), ``geometry_msgs/msg/PoseStamped``
on ``/robot/ee_pose`` (100 Hz) and the commanded goal on ``/robot/goal_pose``
(republished every second); zstd chunks, deterministic bytes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

from mapcli.logs.definitions import msg_definition
from mapcli.sim.sensor import SimulatedRun

WRENCH_TOPIC, POSE_TOPIC, GOAL_TOPIC = "/ft_sensor/wrench", "/robot/ee_pose", "/robot/goal_pose"
WRENCH_FRAME, POSE_FRAME = "ft_sensor", "base_link"
MCAP_CHUNK_SIZE = 4 * 1024 * 1024


# The recorder's concatenated definitions, from the one place logs and tests use too.
WRENCH_STAMPED_DEF = msg_definition("geometry_msgs/msg/WrenchStamped")
POSE_STAMPED_DEF = msg_definition("geometry_msgs/msg/PoseStamped")


def _header(stamp_ns: int, frame: str) -> dict:
    return {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}, "frame_id": frame}


def _pose(stamp_ns: int, p: Sequence[float], q: Sequence[float]) -> dict:
    return {"header": _header(stamp_ns, POSE_FRAME),
            "pose": {"position": {"x": p[0], "y": p[1], "z": p[2]},
                     "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}}}


def write_run_mcap(path: Path, run: SimulatedRun) -> None:
    """Write ``run`` as a ROS 2 MCAP file (zstd chunks, deterministic bytes).

    Log and publish times come from the simulation clock; the writer adds no
    wall-clock or random content, so equal runs give byte-identical files.
    """
    events: list[tuple[int, int, int]] = []  # (log time, stream, index)
    for stream, log in enumerate((run.wrench_log_ns, run.pose_log_ns, run.goal_log_ns)):
        events += [(int(t), stream, i) for i, t in enumerate(log)]
    events.sort()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        writer = Writer(f, chunk_size=MCAP_CHUNK_SIZE, compression=CompressionType.ZSTD)
        wrench_schema = writer.register_msgdef("geometry_msgs/msg/WrenchStamped",
                                               WRENCH_STAMPED_DEF)
        pose_schema = writer.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED_DEF)
        wr, ws = run.wrench.tolist(), run.wrench_stamp_ns.tolist()
        pp, pq, ps = run.position_m.tolist(), run.orientation_xyzw.tolist(), run.pose_stamp_ns
        gp, gq = run.goal_position_m.tolist(), run.goal_orientation_xyzw.tolist()
        for log_ns, stream, i in events:
            if stream == 0:
                v = wr[i]
                msg = {"header": _header(int(ws[i]), WRENCH_FRAME),
                       "wrench": {"force": {"x": v[0], "y": v[1], "z": v[2]},
                                  "torque": {"x": v[3], "y": v[4], "z": v[5]}}}
                writer.write_message(WRENCH_TOPIC, wrench_schema, msg, log_time=log_ns,
                                     publish_time=log_ns)
            elif stream == 1:
                writer.write_message(POSE_TOPIC, pose_schema, _pose(int(ps[i]), pp[i], pq[i]),
                                     log_time=log_ns, publish_time=log_ns)
            else:
                msg = _pose(int(run.goal_stamp_ns[i]), gp, gq[i])
                writer.write_message(GOAL_TOPIC, pose_schema, msg, log_time=log_ns,
                                     publish_time=log_ns)
        writer.finish()
