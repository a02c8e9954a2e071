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

:func:`read_many` reads the same fields of all of one channel's messages in a chunk
at once with numpy (docs/performance.md, figure 5); it declines, and the messages are
read one by one, unless every message is one the one-by-one reader would read itself
and all carry the same frame id.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np
from mcap.records import Schema

from mapcli.logs.chunks import gather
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


def read_many(data: bytes, starts: np.ndarray, ends: np.ndarray, count: int
              ) -> tuple[np.ndarray, np.ndarray] | None:
    """What :func:`fixed_layout_reader` gives for each of k messages, read at once.

    Args:
        data: the bytes holding the messages (a chunk's records).
        starts, ends: int64 ndarrays of shape (k,): message i is ``data[starts[i]:ends[i]]``.
        count: floats after the header (6 or 7).

    Returns:
        ``(values, stamps)``: float64 (k, count) and int64 (k,) ns, bit for bit what the
        one-by-one reader returns; or None when some message would go to the real
        decoder (short, big-endian, not enough bytes for its floats, a frame id that is
        not UTF-8) or the frame ids differ: then read them one by one.
    """
    k = len(starts)
    if k == 0:
        return np.zeros((0, count)), np.zeros(0, dtype=np.int64)
    lengths = ends - starts
    if int(lengths.min()) < 16:
        return None
    buf = np.frombuffer(data, dtype=np.uint8)
    if not np.all(buf[starts + 1] & 1):                     # big-endian CDR somewhere
        return None
    head = gather(buf, starts + 4, 12)                                        # (k, 12)
    sec = head.view("<i4")[:, 0].astype(np.int64)
    nanosec = head.view("<u4")[:, 1].astype(np.int64)
    frame_length = head.view("<u4")[:, 2]
    length = int(frame_length[0])
    if not np.all(frame_length == length):
        return None
    start = (12 + length + 7) & ~7
    if int(lengths.min()) < 4 + start + 8 * count:
        return None
    if length > 1:
        frames = gather(buf, starts + 16, length - 1)                         # (k, L - 1)
        if not np.all(frames == frames[0]):
            return None
        try:
            frames[0].tobytes().decode("utf-8")
        except UnicodeDecodeError:
            return None
    raw = gather(buf, starts + 4 + start, 8 * count)
    values = raw.view("<f8").astype(np.float64)                               # (k, count)
    return values, sec * 1_000_000_000 + nanosec
