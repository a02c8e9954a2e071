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

from mapcli.sim.sensor import SimulatedRun

WRENCH_TOPIC, POSE_TOPIC, GOAL_TOPIC = "/ft_sensor/wrench", "/robot/ee_pose", "/robot/goal_pose"
WRENCH_FRAME, POSE_FRAME = "ft_sensor", "base_link"
MCAP_CHUNK_SIZE = 4 * 1024 * 1024


_SEP = "=" * 80
_DEFS = {
    "builtin_interfaces/Time": (
        "# This message communicates ROS Time defined here:\n"
        "# https://design.ros2.org/articles/clock_and_time.html\n\n"
        "# The seconds component, valid over all int32 values.\nint32 sec\n\n"
        "# The nanoseconds component, valid in the range [0, 1e9).\nuint32 nanosec\n"),
    "std_msgs/Header": (
        "# Standard metadata for higher-level stamped data types.\n"
        "# This is generally used to communicate timestamped data\n"
        "# in a particular coordinate frame.\n\n"
        "# Two-integer timestamp that is expressed as seconds and nanoseconds.\n"
        "builtin_interfaces/Time stamp\n\n"
        "# Transform frame with which this data is associated.\nstring frame_id\n"),
    "geometry_msgs/Vector3": (
        "# This represents a vector in free space.\n\n"
        "# This is semantically different than a point.\n"
        "# A vector is always anchored at the origin.\n"
        "# When a transform is applied to a vector, only the rotational component is applied.\n\n"
        "float64 x\nfloat64 y\nfloat64 z\n"),
    "geometry_msgs/Wrench": (
        "# This represents force in free space, separated into its linear and angular parts.\n\n"
        "Vector3  force\nVector3  torque\n"),
    "geometry_msgs/Point": (
        "# This contains the position of a point in free space\n"
        "float64 x\nfloat64 y\nfloat64 z\n"),
    "geometry_msgs/Quaternion": (
        "# This represents an orientation in free space in quaternion form.\n\n"
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"),
    "geometry_msgs/Pose": (
        "# A representation of pose in free space, composed of position and orientation.\n\n"
        "Point position\nQuaternion orientation\n"),
}
WRENCH_STAMPED_DEF = "\n".join(
    ["# A wrench with reference coordinate frame and timestamp\n\n"
     "std_msgs/Header header\nWrench wrench\n"]
    + [f"{_SEP}\nMSG: {name}\n{_DEFS[name]}" for name in
       ("geometry_msgs/Wrench", "geometry_msgs/Vector3", "std_msgs/Header",
        "builtin_interfaces/Time")])
POSE_STAMPED_DEF = "\n".join(
    ["# A Pose with reference coordinate frame and timestamp\n\nstd_msgs/Header header\n"
     "Pose pose\n"]
    + [f"{_SEP}\nMSG: {name}\n{_DEFS[name]}" for name in
       ("geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
        "std_msgs/Header", "builtin_interfaces/Time")])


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
