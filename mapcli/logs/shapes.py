"""Message shapes: which channels carry a wrench, a pose or a header stamp.

A channel is classified from its schema alone, without decoding it: the
top-level field lines of a ``ros2msg``/``ros1msg`` definition (e.g.
``geometry_msgs/Wrench wrench``, ``std_msgs/Header header``), or the properties
of a ``jsonschema``. A JSON channel whose schema says nothing (none, not a
jsonschema, or one listing no properties, such as ``{"type": "object"}``) is
classified by the keys of its first few decoded messages
(:func:`shape_from_json_messages`).
The result is a :class:`Shape`: attribute (or key) paths to the wrench, the
pose and the stamp, from which :func:`wrench_getter`, :func:`pose_getter` and
:func:`stamp_getter` build fast per-channel extractors.

Only the channels that are read get a decoder (:func:`make_decoder`), so an
unrelated schema that fails to parse never matters.
"""

from __future__ import annotations

import io
import json
import re
from collections.abc import Callable, Mapping, Sequence
from contextlib import redirect_stderr
from dataclasses import dataclass
from operator import attrgetter
from typing import Any

from mcap.records import Schema

Path_ = tuple[str, ...]
Decoder = Callable[[bytes], Any]
Getter = Callable[[Any], tuple[float, ...]]
StampGetter = Callable[[Any], int]

POSITION_FIELDS = ("position", "orientation")
TRANSFORM_FIELDS = ("translation", "rotation")

#: (message encoding, schema encoding) pairs with a decoder; JSON needs no schema.
DECODABLE = {("cdr", "ros2msg"), ("ros1", "ros1msg")}


class DecoderUnavailable(Exception):
    """No decoder exists for a channel's message and schema encoding."""


class SchemaUnusable(Exception):
    """A channel's schema cannot be turned into a decoder."""


@dataclass(frozen=True)
class Shape:
    """Where a message keeps its wrench, pose and stamp.

    Attributes:
        wrench: path to an object with ``force{x,y,z}`` and ``torque{x,y,z}``
            (``()`` when the message is itself a wrench), or None.
        pose: path to an object with a position and an orientation, or None.
        pose_fields: the names of those two: ``("position", "orientation")``
            for a Pose, ``("translation", "rotation")`` for a Transform.
        stamp: path to a ``{sec, nanosec}`` time (``("header", "stamp")``,
            Foxglove's ``("timestamp",)``), or None when there is no header.
    """

    wrench: Path_ | None = None
    pose: Path_ | None = None
    pose_fields: tuple[str, str] = POSITION_FIELDS
    stamp: Path_ | None = None


NO_SHAPE = Shape()


def can_decode(message_encoding: str, schema_encoding: str) -> bool:
    """Whether :func:`make_decoder` has a decoder for this encoding pair."""
    return message_encoding == "json" or (message_encoding, schema_encoding) in DECODABLE


# --------------------------------------------------------------------------- ROS definitions

