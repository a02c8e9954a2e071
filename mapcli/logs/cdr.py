"""A fast path for the two fixed-layout ROS 2 messages a station log is made of.

``geometry_msgs/msg/WrenchStamped`` and ``geometry_msgs/msg/PoseStamped`` in
little-endian CDR (XCDR1, encapsulation ``00 01``) are laid out as::

    0   encapsulation (4 bytes)                 offsets below are from byte 4
    0   int32 header.stamp.sec
    4   uint32 header.stamp.nanosec
    8   uint32 L, then L bytes of header.frame_id (NUL-terminated UTF-8)
    p   6 float64 (force x y z, torque x y z) or 7 float64 (position x y z,
        orientation x y z w), with p = 12 + L rounded up to a multiple of 8

so one ``struct.unpack_from`` at a computed offset yields exactly the floats
and stamp that the real decoder (``mcap_ros2``, which reads the same bytes
with the same ``struct`` formats) hands to the getters of
:mod:`mapcli.messages`, about 40 times faster. :func:`accelerate` swaps it in
only for channels whose schema text parses to exactly these standard
definitions; a message it cannot read this way (big-endian, too short, a
frame id that is not UTF-8) goes through the real decoder, so errors stay
the real decoder's errors. ``benchmarks/bench_ingest.py --check`` compares
the arrays of both paths on every sample log.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from functools import lru_cache
from operator import itemgetter
from typing import Any

from mcap.records import Schema

from mapcli.logs.shapes import parse_definitions

_TIME = [("int32", "sec"), ("uint32", "nanosec")]
_HEADER = [("builtin_interfaces/Time", "stamp"), ("string", "frame_id")]
_XYZ = [("float64", "x"), ("float64", "y"), ("float64", "z")]
_STANDARD: dict[str, dict[str, list[tuple[str, str]]]] = {
    "geometry_msgs/WrenchStamped": {
        "geometry_msgs/WrenchStamped": [("std_msgs/Header", "header"),
                                        ("geometry_msgs/Wrench", "wrench")],
        "geometry_msgs/Wrench": [("geometry_msgs/Vector3", "force"),
                                 ("geometry_msgs/Vector3", "torque")],
        "geometry_msgs/Vector3": _XYZ,
        "std_msgs/Header": _HEADER,
        "builtin_interfaces/Time": _TIME,
    },
    "geometry_msgs/PoseStamped": {
        "geometry_msgs/PoseStamped": [("std_msgs/Header", "header"),
                                      ("geometry_msgs/Pose", "pose")],
        "geometry_msgs/Pose": [("geometry_msgs/Point", "position"),
                               ("geometry_msgs/Quaternion", "orientation")],
        "geometry_msgs/Point": _XYZ,
        "geometry_msgs/Quaternion": [*_XYZ, ("float64", "w")],
        "std_msgs/Header": _HEADER,
        "builtin_interfaces/Time": _TIME,
    },
}
_FLOATS = {"geometry_msgs/WrenchStamped": 6, "geometry_msgs/PoseStamped": 7}

ENABLED = True
"""False makes :func:`accelerate` a no-op (the benchmarks compare both paths)."""

Feed = tuple[Any, Callable[[Any], Any], "Callable[[Any], int] | None"]


def standard_layout(schema: Schema | None, message_encoding: str) -> int | None:
    """How many float64 follow the header (6 or 7), or None if the fast path does not apply."""
    if message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
        return None
    return _layout(schema.name, bytes(schema.data))


@lru_cache(maxsize=64)
def _layout(schema_name: str, text: bytes) -> int | None:
    parts = schema_name.strip().split("/")
    name = f"{parts[0]}/{parts[-1]}" if len(parts) > 1 else parts[0]
    if name not in _STANDARD:
        return None
    try:
        definitions = parse_definitions(schema_name, text.decode())
    except UnicodeDecodeError:
        return None
    return _FLOATS[name] if definitions == _STANDARD[name] else None


def accelerate(schema: Schema | None, message_encoding: str, decode: Callable[[bytes], Any],
               feeds: Sequence[Feed]) -> tuple[Callable[[bytes], Any], list[Feed]]:
    """A faster ``(decode, feeds)`` pair for a channel, or the given one unchanged.

    Args:
        schema: the channel's schema.
        message_encoding: the channel's message encoding.
        decode: the real decoder of the channel (:func:`mapcli.messages.make_decoder`).
        feeds: ``(sink, getter, stamp_getter)`` per role the channel feeds; the
            getters read a message ``decode`` returned.

    Returns:
        ``(decode, feeds)``: with the fast path, ``decode`` returns the tuple
        ``(v_0, ..., v_{k-1}, stamp_ns)`` and the getters pick from it.
    """
    count = standard_layout(schema, message_encoding) if ENABLED else None
    if count is None or not feeds or any(stamp is None for _, _, stamp in feeds):
        return decode, list(feeds)
    _, slow_get, slow_stamp = feeds[0]
    assert slow_stamp is not None
    values_at = struct.Struct(f"<{count}d").unpack_from
    header_at = struct.Struct("<iII").unpack_from  # sec, nanosec, len(frame_id)
    size = 8 * count
    known: list[bytes] = [b""]  # the last frame id found to be valid UTF-8

    def slow(data: bytes) -> tuple[Any, ...]:
        message = decode(data)
        return (*slow_get(message), slow_stamp(message))

    def fast(data: bytes) -> tuple[Any, ...]:
        if len(data) < 16 or data[1] & 1 != 1:  # short, or big-endian CDR
            return slow(data)
        sec, nanosec, length = header_at(data, 4)
        start = (12 + length + 7) & ~7
        if 4 + start + size > len(data):
            return slow(data)
        if length > 1:
            frame = data[16:15 + length]
            if frame != known[0]:
                try:
                    frame.decode("utf-8")
                except UnicodeDecodeError:
                    return slow(data)
                known[0] = frame
        return (*values_at(data, 4 + start), sec * 1_000_000_000 + nanosec)

    pick_values, pick_stamp = itemgetter(slice(0, count)), itemgetter(count)
    return fast, [(sink, pick_values, pick_stamp) for sink, _, _ in feeds]
