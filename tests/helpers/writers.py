"""Small test logs written with the real writers, from numpy arrays.

Every test module builds its own data with these::

    demo = make_arrays(n_wrench=200, n_pose=20)
    write_ros2_log(tmp_path / "run.mcap", **demo.kwargs())

Writers: ``mcap_ros2.writer.Writer`` (:func:`write_ros2_log`),
``mcap_ros1.writer.Writer`` (:func:`write_ros1_log`), plain ``mcap.writer.Writer``
with JSON (:func:`write_json_log`), and the independent ``rosbags.rosbag2.Writer``
(:func:`write_rosbags_log`). Times: ``*_t_ns`` are the sensor times; a message's
header stamp is ``t + header_offset_ns`` and its log time ``t`` plus a jitter
in ``[0, log_time_jitter_ns)``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter

from mapcli.logs import definitions

WRENCH_TOPIC = "/ft_sensor/wrench"
POSE_TOPIC = "/robot/ee_pose"
GOAL_TOPIC = "/robot/goal_pose"
ENDPOINT_TOPIC = "/robot/limb/right/endpoint_state"
T0_NS = 1_700_000_000_000_000_000

T = TypeVar("T")
Row = Sequence[float] | np.ndarray  # one row of values

def msg_definition(type_name: str, *, ros: int = 2) -> str:
    """The definition test logs are written with: the standard one without its comments.

    Small schemas keep the 4 KiB test chunks holding many messages.
    """
    return definitions.msg_definition(type_name, ros=ros, comments=False)


# --------------------------------------------------------------------------- test data


@dataclass(frozen=True)
class Arrays:
    """One synthetic run: wrench (n, 6) at ``wrench_t_ns``, pose (m, 7) at ``pose_t_ns``."""

    wrench_t_ns: np.ndarray
    wrench: np.ndarray
    pose_t_ns: np.ndarray
    pose: np.ndarray
    goal: np.ndarray

    def kwargs(self, *, goal: bool = True) -> dict[str, Any]:
        """The arrays as keyword arguments of the ``write_*_log`` functions."""
        return {"wrench_t_ns": self.wrench_t_ns, "wrench": self.wrench,
                "pose_t_ns": self.pose_t_ns, "pose": self.pose,
                "goal": self.goal if goal else None}


def make_arrays(n_wrench: int = 200, n_pose: int = 20, *, duration_s: float = 2.0,
                seed: int = 0, t0_ns: int = T0_NS) -> Arrays:
    """Random but plausible arrays: forces of a few N, unit quaternions, goal = last pose."""
    rng = np.random.default_rng(seed)
    wrench_t = t0_ns + np.round(np.linspace(0, duration_s, n_wrench) * 1e9).astype(np.int64)
    pose_t = t0_ns + np.round(np.linspace(0, duration_s, n_pose) * 1e9).astype(np.int64)
    wrench = rng.normal(0.0, [5, 5, 10, 0.5, 0.5, 0.2], size=(n_wrench, 6))
    q = rng.normal(size=(n_pose, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    position = np.cumsum(rng.normal(0, 1e-3, size=(n_pose, 3)), axis=0) + [0.4, 0.0, 0.3]
    pose = np.hstack([position, q])
    goal = pose[-1] + [0.0, 0.0, -0.002, 0, 0, 0, 0]
    goal[3:] /= np.linalg.norm(goal[3:])
    return Arrays(wrench_t, wrench, pose_t, pose, goal)


# --------------------------------------------------------------------------- message dicts


def _stamp(t_ns: int, ros: int) -> dict[str, int]:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nsec} if ros == 2 else {"secs": sec, "nsecs": nsec}


def _xyz(v: Row) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _xyzw(v: Row) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2]), "w": float(v[3])}


def _wrench(v: Row) -> dict[str, Any]:
    return {"force": _xyz(v[0:3]), "torque": _xyz(v[3:6])}


def _pose(v: Row) -> dict[str, Any]:
    return {"position": _xyz(v[0:3]), "orientation": _xyzw(v[3:7])}


def ros_message(type_name: str, values: Row, stamp_ns: int, *, ros: int = 2,
                wrench: Row | None = None) -> dict[str, Any]:
    """A message of ``type_name`` as nested dicts: ``values`` are a wrench (6) or pose (7).

    For ``baxter_core_msgs/EndpointState`` ``values`` is the pose and ``wrench`` the wrench.
    """
    name = type_name.split("/")[-1]
    header: dict[str, Any] = {"stamp": _stamp(stamp_ns, ros), "frame_id": "base"}
    if ros == 1:
        header["seq"] = 0
    zeros36 = [0.0] * 36
    if name == "Wrench":
        return _wrench(values)
    if name == "WrenchStamped":
        return {"header": header, "wrench": _wrench(values)}
    if name == "Pose":
        return _pose(values)
    if name == "PoseStamped":
        return {"header": header, "pose": _pose(values)}
    if name == "PoseWithCovarianceStamped":
        return {"header": header, "pose": {"pose": _pose(values), "covariance": zeros36}}
    if name == "TransformStamped":
        return {"header": header, "child_frame_id": "tool0",
                "transform": {"translation": _xyz(values[0:3]), "rotation": _xyzw(values[3:7])}}
    if name == "Odometry":
        twist = {"linear": _xyz([0, 0, 0]), "angular": _xyz([0, 0, 0])}
        return {"header": header, "child_frame_id": "tool0",
                "pose": {"pose": _pose(values), "covariance": zeros36},
                "twist": {"twist": twist, "covariance": zeros36}}
    if name == "EndpointState":
        assert wrench is not None
        return {"header": header, "pose": _pose(values),
                "twist": {"linear": _xyz([0, 0, 0]), "angular": _xyz([0, 0, 0])},
                "wrench": _wrench(wrench)}
    raise ValueError(f"no message builder for {type_name}")


# --------------------------------------------------------------------------- raw channels


@dataclass(frozen=True)
class RawChannel:
    """A channel written byte for byte: ``messages`` are ``(log_time_ns, data)`` pairs."""

    topic: str
    message_encoding: str
    schema_name: str = ""
    schema_encoding: str = ""
    schema_data: bytes = b""
    messages: Sequence[tuple[int, bytes]] = ()


def broken_schema_channel(topic: str = "/diagnostics/broken", *, n: int = 3,
                          t0_ns: int = T0_NS) -> RawChannel:
    """A cdr channel whose ros2msg schema fails to parse (like some service-event schemas)."""
    return RawChannel(topic, "cdr", "bad_msgs/msg/Broken", "ros2msg",
                      b"this is not a message definition\nint32 1bad",
                      [(t0_ns + i, b"\x00\x01\x00\x00garbage") for i in range(n)])


def json_channel(topic: str, messages: Sequence[tuple[int, Any]], *, schema: bool = True,
                 schema_name: str = "") -> RawChannel:
    """A JSON channel, with a jsonschema derived from its first message or with none."""
    data = [(t, json.dumps(m).encode()) for t, m in messages]
    if not schema:
        return RawChannel(topic, "json", messages=data)
    return RawChannel(topic, "json", schema_name or topic.strip("/").replace("/", "."),
                      "jsonschema", json.dumps(json_schema_of(messages[0][1])).encode(), data)


def json_schema_of(example: Any) -> dict[str, Any]:
    """A jsonschema describing ``example`` (objects, numbers, strings, arrays)."""
    if isinstance(example, Mapping):
        return {"type": "object",
                "properties": {k: json_schema_of(v) for k, v in example.items()}}
    if isinstance(example, bool):
        return {"type": "boolean"}
    if isinstance(example, int | float):
        return {"type": "number"}
    if isinstance(example, list):
        return {"type": "array", "items": json_schema_of(example[0]) if example else {}}
    return {"type": "string"}


def interleave(streams: Sequence[Sequence[T]]) -> list[T]:
    """Merges streams as a recorder would: each keeps its own order, all advance together."""
    keyed = [((i + 0.5) / len(stream), k, item)
             for k, stream in enumerate(streams) for i, item in enumerate(stream)]
    keyed.sort(key=lambda entry: (entry[0], entry[1]))
    return [item for _, _, item in keyed]


def _write_raw(writer: McapWriter, channels: Sequence[RawChannel]) -> None:
    ids = []
    for raw in channels:
        schema_id = 0
        if raw.schema_encoding or raw.schema_name:
            schema_id = writer.register_schema(raw.schema_name, raw.schema_encoding,
                                               raw.schema_data)
        ids.append(writer.register_channel(raw.topic, raw.message_encoding, schema_id))
    streams = [[(cid, t, data) for t, data in raw.messages]
               for cid, raw in zip(ids, channels, strict=True)]
    for channel_id, t, data in interleave(streams):
        writer.add_message(channel_id, log_time=t, data=data, publish_time=t)


def _compression(name: str) -> CompressionType:
    return {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[name]


def _log_times(t_ns: np.ndarray, jitter_ns: int, rng: np.random.Generator) -> np.ndarray:
    t = np.asarray(t_ns, dtype=np.int64)
    if jitter_ns:
        t = t + rng.integers(0, jitter_ns, size=len(t))
    return t


def _goal_rows(goal: np.ndarray | None, goal_t_ns: Sequence[int] | None,
               pose_t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if goal is None:
        return np.zeros((0, 7)), np.zeros(0, dtype=np.int64)
    rows = np.atleast_2d(np.asarray(goal, dtype=np.float64))
    if goal_t_ns is None:
        t = int(pose_t_ns[0]) + np.arange(len(rows), dtype=np.int64)
    else:
        t = np.asarray(goal_t_ns, dtype=np.int64)
    return rows, t


def goal_metadata(goal: Row) -> dict[str, str]:
    """The ``mapcli`` metadata record holding a goal, exactly (repr of each float)."""
    return {"goal": ",".join(repr(float(v)) for v in goal)}


# --------------------------------------------------------------------------- ROS 2


def write_ros2_log(
    path: str | Path, *, wrench_t_ns: np.ndarray, wrench: np.ndarray,
    pose_t_ns: np.ndarray, pose: np.ndarray, goal: np.ndarray | None = None,
    goal_t_ns: Sequence[int] | None = None, goal_as: str = "topic",
    header_offset_ns: int = 0, log_time_jitter_ns: int = 0, seed: int = 0,
    wrench_type: str = "geometry_msgs/msg/WrenchStamped",
    pose_type: str = "geometry_msgs/msg/PoseStamped",
    wrench_topic: str = WRENCH_TOPIC, pose_topic: str = POSE_TOPIC, goal_topic: str = GOAL_TOPIC,
    second_wrench_topic: str | None = None, broken_schema_topic: str | None = None,
    extra_channels: Sequence[RawChannel] = (),
    metadata: Mapping[str, Mapping[str, str]] | None = None,
    chunk_size: int = 4096, compression: str = "zstd",
) -> Path:
    """Writes a ROS 2 log with ``mcap_ros2.writer.Writer``; returns its path.

    ``goal`` (7,) or (k, 7) goes to ``goal_topic`` as PoseStamped (``goal_as``
    ``"topic"``), to a ``mapcli`` metadata record (``"metadata"``) or both
    (``"both"``). ``second_wrench_topic`` carries ``2 * wrench``;
    ``broken_schema_topic`` a channel whose schema fails to parse. Pose types:
    PoseStamped, Pose, PoseWithCovarianceStamped, TransformStamped,
    nav_msgs/msg/Odometry; wrench types: WrenchStamped, Wrench.
    """
    from mcap_ros2.writer import Writer

    path = Path(path)
    rng = np.random.default_rng(seed)
    goal_rows, goal_t = _goal_rows(goal, goal_t_ns, pose_t_ns)
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=chunk_size, compression=_compression(compression))
        schemas: dict[str, Any] = {}

        def schema(type_name: str) -> Any:
            if type_name not in schemas:
                schemas[type_name] = writer.register_msgdef(type_name, msg_definition(type_name))
            return schemas[type_name]

        streams: list[list[tuple[str, str, int, int, np.ndarray]]] = []

        def add(topic: str, type_name: str, t_ns: np.ndarray, values: np.ndarray) -> None:
            log_t = _log_times(t_ns, log_time_jitter_ns, rng)
            streams.append([(topic, type_name, int(t), int(lt), row)
                            for t, lt, row in zip(t_ns, log_t, values, strict=True)])

        add(wrench_topic, wrench_type, wrench_t_ns, wrench)
        add(pose_topic, pose_type, pose_t_ns, pose)
        if second_wrench_topic:
            add(second_wrench_topic, wrench_type, wrench_t_ns, 2.0 * np.asarray(wrench))
        if goal is not None and goal_as in ("topic", "both"):
            add(goal_topic, "geometry_msgs/msg/PoseStamped", goal_t, goal_rows)
        for topic, type_name, t, lt, row in interleave(streams):
            message = ros_message(type_name, row, t + header_offset_ns)
            writer.write_message(topic, schema(type_name), message, log_time=lt)
        if goal is not None and goal_as in ("metadata", "both"):
            writer.add_metadata("mapcli", goal_metadata(goal_rows[-1]))
        for name, data in (metadata or {}).items():
            writer.add_metadata(name, dict(data))
        raw = list(extra_channels)
        if broken_schema_topic:
            raw.append(broken_schema_channel(broken_schema_topic))
        _write_raw(writer._writer, raw)  # the ROS 2 writer cannot write unparsable schemas
        writer.finish()
    return path


def write_endpoint_state_log(
    path: str | Path, *, t_ns: np.ndarray, wrench: np.ndarray, pose: np.ndarray, ros: int = 1,
    topic: str = ENDPOINT_TOPIC, also_wrench_topic: str | None = None,
    also_pose_topic: str | None = None, header_offset_ns: int = 0,
) -> Path:
    """A baxter ``EndpointState`` log (pose + twist + wrench in one message), ROS 1 or 2.

    ``also_wrench_topic`` / ``also_pose_topic`` add dedicated WrenchStamped /
    PoseStamped channels carrying ``2 * wrench`` / the same poses shifted by +1 m in x.
    """
    path = Path(path)
    streams: list[tuple[str, str, np.ndarray, np.ndarray, np.ndarray | None]] = [
        (topic, "baxter_core_msgs/msg/EndpointState", t_ns, pose, wrench)]
    if also_wrench_topic:
        streams.append((also_wrench_topic, "geometry_msgs/msg/WrenchStamped", t_ns,
                        2.0 * np.asarray(wrench), None))
    if also_pose_topic:
        streams.append((also_pose_topic, "geometry_msgs/msg/PoseStamped", t_ns,
                        np.asarray(pose) + [1.0, 0, 0, 0, 0, 0, 0], None))
    if ros == 2:
        from mcap_ros2.writer import Writer as Ros2Writer

        with open(path, "wb") as f:
            writer2 = Ros2Writer(f, chunk_size=4096)
            for name, type_name, times, values, extra in streams:
                schema = writer2.register_msgdef(type_name, msg_definition(type_name))
                for i, (t, row) in enumerate(zip(times, values, strict=True)):
                    message = ros_message(type_name, row, int(t) + header_offset_ns,
                                          wrench=None if extra is None else extra[i])
                    writer2.write_message(name, schema, message, log_time=int(t))
            writer2.finish()
        return path
    _write_ros1(path, streams, header_offset_ns, 0,
                np.random.default_rng(0))
    return path


# --------------------------------------------------------------------------- ROS 1


def _ros1_class(type_name: str, cache: dict[str, Any]) -> Any:
    parts = type_name.split("/")
    name = f"{parts[0]}/{parts[-1]}"
    if name not in cache:
        try:
            from genpy import dynamic
        except ImportError:
            from mcap_ros1._vendor.genpy import dynamic
        cache[name] = dynamic.generate_dynamic(name, msg_definition(name, ros=1))[name]
    return cache[name]


def _fill(obj: Any, values: Mapping[str, Any]) -> None:
    for key, value in values.items():
        if isinstance(value, Mapping):
            _fill(getattr(obj, key), value)
        else:
            setattr(obj, key, value)


def _write_ros1(path: Path, streams: Sequence[tuple[str, str, Any, Any, Any]],
                header_offset_ns: int, log_time_jitter_ns: int, rng: np.random.Generator,
                metadata: Mapping[str, Mapping[str, str]] | None = None) -> None:
    from mcap_ros1.writer import Writer

    cache: dict[str, Any] = {}
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=4096)
        items = []
        for topic, type_name, times, values, extra in streams:
            log_t = _log_times(times, log_time_jitter_ns, rng)
            items.append([(topic, type_name, int(t), int(lt), row,
                           None if extra is None else extra[i])
                          for i, (t, lt, row) in enumerate(zip(times, log_t, values,
                                                               strict=True))])
        for topic, type_name, t, lt, row, wrench in interleave(items):
            message = _ros1_class(type_name, cache)()
            _fill(message, ros_message(type_name, row, t + header_offset_ns, ros=1,
                                       wrench=wrench))
            writer.write_message(topic, message, log_time=lt)
        for name, data in (metadata or {}).items():
            writer.add_metadata(name, dict(data))
        writer.finish()


def write_ros1_log(
    path: str | Path, *, wrench_t_ns: np.ndarray, wrench: np.ndarray,
    pose_t_ns: np.ndarray, pose: np.ndarray, goal: np.ndarray | None = None,
    goal_t_ns: Sequence[int] | None = None, goal_as: str = "topic",
    header_offset_ns: int = 0, log_time_jitter_ns: int = 0, seed: int = 0,
    wrench_type: str = "geometry_msgs/WrenchStamped", pose_type: str = "geometry_msgs/PoseStamped",
    wrench_topic: str = WRENCH_TOPIC, pose_topic: str = POSE_TOPIC, goal_topic: str = GOAL_TOPIC,
) -> Path:
    """Writes a ROS 1 log with ``mcap_ros1.writer.Writer`` (genpy messages); returns its path."""
    path = Path(path)
    goal_rows, goal_t = _goal_rows(goal, goal_t_ns, pose_t_ns)
    streams: list[tuple[str, str, Any, Any, Any]] = [
        (wrench_topic, wrench_type, wrench_t_ns, wrench, None),
        (pose_topic, pose_type, pose_t_ns, pose, None)]
    if goal is not None and goal_as in ("topic", "both"):
        streams.append((goal_topic, "geometry_msgs/PoseStamped", goal_t, goal_rows, None))
    metadata = None
    if goal is not None and goal_as in ("metadata", "both"):
        metadata = {"mapcli": goal_metadata(goal_rows[-1])}
    _write_ros1(path, streams, header_offset_ns, log_time_jitter_ns,
                np.random.default_rng(seed), metadata)
    return path


# --------------------------------------------------------------------------- JSON


def json_wrench(values: Row, stamp_ns: int | None, layout: str = "top"
                ) -> dict[str, Any]:
    """A JSON wrench: ``force``/``torque`` at the top (``"top"``) or under ``wrench``."""
    message: dict[str, Any] = {}
    if stamp_ns is not None:
        message["header"] = {"stamp": _stamp(stamp_ns, 2), "frame_id": "ft"}
    message.update(_wrench(values) if layout == "top" else {"wrench": _wrench(values)})
    return message


def json_pose(values: Row, stamp_ns: int | None, layout: str = "foxglove"
              ) -> dict[str, Any]:
    """A JSON pose: Foxglove PoseInFrame (``"foxglove"``), top-level or under ``pose``."""
    if layout == "foxglove":
        sec, nsec = divmod(int(stamp_ns or 0), 1_000_000_000)
        message: dict[str, Any] = {"timestamp": {"sec": sec, "nsec": nsec}} if (
            stamp_ns is not None) else {}
        return {**message, "frame_id": "base", "pose": _pose(values)}
    message = {}
    if stamp_ns is not None:
        message["header"] = {"stamp": _stamp(stamp_ns, 2), "frame_id": "base"}
    message.update(_pose(values) if layout == "top" else {"pose": _pose(values)})
    return message


def write_json_log(
    path: str | Path, *, wrench_t_ns: np.ndarray, wrench: np.ndarray,
    pose_t_ns: np.ndarray, pose: np.ndarray, goal: np.ndarray | None = None,
    goal_t_ns: Sequence[int] | None = None, goal_as: str = "topic", schema: bool = True,
    wrench_layout: str = "top", pose_layout: str = "foxglove", stamps: bool = True,
    header_offset_ns: int = 0, wrench_topic: str = WRENCH_TOPIC, pose_topic: str = POSE_TOPIC,
    goal_topic: str = GOAL_TOPIC, extra_channels: Sequence[RawChannel] = (),
    chunk_size: int = 4096, indexed: bool = True,
) -> Path:
    """Writes a JSON log with plain ``mcap.writer.Writer``, with jsonschemas or schemaless.

    ``indexed=False`` writes no chunks and no summary (as a streaming recorder might).
    """
    path = Path(path)
    goal_rows, goal_t = _goal_rows(goal, goal_t_ns, pose_t_ns)

    def stamp(t: int) -> int | None:
        return int(t) + header_offset_ns if stamps else None

    channels = [
        json_channel(wrench_topic, [(int(t), json_wrench(v, stamp(t), wrench_layout))
                                    for t, v in zip(wrench_t_ns, wrench, strict=True)],
                     schema=schema, schema_name="mapcli.Wrench"),
        json_channel(pose_topic, [(int(t), json_pose(v, stamp(t), pose_layout))
                                  for t, v in zip(pose_t_ns, pose, strict=True)],
                     schema=schema, schema_name="foxglove.PoseInFrame"),
    ]
    if goal is not None and goal_as in ("topic", "both"):
        channels.append(json_channel(goal_topic, [(int(t), json_pose(v, stamp(t), pose_layout))
                                                  for t, v in zip(goal_t, goal_rows, strict=True)],
                                     schema=schema, schema_name="foxglove.PoseInFrame"))
    metadata = {"mapcli": goal_metadata(goal_rows[-1])} if (
        goal is not None and goal_as in ("metadata", "both")) else None
    return write_channels_log(path, [*channels, *extra_channels], metadata=metadata,
                              chunk_size=chunk_size, indexed=indexed)


def write_channels_log(path: str | Path, channels: Sequence[RawChannel], *,
                       metadata: Mapping[str, Mapping[str, str]] | None = None,
                       chunk_size: int = 4096, indexed: bool = True) -> Path:
    """Writes raw channels (interleaved) with plain ``mcap.writer.Writer``; returns the path."""
    path = Path(path)
    options: dict[str, Any] = {} if indexed else {
        "use_chunking": False, "use_statistics": False, "repeat_channels": False,
        "repeat_schemas": False, "use_summary_offsets": False, "index_types": IndexType.NONE}
    with open(path, "wb") as f:
        writer = McapWriter(f, chunk_size=chunk_size, **options)
        writer.start(profile="", library="mapcli tests")
        _write_raw(writer, channels)
        for name, data in (metadata or {}).items():
            writer.add_metadata(name, dict(data))
        writer.finish()
    return path


# --------------------------------------------------------------------------- rosbags


def write_rosbags_log(
    bag_dir: str | Path, *, wrench_t_ns: np.ndarray, wrench: np.ndarray,
    pose_t_ns: np.ndarray, pose: np.ndarray, goal: np.ndarray | None = None,
    header_offset_ns: int = 0, version: int = 9,
) -> Path:
    """Writes a rosbag2 directory (MCAP storage) with ``rosbags``; returns the directory.

    Messages are serialised by rosbags' own ROS 2 Humble typestore, independent
    of mcap_ros2.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    Time, Header = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
    Vector3, Point = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Point"]
    Quaternion = types["geometry_msgs/msg/Quaternion"]

    def header(t: int) -> Any:
        sec, nsec = divmod(int(t) + header_offset_ns, 1_000_000_000)
        return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id="base")

    def wrench_msg(t: int, v: np.ndarray) -> Any:
        return types["geometry_msgs/msg/WrenchStamped"](header=header(t), wrench=types[
            "geometry_msgs/msg/Wrench"](force=Vector3(x=v[0], y=v[1], z=v[2]),
                                        torque=Vector3(x=v[3], y=v[4], z=v[5])))

    def pose_msg(t: int, v: np.ndarray) -> Any:
        return types["geometry_msgs/msg/PoseStamped"](header=header(t), pose=types[
            "geometry_msgs/msg/Pose"](position=Point(x=v[0], y=v[1], z=v[2]),
                                      orientation=Quaternion(x=v[3], y=v[4], z=v[5], w=v[6])))

    bag_dir = Path(bag_dir)
    with Writer(bag_dir, version=version, storage_plugin=StoragePlugin.MCAP) as writer:  # type: ignore[arg-type]
        rows: list[tuple[str, str, Any, Any, Any]] = [
            (WRENCH_TOPIC, "geometry_msgs/msg/WrenchStamped", wrench_t_ns, wrench, wrench_msg),
            (POSE_TOPIC, "geometry_msgs/msg/PoseStamped", pose_t_ns, pose, pose_msg)]
        if goal is not None:
            rows.append((GOAL_TOPIC, "geometry_msgs/msg/PoseStamped", [pose_t_ns[-1]],
                         [goal], pose_msg))
        for topic, msgtype, times, values, build in rows:
            connection = writer.add_connection(topic, msgtype, typestore=store)
            for t, v in zip(times, values, strict=True):
                data = store.serialize_cdr(build(t, np.asarray(v, dtype=float)), msgtype)
                writer.write(connection, int(t), data)
    return bag_dir