_SEPARATOR = re.compile(r"^={3,}\s*$", re.MULTILINE)
_PRIMITIVES = frozenset([
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64", "string", "wstring", "time", "duration"])
_V3 = "geometry_msgs/Vector3"
_QUAT = "geometry_msgs/Quaternion"
_HEADER = "std_msgs/Header"
# Standard definitions, used when a schema's text lacks them (or cannot be parsed).
_KNOWN: dict[str, list[tuple[str, str]]] = {
    "geometry_msgs/Wrench": [(_V3, "force"), (_V3, "torque")],
    "geometry_msgs/WrenchStamped": [(_HEADER, "header"), ("geometry_msgs/Wrench", "wrench")],
    "geometry_msgs/Pose": [("geometry_msgs/Point", "position"), (_QUAT, "orientation")],
    "geometry_msgs/PoseStamped": [(_HEADER, "header"), ("geometry_msgs/Pose", "pose")],
    "geometry_msgs/PoseWithCovariance": [("geometry_msgs/Pose", "pose")],
    "geometry_msgs/PoseWithCovarianceStamped": [
        (_HEADER, "header"), ("geometry_msgs/PoseWithCovariance", "pose")],
    "geometry_msgs/Transform": [(_V3, "translation"), (_QUAT, "rotation")],
    "geometry_msgs/TransformStamped": [
        (_HEADER, "header"), ("string", "child_frame_id"),
        ("geometry_msgs/Transform", "transform")],
    "nav_msgs/Odometry": [
        (_HEADER, "header"), ("string", "child_frame_id"),
        ("geometry_msgs/PoseWithCovariance", "pose")],
}


def normalise_type(name: str) -> str:
    """``geometry_msgs/msg/Pose`` (ROS 2) and ``geometry_msgs/Pose`` (ROS 1) -> the latter."""
    parts = name.strip().split("/")
    return parts[0] if len(parts) == 1 else f"{parts[0]}/{parts[-1]}"


def _resolve_type(token: str, package: str) -> str:
    base, bracket, rest = token.partition("[")
    base = re.sub(r"<=\d+$", "", base)
    if base in _PRIMITIVES:
        resolved = base
    elif "/" in base:
        resolved = normalise_type(base)
    elif base == "Header":
        resolved = _HEADER
    else:
        resolved = f"{package}/{base}"
    return resolved + (bracket + rest if bracket else "")


def parse_definitions(schema_name: str, text: str) -> dict[str, list[tuple[str, str]]]:
    """Field lists ``[(type, name), ...]`` of each message in a concatenated definition.

    The first block is the main message (named ``schema_name``); each further
    block starts with ``MSG: pkg/Type``. Types come back normalised
    (``pkg/Type``, arrays keep their ``[...]`` suffix); constants are skipped.
    """
    definitions: dict[str, list[tuple[str, str]]] = {}
    for index, block in enumerate(_SEPARATOR.split(text)):
        name = normalise_type(schema_name) if index == 0 else ""
        fields: list[tuple[str, str]] = []
        for raw in block.splitlines():
            line = raw.split("#", 1)[0].strip()
            if line.startswith("MSG:"):
                name = normalise_type(line[4:])
                continue
            parts = line.split()
            if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2][0] == "="):
                continue
            fields.append((parts[0], parts[1]))
        if name:
            package = name.split("/")[0]
            definitions[name] = [(_resolve_type(t, package), f) for t, f in fields]
    return definitions


def _ros_shape(schema_name: str, definitions: Mapping[str, list[tuple[str, str]]]) -> Shape:
    defs = {**_KNOWN, **definitions}

    def names(type_name: str) -> dict[str, str]:
        return {field: type_ for type_, field in defs.get(type_name, [])}

    def is_wrench(type_name: str) -> bool:
        fields = names(type_name)
        return fields.get("force") == _V3 and fields.get("torque") == _V3

    def pose_at(type_name: str, depth: int = 0) -> tuple[Path_, tuple[str, str]] | None:
        fields = names(type_name)
        if "position" in fields and fields.get("orientation") == _QUAT:
            return (), POSITION_FIELDS
        if fields.get("translation") == _V3 and fields.get("rotation") == _QUAT:
            return (), TRANSFORM_FIELDS
        if depth == 0 and "pose" in fields:  # PoseWithCovariance -> .pose
            inner = pose_at(fields["pose"], depth + 1)
            if inner is not None:
                return ("pose", *inner[0]), inner[1]
        return None

    main = normalise_type(schema_name)
    top = [(t, f) for t, f in defs.get(main, []) if not t.endswith("]")]
    top.sort(key=lambda tf: tf[1] not in ("wrench", "pose", "header"))  # preferred names first

    wrench: Path_ | None = () if is_wrench(main) else None
    if wrench is None:
        wrench = next(((f,) for t, f in top if is_wrench(t)), None)
    pose = pose_at(main)
    if pose is None:
        for type_, field in top:
            found = pose_at(type_)
            if found is not None:
                pose = ((field, *found[0]), found[1])
                break
    stamp = next(((f, "stamp") for t, f in top if t == _HEADER), None)
    return Shape(
        wrench=wrench,
        pose=None if pose is None else pose[0],
        pose_fields=POSITION_FIELDS if pose is None else pose[1],
        stamp=stamp,
    )


# --------------------------------------------------------------------------- JSON

Children = Callable[[Any], "Mapping[str, Any] | None"]


