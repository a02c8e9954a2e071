"""The fixed-layout CDR reader for the two ROS 2 messages a station log is made of.

``geometry_msgs/msg/WrenchStamped`` and ``geometry_msgs/msg/PoseStamped`` in
little-endian CDR (XCDR1, encapsulation ``00 01``) are laid out as::

    0   encapsulation (4 bytes)                 offsets below are from byte 4
    0   int32 header.stamp.sec
    4   uint32 header.stamp.nanosec
    8   uint32 L, then L bytes of header.frame_id (NUL-terminated UTF-8)
    p   6 float64 (force x y z, torque x y z) or 7 float64 (position x y z,
        orientation x y z w), with p = 12 + L rounded up to a multiple of 8

so one ``struct.unpack_from`` at a computed offset yields exactly the floats
and stamp the real decoder (``mcap_ros2``, which reads the same bytes with the
same ``struct`` formats) gives, without building message objects. It applies
only to schemas whose text parses to exactly the standard definitions; a
message it cannot read this way (big-endian, too short, a frame id that is not
UTF-8) goes to the real decoder, so errors stay the real decoder's errors.
:mod:`mapcli.logs.decoding` lists it first among the decoders.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from functools import lru_cache
from typing import Any

from mcap.records import Schema

from mapcli.logs.definitions import normalise_type, parse_definitions, standard_definitions

_FLOATS = {"geometry_msgs/WrenchStamped": 6, "geometry_msgs/PoseStamped": 7}
_STANDARD = {name: standard_definitions(name) for name in _FLOATS}

ENABLED = True
"""False turns the fast path off (the benchmarks compare both paths)."""

Values = tuple[Any, ...]  # (v_0, ..., v_{k-1}, stamp_ns)


def standard_layout(schema: Schema | None, message_encoding: str) -> int | None:
    """How many float64 follow the header (6 or 7), or None if the fast path does not apply."""
    if message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
        return None
    return _layout(schema.name, bytes(schema.data))


@lru_cache(maxsize=64)
def _layout(schema_name: str, text: bytes) -> int | None:
    name = normalise_type(schema_name)
    if name not in _STANDARD:
        return None
    try:
        definitions = parse_definitions(schema_name, text.decode())
    except UnicodeDecodeError:
        return None
    return _FLOATS[name] if definitions == _STANDARD[name] else None


def fixed_layout_reader(count: int, slow: Callable[[bytes], Values]
                        ) -> Callable[[bytes], Values]:
    """``f(data) -> (v_0, ..., v_{count-1}, stamp_ns)`` for one standard-layout message.

    ``slow`` gives the same tuple through the real decoder; ``f`` calls it for
    any message it cannot read itself.
    """
    values_at = struct.Struct(f"<{count}d").unpack_from
    header_at = struct.Struct("<iII").unpack_from  # sec, nanosec, len(frame_id)
    size = 8 * count
    known: list[bytes] = [b""]  # the last frame id found to be valid UTF-8

    def fast(data: bytes) -> Values:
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

    return fast