# --------------------------------------------------------------------------- silent JSON schemas

SILENT_SCHEMAS = ("none", "object")


def silent_json_channel(topic: str, messages: Sequence[tuple[int, Any]], schema: str
                        ) -> RawChannel:
    """A JSON channel whose schema says nothing about its fields.

    ``schema``: ``"none"`` (``schema_id`` 0) or ``"object"`` (a jsonschema
    ``{"type": "object"}``, listing no properties).
    """
    data = [(t, json.dumps(m).encode()) for t, m in messages]
    if schema == "none":
        return RawChannel(topic, "json", messages=data)
    assert schema == "object", schema
    return RawChannel(topic, "json", topic.strip("/").replace("/", "."), "jsonschema",
                      b'{"type": "object"}', data)


def write_silent_json_log(
    path: str | Path, *, wrench_t_ns: np.ndarray, wrench: np.ndarray,
    pose_t_ns: np.ndarray, pose: np.ndarray, goal: np.ndarray | None = None,
    goal_t_ns: Sequence[int] | None = None, schema: str = "none", wrench_layout: str = "top",
    pose_layout: str = "top", stamps: bool = False, indexed: bool = True,
    wrench_topic: str = WRENCH_TOPIC, pose_topic: str = POSE_TOPIC,
    goal_topic: str = GOAL_TOPIC, extra_channels: Sequence[RawChannel] = (),
) -> Path:
    """A JSON log, written with plain ``mcap.writer.Writer``, whose schemas say nothing.

    Layouts as :func:`json_wrench` / :func:`json_pose`; ``stamps`` adds a
    ``header.stamp`` (``timestamp`` for the Foxglove pose layout) equal to the log time.
    """
    goal_rows, goal_t = _goal_rows(goal, goal_t_ns, pose_t_ns)

    def stamp(t: int) -> int | None:
        return int(t) if stamps else None

    def poses(times: Any, rows: Any) -> list[tuple[int, Any]]:
        return [(int(t), json_pose(v, stamp(t), pose_layout))
                for t, v in zip(times, rows, strict=True)]

    channels = [
        silent_json_channel(wrench_topic, [(int(t), json_wrench(v, stamp(t), wrench_layout))
                                           for t, v in zip(wrench_t_ns, wrench, strict=True)],
                            schema),
        silent_json_channel(pose_topic, poses(pose_t_ns, pose), schema)]
    if goal is not None:
        channels.append(silent_json_channel(goal_topic, poses(goal_t, goal_rows), schema))
    return write_channels_log(path, [*channels, *extra_channels], indexed=indexed)