def _json_shape(root: Any, children: Children) -> Shape:
    def has(node: Any, keys: str | tuple[str, ...]) -> bool:
        kids = children(node)
        return kids is not None and all(k in kids for k in keys)

    def child(node: Any, *path: str) -> Any:
        for key in path:
            kids = children(node)
            if kids is None or key not in kids:
                return None
            node = kids[key]
        return node

    def wrench_at(node: Any) -> bool:
        return node is not None and has(child(node, "force"), "xyz") and has(
            child(node, "torque"), "xyz")

    def pose_at(node: Any) -> tuple[str, str] | None:
        for first, second in (POSITION_FIELDS, TRANSFORM_FIELDS):
            if node is not None and has(child(node, first), "xyz") and has(
                    child(node, second), "xyzw"):
                return first, second
        return None

    wrench = next((p for p in ((), ("wrench",)) if wrench_at(child(root, *p))), None)
    pose: tuple[Path_, tuple[str, str]] | None = None
    for path in ((), ("pose",), ("pose", "pose"), ("transform",)):
        fields = pose_at(child(root, *path))
        if fields is not None:
            pose = (path, fields)
            break
    stamp: Path_ | None = None
    if child(root, "header", "stamp") is not None:
        stamp = ("header", "stamp")
    elif has(child(root, "timestamp"), ("sec",)):
        stamp = ("timestamp",)
    return Shape(
        wrench=wrench,
        pose=None if pose is None else pose[0],
        pose_fields=POSITION_FIELDS if pose is None else pose[1],
        stamp=stamp,
    )


def _schema_children(root: Mapping[str, Any]) -> Children:
    def resolve(node: Any) -> Any:
        for _ in range(16):  # local "$ref": "#/definitions/X" chains
            ref = node.get("$ref") if isinstance(node, Mapping) else None
            if not isinstance(ref, str) or not ref.startswith("#/"):
                return node
            target: Any = root
            for key in ref[2:].split("/"):
                target = target.get(key) if isinstance(target, Mapping) else None
            node = target
        return node

    def children(node: Any) -> Mapping[str, Any] | None:
        node = resolve(node)
        props = node.get("properties") if isinstance(node, Mapping) else None
        return props if isinstance(props, Mapping) else None

    return children


def _message_children(node: Any) -> Mapping[str, Any] | None:
    return node if isinstance(node, Mapping) else None


def shape_from_json_message(message: Any) -> Shape:
    """Shape of one decoded (``json.loads``) message of a schemaless JSON channel."""
    return _json_shape(message, _message_children)


def recognised(shape: Shape) -> bool:
    """Whether ``shape`` carries a wrench or a pose."""
    return shape.wrench is not None or shape.pose is not None


def shape_from_json_messages(messages: Sequence[bytes]) -> Shape:
    """Shape of a JSON channel whose schema says nothing, from its first messages.

    The first message that decodes to a recognised shape decides (a first
    message that is empty or a status line does not hide the stream); none:
    :data:`NO_SHAPE`. Messages that are not JSON are skipped here; reading the
    channel reports them.
    """
    for data in messages:
        try:
            shape = shape_from_json_message(json.loads(data))
        except (ValueError, RecursionError):
            continue
        if recognised(shape):
            return shape
    return NO_SHAPE


# --------------------------------------------------------------------------- classification


def shape_from_schema(message_encoding: str, schema: Schema | None) -> Shape | None:
    """The shape of a channel's messages, read from its schema only.

    Returns None when only the messages can tell (JSON whose schema says
    nothing: none, not a jsonschema, unparsable, or listing no properties at
    its root, as ``{"type": "object"}``); :data:`NO_SHAPE` when the channel
    carries nothing recognised.
    """
    if message_encoding == "json":
        if schema is None or schema.encoding != "jsonschema":
            return None
        try:
            root = json.loads(schema.data)
        except (ValueError, UnicodeDecodeError, RecursionError):
            return None
        if not isinstance(root, Mapping):
            return None
        children = _schema_children(root)
        if not children(root):  # {"type": "object"}: a schema in name only
            return None
        return _json_shape(root, children)
    if schema is None:
        return NO_SHAPE
    definitions: dict[str, list[tuple[str, str]]] = {}
    if schema.encoding in ("ros2msg", "ros1msg"):
        try:
            definitions = parse_definitions(schema.name, schema.data.decode())
        except UnicodeDecodeError:
            definitions = {}
    # Other schema encodings (ros2idl, protobuf...) are recognised by type name only.
    return _ros_shape(schema.name, definitions)


# --------------------------------------------------------------------------- decoding


def make_decoder(message_encoding: str, schema: Schema | None) -> Decoder:
    """A decoder for one channel, built by the real decoder of its encoding.

    Raises:
        DecoderUnavailable: no decoder for this message/schema encoding.
        SchemaUnusable: the decoder rejects the schema.
    """
    if message_encoding == "json":
        return json.loads
    schema_encoding = "" if schema is None else schema.encoding
    if (message_encoding, schema_encoding) not in DECODABLE:
        raise DecoderUnavailable(
            f"no decoder for message encoding {message_encoding!r} with schema encoding "
            f"{schema_encoding or 'none'!r}")
    assert schema is not None
    if message_encoding == "cdr":
        from mcap_ros2.decoder import DecoderFactory as Ros2Factory
        factory: Any = Ros2Factory()
    else:
        from mcap_ros1.decoder import DecoderFactory as Ros1Factory
        factory = Ros1Factory()
    chatter = io.StringIO()  # the vendored ROS parsers print their complaints
    try:
        with redirect_stderr(chatter):
            decoder = factory.decoder_for(message_encoding, schema)
    except Exception as exc:  # noqa: BLE001 - any failure of a third-party schema parser
        raise SchemaUnusable(f"{type(exc).__name__}: {exc}".strip()) from exc
    if decoder is None:
        raise DecoderUnavailable(f"the {message_encoding} decoder declined schema {schema.name}")
    return decoder


def _dotted(path: Path_, *rest: str) -> str:
    return ".".join((*path, *rest))


def _walk(node: Any, path: Path_) -> Any:
    for key in path:
        node = node[key]
    return node


def wrench_getter(shape: Shape, message_encoding: str) -> Getter:
    """Returns ``f(message) -> (Fx, Fy, Fz, Tx, Ty, Tz)`` for a decoded message."""
    assert shape.wrench is not None
    path = shape.wrench
    if message_encoding != "json":
        return attrgetter(*(_dotted(path, v, a) for v in ("force", "torque") for a in "xyz"))

    def from_json(message: Any) -> tuple[float, ...]:
        w = _walk(message, path)
        f, t = w["force"], w["torque"]
        return (float(f["x"]), float(f["y"]), float(f["z"]),
                float(t["x"]), float(t["y"]), float(t["z"]))

    return from_json


def pose_getter(shape: Shape, message_encoding: str) -> Getter:
    """Returns ``f(message) -> (x, y, z, qx, qy, qz, qw)`` for a decoded message."""
    assert shape.pose is not None
    path, (where, rotation) = shape.pose, shape.pose_fields
    if message_encoding != "json":
        return attrgetter(*[_dotted(path, where, a) for a in "xyz"],
                          *[_dotted(path, rotation, a) for a in "xyzw"])

    def from_json(message: Any) -> tuple[float, ...]:
        p = _walk(message, path)
        x, q = p[where], p[rotation]
        return (float(x["x"]), float(x["y"]), float(x["z"]),
                float(q["x"]), float(q["y"]), float(q["z"]), float(q["w"]))

    return from_json


def stamp_getter(shape: Shape, message_encoding: str) -> StampGetter | None:
    """Returns ``f(message) -> stamp in ns`` or None when the shape has no stamp.

    ROS 2 stamps are ``sec``/``nanosec``, ROS 1 ``secs``/``nsecs``; JSON ones
    ``sec`` with ``nanosec`` or ``nsec`` (Foxglove).
    """
    if shape.stamp is None:
        return None
    path = shape.stamp
    if message_encoding in ("cdr", "ros1"):
        names = ("sec", "nanosec") if message_encoding == "cdr" else ("secs", "nsecs")
        get = attrgetter(*(_dotted(path, n) for n in names))

        def from_ros(message: Any) -> int:
            sec, nsec = get(message)
            return int(sec) * 1_000_000_000 + int(nsec)

        return from_ros

    def from_json(message: Any) -> int:
        stamp = _walk(message, path)
        sec = stamp["sec"] if "sec" in stamp else stamp["secs"]
        nsec = next((stamp[k] for k in ("nanosec", "nsec", "nsecs") if k in stamp), 0)
        return int(sec) * 1_000_000_000 + int(nsec)

    return from_json