def write_plain_ros2(path: Path, arrays: dict[str, Any], *, crcs: bool,
                     compression: str = "none", chunk_size: int = 4096) -> Path:
    """A ROS 2 log like the toy ones (``snap_fit_arrays``), written with chosen chunk CRCs
    and compression, in small chunks so that damage lands in one of many."""
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    kind = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}[compression]
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=chunk_size, compression=kind, enable_crcs=crcs)
        types = {"wrench": "geometry_msgs/msg/WrenchStamped",
                 "pose": "geometry_msgs/msg/PoseStamped"}
        schemas = {k: writer.register_msgdef(v, msg_definition(v)) for k, v in types.items()}
        rows = [[(WRENCH_TOPIC, "wrench", int(t), v)
                 for t, v in zip(arrays["wrench_t_ns"], arrays["wrench"], strict=True)],
                [(POSE_TOPIC, "pose", int(t), v)
                 for t, v in zip(arrays["pose_t_ns"], arrays["pose"], strict=True)],
                [(GOAL_TOPIC, "pose", int(arrays["pose_t_ns"][0]), arrays["goal"])]]
        for topic, role, t, values in interleave(rows):
            writer.write_message(topic, schemas[role], ros_message(types[role], values, t),
                                 log_time=t)
        writer.finish()
    return path
