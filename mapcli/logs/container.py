"""Reading logs: the wrench, pose and goal streams of one MCAP file.

:func:`read_log` opens an ``.mcap`` file (or a rosbag2 directory holding one),
picks the wrench, pose and goal topics (:func:`select_topics`), decodes only
those with the real decoder of their encoding (ROS 2 ``cdr``, ROS 1 ``ros1``,
``json``), and returns time-sorted, de-duplicated float arrays.
:func:`inspect_log` reports what is in a log and what :func:`read_log` would pick
(for ``mapcli info``).

A log is read through its summary section when it has one; otherwise, or when
the summary or an indexed read fails, it is scanned front to back. A scan that
stops early (truncated or corrupt file) makes a damaged log: by default a
:class:`~mapcli.errors.TruncatedLogError`, with ``recover=True`` the readable
part.

Time base: header stamps when both the wrench and the pose stream have them
(and none is zero), else the log time for both; the choice is recorded in each
:class:`Stream`.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import struct
import zlib
from array import array
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Any, TypeVar, cast

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader, breakup_chunk

from mapcli.errors import LogError, StreamError, TruncatedLogError, UsageError
from mapcli.logs.cdr import accelerate
from mapcli.logs.shapes import (
    DecoderUnavailable,
    Getter,
    SchemaUnusable,
    Shape,
    StampGetter,
    can_decode,
    make_decoder,
    pose_getter,
    recognised,
    shape_from_json_messages,
    shape_from_schema,
    stamp_getter,
    wrench_getter,
)

MCAP_MAGIC = b"\x89MCAP0\r\n"
GOAL_WORDS = ("goal", "target")
TIME_BASES = ("header", "log")
MIN_RECOVERED = 2  # messages per stream a recovered log must keep
SNIFF_MESSAGES = 5  # messages decoded to classify a JSON channel whose schema says nothing
QUATERNION_EPS = 1e-9
MAX_ABS_VALUE = 1e9  # |N|, |N·m|, |m| or quaternion component: beyond it a value is corrupt
# A chunk claiming more than this many uncompressed bytes is corrupt: writers cut chunks
# at about 1 MiB, and a damaged size field must not make the decompressor ask for terabytes.
MAX_CHUNK_BYTES = 1 << 30
_INT64_MAX = (1 << 63) - 1
_LISTED = 12  # channels named in one error message

T = TypeVar("T")


# --------------------------------------------------------------------------- records


@dataclass(frozen=True)
class Stream:
    """One time-sorted stream of a log.

    Attributes:
        t_ns: ndarray of shape (n,), int64 ns, ascending; exact duplicates
            (same time and same values) dropped.
        values: ndarray of shape (n, 6) ``Fx Fy Fz Tx Ty Tz`` for a wrench
            stream, (n, 7) ``x y z qx qy qz qw`` for a pose stream.
        time_base: ``"header"`` (header stamps) or ``"log"`` (log time).
        raw_count: messages read, before dropping duplicates (and with ``recover``
            non-finite messages).
    """

    topic: str
    schema_name: str
    message_encoding: str
    t_ns: np.ndarray
    values: np.ndarray
    time_base: str
    raw_count: int


@dataclass(frozen=True)
class LogStreams:
    """What :func:`read_log` returns: the streams of one log and where they came from.

    ``goal`` is an ndarray of shape (7,) ``x y z qx qy qz qw``, or None when
    the log has no goal (``goal_source`` ``"none"``).
    """

    path: Path
    sha256: str
    wrench: Stream
    pose: Stream
    goal: np.ndarray | None
    goal_source: str
    goal_topic: str | None
    warnings: tuple[str, ...]
    recovered: bool


@dataclass(frozen=True)
class ChannelSummary:
    """One topic of a log (all its channels), as :func:`select_topics` sees it."""

    topic: str
    schema_name: str
    message_encoding: str
    schema_encoding: str
    count: int
    rate_hz: float | None  # count over the log's duration, as ``mcap info`` reports it
    has_wrench: bool
    has_pose: bool
    has_stamp: bool
    decodable: bool
    by_content: bool = False  # a JSON channel classified by its first messages, not its schema

    @property
    def goal_named(self) -> bool:
        return any(word in self.topic.lower() for word in GOAL_WORDS)

    @property
    def kind(self) -> str:
        """``wrench``, ``pose``, ``goal``, ``wrench+pose`` (e.g. EndpointState) or ``other``."""
        kinds = (["wrench"] if self.has_wrench else []) + (
            [("goal" if self.goal_named else "pose")] if self.has_pose else [])
        return "+".join(kinds) or "other"

    @property
    def silent_schema(self) -> str:
        """Why a ``by_content`` channel was classified by its messages."""
        if self.schema_encoding == "jsonschema":
            return "its jsonschema lists no fields"
        return "it has no schema" if not self.schema_encoding else (
            f"its {self.schema_encoding} schema is not a jsonschema")

    @property
    def label(self) -> str:
        type_ = self.schema_name or f"{self.message_encoding} (no schema)"
        return f"{self.topic} {type_} {self.count}"


@dataclass(frozen=True)
class Pick:
    """The topic chosen for one role, or why there is none.

    ``reason`` is one line: why this topic (``"only wrench-shaped channel"``,
    ``"--wrench-topic"``), or the error text when the choice failed.
    """

    role: str
    topic: str | None
    reason: str
    error: StreamError | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Selection:
    wrench: Pick
    pose: Pick
    goal: Pick

    def raise_first_error(self) -> None:
        for pick in (self.wrench, self.pose, self.goal):
            if pick.error is not None:
                raise pick.error


@dataclass(frozen=True)
class LogSummary:
    """What :func:`inspect_log` reports about one log (like ``ros2 bag info``).

    ``damage`` describes where a damaged log stops (``readable`` messages
    could be read before it), None for a sound log. ``goal_source`` is where
    :func:`read_log` would take the goal: ``"topic"``, ``"metadata"`` or
    ``"none"`` (the final pose is used downstream).
    """

    path: Path
    size: int
    sha256: str
    profile: str
    library: str
    start_ns: int | None
    end_ns: int | None
    duration_s: float
    message_count: int
    channels: tuple[ChannelSummary, ...]
    wrench: Pick
    pose: Pick
    goal: Pick
    goal_source: str
    time_base: str | None
    time_base_reason: str
    damage: str | None
    readable: int
    warnings: tuple[str, ...]


# --------------------------------------------------------------------------- paths


def resolve_log_path(path: str | os.PathLike[str]) -> Path:
    """The ``.mcap`` file to read: ``path`` itself, or the one ``.mcap`` in a rosbag2 directory.

    Raises:
        LogError: ``path`` is missing, or a directory without exactly one ``.mcap``.
    """
    given = Path(path)
    if given.is_file():
        return given
    if not given.exists():
        raise LogError("no such file or directory", path=given,
                       hint="pass an .mcap file or a rosbag2 directory")
    if not given.is_dir():
        raise LogError("not a regular file or directory", path=given,
                       hint="pass an .mcap file or a rosbag2 directory")
    entries = sorted(entry.name for entry in given.iterdir())
    mcaps = [name for name in entries if name.endswith(".mcap") and (given / name).is_file()]
    if len(mcaps) == 1:
        return given / mcaps[0]
    if mcaps:
        raise LogError(f"directory holds {len(mcaps)} .mcap files ({_names(mcaps)}); "
                       "a split bag is read one file at a time", path=given,
                       hint="pass one of the .mcap files")
    hint = "pass an .mcap file or a rosbag2 directory recorded with MCAP storage"
    if any(name.endswith(".db3") for name in entries):
        hint = ("sqlite3 storage is not supported; convert it with "
                "`ros2 bag convert` to MCAP storage")
    raise LogError(f"directory holds no .mcap file (found: {_names(entries) or 'nothing'})",
                   path=given, hint=hint)


def _names(names: Sequence[str]) -> str:
    shown = ", ".join(names[:_LISTED])
    return shown + (f" and {len(names) - _LISTED} more" if len(names) > _LISTED else "")


# --------------------------------------------------------------------------- the catalogue


class _Damage(Exception):
    """The mcap reader failed on the file's bytes (any exception it raised)."""


def _guarded(records: Iterator[T]) -> Iterator[T]:
    """Yields from an mcap iterator, turning whatever it raises into :class:`_Damage`.

    mcap raises much more than McapError on damaged bytes (struct.error,
    zstandard/lz4 errors, UnicodeDecodeError, CRCValidationError, KeyError...).
    """
    while True:
        try:
            item = next(records)
        except StopIteration:
            return
        except Exception as exc:  # noqa: BLE001 - see docstring
            raise _Damage(exc) from exc
        yield item


@dataclass
class _Catalogue:
    """Schemas, channels and counts of a log, from its summary or a scan."""

    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    message_count: int = 0
    metadata: list[Metadata] = field(default_factory=list)
    # the first SNIFF_MESSAGES messages of JSON channels whose schema says nothing
    samples: dict[int, list[bytes]] = field(default_factory=dict)
    indexed: bool = False  # messages can be read by topic through the summary
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    damage: str | None = None
    notes: list[str] = field(default_factory=list)

    def schema(self, channel: Channel) -> Schema | None:
        return self.schemas.get(channel.schema_id) if channel.schema_id else None


def _shown_bytes(head: bytes) -> str:
    """The first bytes of a file as an operator recognizes them: text as text, else hex."""
    text = head.decode("ascii", "replace")
    if text.isprintable():
        return f'"{text}"'
    return "bytes " + head.hex(" ")


def _open_checked(path: Path) -> tuple[IO[bytes], int, str]:
    """Opens an MCAP file; returns it with its size and sha256. Not MCAP -> LogError."""
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed by the caller
    except OSError as exc:
        raise LogError(f"cannot open: {exc.strerror}", path=path,
                       hint="check the path and its permissions") from exc
    try:
        size = os.fstat(f.fileno()).st_size
        head = f.read(16)
        if size == 0:
            raise LogError("empty file (0 bytes)", path=path,
                           hint="the recording never started or was not copied; record it again")
        if head[:8] != MCAP_MAGIC[: len(head[:8])]:
            hint = "pass an .mcap file or a rosbag2 directory with MCAP storage"
            if head.startswith(b"#ROSBAG"):
                hint = "this is a ROS 1 bag; convert it with `mcap convert in.bag out.mcap`"
            elif head.startswith(b"SQLite format 3"):
                hint = "this is a rosbag2 sqlite3 file; convert it with `ros2 bag convert`"
            raise LogError(f"not an MCAP file (starts with {_shown_bytes(head[:8])})", path=path,
                           hint=hint)
        f.seek(0)
        sha256 = hashlib.file_digest(f, "sha256").hexdigest()
        f.seek(0)
    except BaseException:
        f.close()
        raise
    return f, size, sha256


_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc


def _summary_crc_ok(f: IO[bytes], size: int) -> bool:
    """Checks the footer's summary CRC (which SeekingReader does not); True when absent."""
    end = size - len(MCAP_MAGIC) - 4  # the CRC covers the summary and the footer up to itself
    f.seek(size - len(MCAP_MAGIC) - _FOOTER_SIZE)
    footer = f.read(_FOOTER_SIZE)
    summary_start, _, expected = struct.unpack("<QQI", footer[9:])
    if expected == 0 or summary_start == 0:
        return True
    if not len(MCAP_MAGIC) <= summary_start <= end:
        return False
    f.seek(summary_start)
    crc, left = 0, end - summary_start
    while left > 0:
        block = f.read(min(left, 1 << 20))
        if not block:
            return False
        crc, left = zlib.crc32(block, crc), left - len(block)
    return crc == expected


def _from_summary(f: IO[bytes], size: int, notes: list[str]) -> _Catalogue | None:
    """The catalogue from the summary section; None when it is absent, partial or unreadable."""
    try:
        f.seek(0)
        reader = SeekingReader(f, validate_crcs=True, record_size_limit=size)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None or summary.statistics is None or not summary.chunk_indexes:
            return None
        if not _summary_crc_ok(f, size):
            notes.append("the summary section fails its CRC check; read by scanning")
            return None
        metadata = list(reader.iter_metadata())
    except Exception:  # noqa: BLE001 - any damage: scan instead
        notes.append("the summary section is missing or damaged; read by scanning")
        return None
    stats = summary.statistics
    cat = _Catalogue(
        profile=header.profile, library=header.library,
        schemas=dict(summary.schemas), channels=dict(summary.channels),
        counts={cid: stats.channel_message_counts.get(cid, 0) for cid in summary.channels},
        start_ns=stats.message_start_time if stats.message_count else None,
        end_ns=stats.message_end_time if stats.message_count else None,
        message_count=stats.message_count, metadata=metadata, indexed=True,
        chunk_indexes=list(summary.chunk_indexes))
    if any(ch.schema_id and ch.schema_id not in cat.schemas for ch in cat.channels.values()):
        return None
    wanted = {cid for cid, ch in cat.channels.items()
              if ch.message_encoding == "json" and cat.counts[cid]
              and shape_from_schema("json", cat.schema(ch)) is None}
    if wanted:
        try:
            left = set(wanted)
            for message in _guarded(_indexed_messages(f, size, cat, wanted)):
                cid = message.channel_id
                if cid in left and _sample(cat, cid, message.data):
                    left.discard(cid)
                    if not left:
                        break
        except _Damage:
            return None
    return cat


def _sample(cat: _Catalogue, cid: int, data: bytes) -> bool:
    """Keeps one more message of a JSON channel to classify; True when it has enough.

    Enough: :data:`SNIFF_MESSAGES` messages, all of the channel's, or one that
    shows a wrench or a pose (the usual case: one message decoded).
    """
    kept = cat.samples.setdefault(cid, [])
    kept.append(data)
    return (len(kept) >= min(SNIFF_MESSAGES, cat.counts.get(cid, SNIFF_MESSAGES))
            or recognised(shape_from_json_messages(kept[-1:])))


def _indexed_messages(f: IO[bytes], size: int, cat: _Catalogue,
                      wanted: set[int]) -> Iterator[Message]:
    """The messages of ``wanted`` channels, chunk by chunk in file order, through the index.

    Holds one chunk at a time. (mcap's ``SeekingReader.iter_messages`` in file
    order queues every message of every chunk before it yields the first, so
    its memory grows with the log.) Raises on any damage; wrap in :func:`_guarded`.
    """
    for index in sorted(cat.chunk_indexes, key=lambda c: c.chunk_start_offset):
        ids = index.message_index_offsets
        if ids and wanted.isdisjoint(ids):
            continue  # the chunk's message indexes name none of our channels
        start, length = index.chunk_start_offset, index.chunk_length
        if not (len(MCAP_MAGIC) <= start and length > 9 and start + length <= size):
            raise ValueError(f"chunk index points outside the file ({start}+{length})")
        f.seek(start)
        raw = f.read(length)
        if raw[0] != Opcode.CHUNK or struct.unpack_from("<Q", raw, 1)[0] != length - 9:
            raise ValueError(f"chunk index points at no chunk (byte {start})")
        chunk = Chunk.read(ReadDataStream(io.BytesIO(memoryview(raw)[9:])))
        for record in breakup_chunk(_plausible(chunk), validate_crc=True):
            if isinstance(record, Message) and record.channel_id in wanted:
                yield record


def _plausible(chunk: Chunk) -> Chunk:
    """``chunk``, if its uncompressed size could be real; raises ValueError if not."""
    claimed = chunk.uncompressed_size
    if claimed > MAX_CHUNK_BYTES:
        raise ValueError(f"a chunk claims {claimed} uncompressed bytes (more than "
                         f"{MAX_CHUNK_BYTES}): its size field is corrupt")
    return chunk


class MessageIndexMismatch(Exception):
    """A message index record that does not list the messages of the chunk before it."""


def _unique_chunks(records: Iterator[Any], repeats: list[int]) -> Iterator[Any]:
    """``records`` with each chunk followed by its own records.

    A chunk that repeats an earlier one byte for byte (a copy spliced into the
    file: no writer does that) is yielded but not broken up, and counted in
    ``repeats``, so its messages are neither read twice nor counted against the
    statistics (where they could hide a lost chunk). A message index record must
    list the log times of its channel's messages in the chunk before it (as
    every writer writes it): one that does not means a chunk is missing or
    damaged, which raises :class:`MessageIndexMismatch`.
    """
    seen: set[tuple[int, ...]] = set()
    times: dict[int, list[int]] = {}  # channel -> log times of its messages in the last chunk
    for record in records:
        yield record
        if isinstance(record, MessageIndex):
            if sorted(t for t, _ in record.records) != sorted(times.get(record.channel_id, [])):
                raise MessageIndexMismatch(
                    f"the message index of channel {record.channel_id} does not match the "
                    "chunk before it: a chunk is missing or damaged")
        elif isinstance(record, Chunk):
            key = (record.message_start_time, record.message_end_time,
                   record.uncompressed_size, record.uncompressed_crc, len(record.data),
                   zlib.crc32(record.data))
            if key in seen:
                repeats[0] += 1
                continue
            seen.add(key)
            times = {}
            for inner in breakup_chunk(_plausible(record), validate_crc=True):
                if isinstance(inner, Message):
                    times.setdefault(inner.channel_id, []).append(inner.log_time)
                yield inner


def _message_record_at_or_after(f: IO[bytes], start: int, size: int) -> int | None:
    """Byte offset of the first message or chunk record among the top-level records
    from ``start`` (the summary section, where none belongs), or None."""
    pos = start
    while pos + 9 <= size:
        f.seek(pos)
        head = f.read(9)
        if head[0] in (Opcode.MESSAGE, Opcode.CHUNK):
            return pos
        pos += 9 + struct.unpack_from("<Q", head, 1)[0]
    return None


class _Clamped:
    """``f`` with ``read(n)`` never asking for more than what is left of the file.

    mcap reads a record's fields whole (``read(length)``), so a corrupt length
    field inside a record (e.g. a chunk's records length) would otherwise ask
    Python to allocate that many bytes first: a MemoryError, or on a machine
    without overcommit, memory the process does not have.
    """

    def __init__(self, f: IO[bytes], size: int) -> None:
        self._f = f
        self._size = size

    def read(self, n: int = -1) -> bytes:
        left = max(0, self._size - self._f.tell())
        return self._f.read(left if n < 0 else min(n, left))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._f, name)


def _scan(f: IO[bytes], size: int, plans: dict[int, _Plan] | None = None) -> _Catalogue:
    """Reads the data section front to back, stopping at the first damage; feeds ``plans``."""
    cat = _Catalogue()
    f.seek(0)
    reader = StreamReader(cast(IO[bytes], _Clamped(f, size)), validate_crcs=True,
                          record_size_limit=size, emit_chunks=True)
    ended = False  # past the DataEnd record: only summary records may follow
    summary_start = 0  # where the summary section begins (just after DataEnd)
    listed: int | None = None  # the message count in the summary's Statistics record
    repeats = [0]
    try:
        for record in _guarded(_unique_chunks(reader.records, repeats)):
            if ended:
                if isinstance(record, (Message, Chunk)):  # data spliced into the summary
                    cat.damage = (f"corrupt at byte {min(f.tell(), size)} of {size} (a message "
                                  "follows the data end record)")
                    break
                if isinstance(record, Statistics):
                    listed = record.message_count
                continue
            if isinstance(record, Chunk):
                continue  # its records follow
            if isinstance(record, Message):
                cat.message_count += 1
                cid = record.channel_id
                cat.counts[cid] = cat.counts.get(cid, 0) + 1
                t = record.log_time
                cat.start_ns = t if cat.start_ns is None else min(cat.start_ns, t)
                cat.end_ns = t if cat.end_ns is None else max(cat.end_ns, t)
                if plans is not None:
                    plan = plans.get(cid)
                    if plan is not None:
                        plan.take(record)
                elif len(cat.samples.get(cid, ())) < SNIFF_MESSAGES and (
                        cid in cat.channels and cat.channels[cid].message_encoding == "json"):
                    cat.samples.setdefault(cid, []).append(record.data)
            elif isinstance(record, Channel):
                cat.channels[record.id] = record
                cat.counts.setdefault(record.id, 0)
            elif isinstance(record, Schema):
                cat.schemas[record.id] = record
            elif isinstance(record, Metadata):
                cat.metadata.append(record)
            elif isinstance(record, Header):
                cat.profile, cat.library = record.profile, record.library
            elif isinstance(record, DataEnd):
                ended = True  # the summary only repeats and indexes the data section
                summary_start = f.tell()
    except _Damage as damage:
        if not ended:
            where = min(f.tell(), size)
            cut = _cut_record(damage.__cause__, size - where)
            if cut is not None:  # a record running past the end of the file: cut, not corrupt
                cat.damage = f"truncated at byte {size} of {size} (ends inside a {cut} record)"
            else:
                kind = "truncated" if where >= size else "corrupt"
                cat.damage = f"{kind} at byte {where} of {size} ({_describe(damage.__cause__)})"
        else:  # a damaged summary section, unless it holds (cut or broken) data records
            spliced = _message_record_at_or_after(f, summary_start, size)
            if spliced is not None:
                cat.damage = (f"corrupt at byte {spliced} of {size} (a message follows the "
                              "data end record)")
    if cat.damage is None and listed is not None and cat.message_count < listed:
        # e.g. a whole chunk cut out: the rest still parses, the statistics do not add up
        cat.damage = (f"the data section holds {cat.message_count} of the {listed} messages "
                      "its statistics list")
    if cat.damage is None and repeats[0]:
        cat.notes.append(f"{repeats[0]} chunk(s) repeat an earlier chunk byte for byte; "
                         "the copies were ignored")
    return cat


def _cut_record(exc: BaseException | None, left: int) -> str | None:
    """The kind of record (``CHUNK``) the file ends inside, when ``exc`` says a record is
    longer than the ``left`` bytes that follow it but no longer than a writer makes one."""
    found = re.match(r"(\w+) record has length (\d+) that exceeds limit", str(exc))
    if type(exc).__name__ != "RecordLengthLimitExceeded" or found is None:
        return None
    return found.group(1) if left < int(found.group(2)) <= MAX_CHUNK_BYTES else None


def _describe(exc: BaseException | None) -> str:
    """What a reader or decoder failure means, for an operator: no exception class names,
    no bytes reprs."""
    name = type(exc).__name__
    if exc is None:
        return "an unreadable record"
    if name == "EndOfFile" or isinstance(exc, (struct.error, EOFError)):
        return "ends inside a record"
    if name == "CRCValidationError":
        return "a record fails its CRC check"
    if isinstance(exc, UnicodeDecodeError):
        return "text that is not valid UTF-8"
    if isinstance(exc, KeyError):
        return f"no field {exc.args[0]}" if exc.args else "a missing field"
    text = _BYTES_REPR.sub("unreadable bytes", " ".join(str(exc).split())).rstrip(".")
    return text or "bytes the reader cannot parse"


_BYTES_REPR = re.compile(r"b'(?:[^'\\]|\\.)*'" + r'|b"(?:[^"\\]|\\.)*"')


def _catalogue(f: IO[bytes], size: int) -> _Catalogue:
    notes: list[str] = []
    cat = _from_summary(f, size, notes)
    if cat is None:
        cat = _scan(f, size)
        if cat.damage is None:
            cat.notes[:0] = notes
    return cat


def _channel_summaries(cat: _Catalogue) -> tuple[list[ChannelSummary], dict[int, Shape]]:
    """Per-topic summaries (first channel's schema) and each channel's shape."""
    shapes: dict[int, Shape] = {}
    sniffed: set[int] = set()  # classified by their messages: the schema says nothing
    for cid, channel in cat.channels.items():
        shape = shape_from_schema(channel.message_encoding, cat.schema(channel))
        if shape is None:
            shape = shape_from_json_messages(cat.samples.get(cid, []))
            sniffed.add(cid)
        shapes[cid] = shape
    duration_s = _duration_s(cat)
    by_topic: dict[str, list[int]] = {}
    for cid, channel in cat.channels.items():
        by_topic.setdefault(channel.topic, []).append(cid)
    summaries = []
    for topic, cids in by_topic.items():
        first = cat.channels[cids[0]]
        schema = cat.schema(first)
        count = sum(cat.counts.get(cid, 0) for cid in cids)
        shape = shapes[cids[0]]
        summaries.append(ChannelSummary(
            topic=topic,
            schema_name="" if schema is None else schema.name,
            message_encoding=first.message_encoding,
            schema_encoding="" if schema is None else schema.encoding,
            count=count,
            rate_hz=count / duration_s if duration_s > 0 else None,
            has_wrench=shape.wrench is not None,
            has_pose=shape.pose is not None,
            has_stamp=shape.stamp is not None,
            decodable=can_decode(first.message_encoding,
                                 "" if schema is None else schema.encoding),
            by_content=cids[0] in sniffed,
        ))
    return summaries, shapes


def _duration_s(cat: _Catalogue) -> float:
    if cat.start_ns is None or cat.end_ns is None:
        return 0.0
    return (cat.end_ns - cat.start_ns) / 1e9


# --------------------------------------------------------------------------- topic selection


def _listing(channels: Sequence[ChannelSummary]) -> str:
    return _names([c.label for c in channels]) or "none"


def _pick(role: str, channels: Sequence[ChannelSummary], *, path: Path, flag: str | None,
          fits: Callable[[ChannelSummary], bool], auto: Callable[[ChannelSummary], bool],
          dedicated: Callable[[ChannelSummary], bool]) -> Pick:
    option = f"--{role}-topic"
    candidates = [c for c in channels if fits(c) and auto(c)]

    def fail(message: str, hint: str) -> Pick:
        error = StreamError(message, path=path, hint=hint)
        return Pick(role, None, str(error), error)

    if flag is not None:
        chosen = next((c for c in channels if c.topic == flag), None)
        if chosen is None:
            return fail(f"{option} {flag}: no such topic ({role} streams: "
                        f"{_listing(candidates)}; channels: {_listing(channels)})",
                        "pass one of the listed topics")
        if not chosen.decodable:
            return fail(f"{option} {flag}: cannot decode {chosen.label}: no decoder for "
                        f"message encoding {chosen.message_encoding!r} with schema encoding "
                        f"{chosen.schema_encoding or 'none'!r}",
                        "use a ROS 2 (cdr), ROS 1 (ros1) or JSON topic")
        if not fits(chosen):
            shape = "wrench (force/torque)" if role == "wrench" else "pose"
            judged = ""
            if chosen.by_content:  # say why: the user may trust the content over the schema
                judged = (f" ({chosen.silent_schema}; judged by its first "
                          f"{min(chosen.count, SNIFF_MESSAGES)} messages)" if chosen.count else
                          f" ({chosen.silent_schema} and no messages)")
            return fail(f"{option} {flag}: {chosen.label} carries no {shape}{judged} "
                        f"({role} streams: {_listing(candidates)})",
                        "pass one of the listed topics")
        return Pick(role, flag, option)

    nonempty = [c for c in candidates if c.count > 0]
    skipped = " with messages" if nonempty and len(nonempty) < len(candidates) else ""
    candidates = nonempty or candidates
    if not candidates:
        if role == "goal":
            return Pick(role, None, "no pose topic named like a goal ('goal' or 'target')")
        return fail(f"no {role} stream found (channels: {_listing(channels)})", f"pass {option}")
    if len(candidates) == 1:
        only = candidates[0]
        if role == "goal":
            word = next(w for w in GOAL_WORDS if w in only.topic.lower())
            return Pick(role, only.topic, f"name contains '{word}'")
        how = f", by its messages: {only.silent_schema}" if only.by_content else ""
        return Pick(role, only.topic, f"only {role}-shaped channel{skipped}{how}")
    own = [c for c in candidates if dedicated(c)]
    if len(own) == 1:
        others = ", ".join(c.topic for c in candidates if c is not own[0])
        return Pick(role, own[0].topic,
                    f"only dedicated {role} channel ({others} also carries another stream)")
    tied = own or candidates
    return fail(f"{len(tied)} {role} streams found: {_listing(tied)}",
                f"pass {option} to choose one")


def select_topics(channels: Sequence[ChannelSummary], *, path: Path,
                  wrench_topic: str | None = None, pose_topic: str | None = None,
                  goal_topic: str | None = None) -> Selection:
    """Picks the wrench, pose and goal topics; used by :func:`read_log` and :func:`inspect_log`.

    By shape when unambiguous; a flag overrides. Topics with messages beat
    empty ones; a dedicated channel beats one that also carries the other
    stream (an EndpointState with both a wrench and a pose serves as both
    when it is the only one). A pose topic whose name contains ``goal`` or
    ``target`` is the goal, not the path. Failures are returned in
    :attr:`Pick.error`, not raised.
    """
    wrench = _pick("wrench", channels, path=path, flag=wrench_topic,
                   fits=lambda c: c.has_wrench, auto=lambda c: True,
                   dedicated=lambda c: not c.has_pose)
    pose = _pick("pose", channels, path=path, flag=pose_topic,
                 fits=lambda c: c.has_pose, auto=lambda c: not c.goal_named,
                 dedicated=lambda c: not c.has_wrench)
    goal = _pick("goal", channels, path=path, flag=goal_topic,
                 fits=lambda c: c.has_pose,
                 auto=lambda c: c.goal_named and c.topic != pose.topic,
                 dedicated=lambda c: not c.has_wrench)
    return Selection(wrench, pose, goal)


def _default_time_base(wrench: ChannelSummary, pose: ChannelSummary) -> tuple[str, str]:
    missing = [c.topic for c in (wrench, pose) if not c.has_stamp]
    if not missing:
        return "header", "both streams have header stamps"
    if len(missing) == 1:
        return "log", f"{missing[0]} has no header stamp"
    return "log", "neither stream has header stamps"


# --------------------------------------------------------------------------- reading


class _Sink:
    """The floats of one role read from one topic, appended message by message."""

    def __init__(self, role: str, info: ChannelSummary, width: int) -> None:
        self.role, self.info, self.width = role, info, width
        self.t_log: array[int] = array("q")
        self.t_stamp: array[int] = array("q")
        self.values: array[float] = array("d")
        self.has_stamp = True


class _Plan:
    """How to decode one channel and which sinks its messages feed."""

    def __init__(self, path: Path, topic: str, decode: Callable[[bytes], Any]) -> None:
        self.path, self.topic, self.decode = path, topic, decode
        self.feeds: list[tuple[_Sink, Getter, StampGetter | None]] = []
        self.seen = 0

    def take(self, message: Message) -> None:
        self.seen += 1
        try:
            decoded = self.decode(message.data)
        except Exception as exc:  # noqa: BLE001 - any failure of a third-party decoder
            raise LogError(f"message {self.seen} on {self.topic} cannot be decoded "
                           f"({_describe(exc)})", path=self.path,
                           hint="the log is corrupt or its schema does not match the data"
                           ) from exc
        if not 0 <= message.log_time <= _INT64_MAX:  # MCAP times are u64, ours int64 ns
            raise LogError(f"message {self.seen} on {self.topic} has log time "
                           f"{message.log_time} ns, past the year 2262", path=self.path,
                           hint="the log is corrupt; copy or record it again")
        for sink, get, stamp in self.feeds:
            try:
                values = get(decoded)
                t_stamp = stamp(decoded) if stamp is not None else 0
            except (AttributeError, KeyError, TypeError, ValueError, IndexError,
                    OverflowError) as exc:
                raise StreamError(f"message {self.seen} on {self.topic} lacks the {sink.role} "
                                  f"fields ({_describe(exc)})", path=self.path,
                                  hint=f"pass --{sink.role}-topic to use another topic"
                                  ) from exc
            if not -_INT64_MAX <= t_stamp <= _INT64_MAX:
                raise StreamError(f"message {self.seen} on {self.topic} has a header stamp "
                                  f"of {t_stamp} ns, outside the int64 range", path=self.path,
                                  hint="the log is corrupt; pass --time-base log to use the "
                                  "log time")
            try:
                sink.values.extend(values)
            except (TypeError, OverflowError) as exc:  # e.g. a JSON string or huge integer
                raise StreamError(f"message {self.seen} on {self.topic} holds a {sink.role} "
                                  f"field that is not a float ({_describe(exc)})",
                                  path=self.path, hint="repair the log or record it again"
                                  ) from exc
            sink.t_log.append(message.log_time)
            sink.t_stamp.append(t_stamp)


def _make_plans(cat: _Catalogue, shapes: dict[int, Shape], path: Path,
                roles: dict[str, ChannelSummary]) -> tuple[dict[int, _Plan], dict[str, _Sink]]:
    sinks = {role: _Sink(role, info, 6 if role == "wrench" else 7)
             for role, info in roles.items()}
    plans: dict[int, _Plan] = {}
    for cid, channel in cat.channels.items():
        mine = [role for role, info in roles.items() if info.topic == channel.topic]
        if not mine:
            continue
        schema = cat.schema(channel)
        label = f"{channel.topic} ({schema.name if schema else channel.message_encoding})"
        try:
            plan = _Plan(path, channel.topic, make_decoder(channel.message_encoding, schema))
        except DecoderUnavailable as exc:
            raise StreamError(f"cannot decode {label}: {exc}", path=path,
                              hint=f"use a ROS 2 (cdr), ROS 1 (ros1) or JSON topic; "
                              f"pass --{mine[0]}-topic") from exc
        except SchemaUnusable as exc:
            raise StreamError(f"the schema of {label} cannot be parsed: {exc}", path=path,
                              hint=f"pass --{mine[0]}-topic to use another topic") from exc
        shape = shapes[cid]
        for role in mine:
            if (shape.wrench if role == "wrench" else shape.pose) is None:
                raise StreamError(f"{label} carries no {role}", path=path,
                                  hint=f"pass --{role}-topic")
            get = (wrench_getter if role == "wrench" else pose_getter)(
                shape, channel.message_encoding)
            stamp = stamp_getter(shape, channel.message_encoding)
            sinks[role].has_stamp &= stamp is not None
            plan.feeds.append((sinks[role], get, stamp))
        plan.decode, plan.feeds = accelerate(schema, channel.message_encoding, plan.decode,
                                             plan.feeds)  # same floats, no message objects
        plans[cid] = plan
    return plans, sinks


def _read_messages(f: IO[bytes], size: int, cat: _Catalogue,
                   build: Callable[[], tuple[dict[int, _Plan], dict[str, _Sink]]]
                   ) -> tuple[dict[str, _Sink], _Catalogue]:
    """Reads the planned channels by index when possible, else by a scan."""
    if cat.indexed:
        plans, sinks = build()
        try:
            for message in _guarded(_indexed_messages(f, size, cat, set(plans))):
                plans[message.channel_id].take(message)
            counted = sum(cat.counts.values()) == cat.message_count > 0
            if not counted or all(plan.seen == cat.counts.get(cid, 0)
                                  for cid, plan in plans.items()):
                return sinks, cat
        except _Damage:
            pass  # an index that points at damaged bytes: scan instead
    plans, sinks = build()
    scanned = _scan(f, size, plans)
    scanned.notes[:0] = cat.notes
    if cat.indexed and scanned.damage is None:
        if scanned.message_count < cat.message_count:
            scanned.damage = (f"the data section holds {scanned.message_count} of the "
                              f"{cat.message_count} messages its summary lists")
        else:
            scanned.notes.append("the log's index is damaged; read by scanning")
    return sinks, scanned


def _truncated(path: Path, cat: _Catalogue, too_few: str | None = None) -> LogError:
    """The error for a damaged log; ``too_few`` says why --recover cannot help (None: it can)."""
    n = cat.message_count
    if too_few is None:
        return TruncatedLogError(f"damaged log: {cat.damage}; only the first {n} messages are "
                                 "readable", readable=n, path=path,
                                 hint="pass --recover to use them")
    readable = (f"only the first {n} messages are readable, too few to recover a run from "
                f"({too_few})" if n else "no message is readable, so there is nothing to recover")
    return TruncatedLogError(f"damaged log: {cat.damage}; {readable}", readable=n, path=path,
                             hint="copy the log again or record the step again")


def _too_few(counts: dict[str, int]) -> str | None:
    """Why the readable ``counts`` of wrench and pose messages cannot make a run, or None."""
    if min(counts.values()) >= MIN_RECOVERED:
        return None
    return (f"{counts['wrench']} wrench and {counts['pose']} pose messages; a run needs at "
            f"least {MIN_RECOVERED} of each")


def why_unrecoverable(selection: Any, channels: Sequence[ChannelSummary]) -> str | None:
    """Why --recover cannot make a run of a damaged log's readable part, or None if it can.

    ``selection`` is a :class:`Selection` or a :class:`LogSummary` (its wrench and pose picks).
    """
    for pick in (selection.wrench, selection.pose):
        if pick.error is not None:
            return pick.error.message
    by_topic = {c.topic: c.count for c in channels}
    return _too_few({pick.role: by_topic.get(pick.topic, 0)
                     for pick in (selection.wrench, selection.pose)})


MAX_NONFINITE_RUN = 3
"""Consecutive non-finite messages ``--recover`` may drop from a wrench or pose stream."""
MAX_NONFINITE_FRACTION = 0.05
"""Share of a stream's messages ``--recover`` may drop as non-finite."""


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """(length, first index) of the longest run of True in a bool (n,) array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    longest = int(np.argmax(ends - starts))
    return int(ends[longest] - starts[longest]), int(starts[longest])


def _drop_non_finite(t: np.ndarray, values: np.ndarray, role: str, topic: str, path: Path,
                     warnings: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """``--recover``: drops isolated non-finite messages, with a warning counting them.

    Raises:
        StreamError: more than MAX_NONFINITE_RUN in a row, or more than
            MAX_NONFINITE_FRACTION of the stream: that is a broken sensor, not a glitch.
    """
    bad = ~np.isfinite(values).all(axis=1)
    if not bad.any():
        return t, values
    n, count = len(values), int(bad.sum())
    longest, first = _longest_run(bad)
    if longest > MAX_NONFINITE_RUN or count > MAX_NONFINITE_FRACTION * n:
        which = (f"{longest} in a row from message {first + 1}" if longest > MAX_NONFINITE_RUN
                 else f"{count / n:.1%} of the stream")
        raise StreamError(
            f"{count} of {n} messages on {role} topic {topic} hold non-finite values (NaN or "
            f"inf), {which}: too many to drop (--recover drops at most {MAX_NONFINITE_RUN} in "
            f"a row and {MAX_NONFINITE_FRACTION:.0%} of a stream)", path=path,
            hint="repair the log or record it again")
    shown = ", ".join(str(i + 1) for i in np.flatnonzero(bad)[:_LISTED])
    more = f" and {count - _LISTED} more" if count > _LISTED else ""
    warnings.append(f"dropped {count} non-finite {role} sample{'s' if count > 1 else ''} of "
                    f"{n} on {topic} "
                    f"(messages {shown}{more}; --recover)")
    return t[~bad], values[~bad]


def _check(values: np.ndarray, role: str, topic: str, path: Path) -> None:
    n = len(values)
    bad = ~np.isfinite(values).all(axis=1)
    if bad.any():
        recover = "" if role == "goal" else (
            f" (--recover drops isolated ones: at most {MAX_NONFINITE_RUN} in a row, "
            f"{MAX_NONFINITE_FRACTION:.0%} of the stream)")
        raise StreamError(f"{int(bad.sum())} of {n} messages on {role} topic {topic} hold "
                          f"non-finite values (NaN or inf), the first is message "
                          f"{int(np.argmax(bad)) + 1}", path=path,
                          hint="repair the log or record it again; mapcli does not drop "
                          f"samples silently{recover}")
    huge = (np.abs(values) > MAX_ABS_VALUE).any(axis=1)
    if huge.any():  # physically impossible; their squares would overflow the GP fits
        raise StreamError(f"{int(huge.sum())} of {n} messages on {role} topic {topic} hold "
                          f"implausible values (magnitude above {MAX_ABS_VALUE:g}), the first "
                          f"is message {int(np.argmax(huge)) + 1}", path=path,
                          hint="the log is corrupt; repair it or record it again")
    if role != "wrench":
        zero = np.linalg.norm(values[:, 3:7], axis=1) < QUATERNION_EPS
        if zero.any():
            raise StreamError(f"{int(zero.sum())} of {n} messages on {role} topic {topic} "
                              f"have a zero-norm quaternion, the first is message "
                              f"{int(np.argmax(zero)) + 1}", path=path,
                              hint="repair the log or record it again")


def _arrays(sink: _Sink, base: str) -> tuple[np.ndarray, np.ndarray]:
    n = len(sink.t_log)  # views of the sink's buffers, not copies: a long log is read once
    values = np.frombuffer(sink.values, dtype=np.float64).reshape(n, sink.width)
    t = np.frombuffer(sink.t_stamp if base == "header" else sink.t_log, dtype=np.int64)
    return t, values


def _stream(sink: _Sink, base: str, path: Path, warnings: list[str], *,
            recover: bool = False) -> Stream:
    t, values = _arrays(sink, base)
    read = len(t)
    if read == 0:
        raise StreamError(f"{sink.role} topic {sink.info.topic} has no messages", path=path,
                          hint=f"pass --{sink.role}-topic to use another topic")
    if recover:
        t, values = _drop_non_finite(t, values, sink.role, sink.info.topic, path, warnings)
    n = len(t)
    _check(values, sink.role, sink.info.topic, path)
    if n > 1 and t.min() == t.max():
        raise StreamError(f"all {n} messages on {sink.role} topic {sink.info.topic} have the "
                          f"same {'header stamp' if base == 'header' else 'log time'}",
                          path=path, hint="the recorder or sensor clock was stuck; "
                          + ("pass --time-base log" if base == "header" else "record it again"))
    back = np.diff(t) < 0
    if back.any():  # sorted below; say so, since a clock that jumps back is suspicious
        warnings.append(f"{int(back.sum())} of {n} messages on {sink.info.topic} are earlier "
                        f"than the message before them (by up to "
                        f"{-int(np.diff(t).min()) / 1e6:g} ms, {base} time); sorted by time")
    if back.any():  # by time, then values: duplicates adjacent
        order = np.lexsort((*values[:, ::-1].T, t))
        t, values = t[order], values[order]
    else:  # already in time order (the usual case): only ties need the value order
        tied = np.flatnonzero(np.diff(t) == 0)
        if len(tied):
            order = np.lexsort((*values[:, ::-1].T, t))
            t, values = t[order], values[order]
    keep = np.ones(n, dtype=bool)
    keep[1:] = (t[1:] != t[:-1]) | (values[1:] != values[:-1]).any(axis=1)
    if not keep.all():
        warnings.append(f"dropped {n - int(keep.sum())} exact duplicate messages on "
                        f"{sink.info.topic}")
    t, values = t[keep], values[keep]  # copies, detached from the sink
    shared = int(np.count_nonzero(np.diff(t) == 0))
    if shared:
        warnings.append(f"{shared} messages on {sink.info.topic} share their {base} time "
                        "with another message of different values; both are kept")
    return Stream(topic=sink.info.topic, schema_name=sink.info.schema_name,
                  message_encoding=sink.info.message_encoding, t_ns=t,
                  values=values, time_base=base, raw_count=read)


CLOCK_DISAGREEMENT_S = 0.1
"""Header clocks of the pose and wrench streams further apart than this are not used."""


def _time_base(sinks: dict[str, _Sink], requested: str | None, path: Path,
               warnings: list[str]) -> str:
    pair = (sinks["wrench"], sinks["pose"])
    if requested == "log":
        return "log"
    if requested == "header":
        for sink in pair:
            if not sink.has_stamp:
                raise StreamError(f"{sink.role} topic {sink.info.topic} "
                                  f"({sink.info.schema_name}) has no header stamp",
                                  path=path, hint="pass --time-base log")
        return "header"
    base, reason = _default_time_base(pair[0].info, pair[1].info)
    if base == "log":
        if reason.endswith("has no header stamp"):
            warnings.append(f"{reason}; using log time for both streams")
        return base
    for sink in pair:
        stamps = np.frombuffer(sink.t_stamp, dtype=np.int64)
        zeros = int(np.count_nonzero(stamps == 0))
        if zeros:
            warnings.append(f"{zeros} header stamps on {sink.info.topic} are zero; "
                            "using log time for both streams")
            return "log"
        if len(stamps) > 1 and stamps.min() == stamps.max():
            warnings.append(f"all {len(stamps)} header stamps on {sink.info.topic} are equal; "
                            "using log time for both streams")
            return "log"
    # Two header clocks that disagree (e.g. an F/T box stamping with its own clock)
    # would shift the wrench against the pose: compare each stream's receive delay.
    delays = [float(np.median(np.frombuffer(sink.t_log, dtype=np.int64)
                              - np.frombuffer(sink.t_stamp, dtype=np.int64))) * 1e-9
              for sink in pair]
    gap = abs(delays[0] - delays[1])
    if gap > CLOCK_DISAGREEMENT_S:
        warnings.append(
            f"the header clocks of {pair[0].info.topic} and {pair[1].info.topic} disagree by "
            f"{gap:.3f} s (median receive time minus stamp); using log time for both streams "
            "(pass --time-base header to force the header stamps)")
        return "log"
    return "header"


def _goal_from_topic(sink: _Sink, base: str, path: Path) -> np.ndarray | None:
    t, values = _arrays(sink, base if sink.has_stamp else "log")
    if len(t) == 0:
        return None
    _check(values, "goal", sink.info.topic, path)
    last = np.lexsort((np.arange(len(t)), t))[-1]  # latest; the later in the file on a tie
    return values[last].copy()


def _goal_from_metadata(cat: _Catalogue, path: Path) -> np.ndarray | None:
    text = None
    for record in cat.metadata:
        if record.name == "mapcli" and "goal" in record.metadata:
            text = record.metadata["goal"]
    if text is None:
        return None
    try:
        goal = np.array([float(part) for part in text.split(",")], dtype=np.float64)
    except ValueError:
        goal = np.zeros(0)
    if goal.shape != (7,) or not np.isfinite(goal).all() or (
            np.linalg.norm(goal[3:]) < QUATERNION_EPS):
        raise LogError(f"metadata record 'mapcli' holds a malformed goal {text!r}", path=path,
                       hint="write it as 7 comma-separated numbers x,y,z,qx,qy,qz,qw "
                       "with a non-zero quaternion, or pass --goal")
    return goal


def read_log(path: str | os.PathLike[str], *, wrench_topic: str | None = None,
             pose_topic: str | None = None, goal_topic: str | None = None,
             time_base: str | None = None, recover: bool = False) -> LogStreams:
    """Reads the wrench, pose and goal streams of one log.

    Args:
        path: an ``.mcap`` file or a rosbag2 directory holding exactly one.
        wrench_topic, pose_topic, goal_topic: override the choice by shape.
        time_base: None (header stamps when both streams have them, else log
            time), ``"header"`` or ``"log"``.
        recover: return the readable part of a damaged log instead of raising,
            and drop isolated non-finite wrench and pose messages (with a warning).

    Raises:
        LogError: the file is missing, not MCAP, damaged (TruncatedLogError) or
            holds a malformed goal metadata record.
        StreamError: no usable wrench or pose stream, several and no flag, a
            flag that names no such stream, non-finite values or a zero
            quaternion in a chosen stream.
    """
    if time_base not in (None, *TIME_BASES):
        raise UsageError(f"time base must be 'header' or 'log', not {time_base!r}",
                         hint="pass --time-base header or --time-base log")
    mcap_path = resolve_log_path(path)
    f, size, sha256 = _open_checked(mcap_path)
    with f:
        cat = _catalogue(f, size)
        channels, shapes = _channel_summaries(cat)
        selection = select_topics(channels, path=mcap_path, wrench_topic=wrench_topic,
                                  pose_topic=pose_topic, goal_topic=goal_topic)
        if cat.damage is not None:  # advise --recover only where it can give a run
            too_few = why_unrecoverable(selection, channels)
            if too_few is None and selection.goal.error is not None:
                too_few = selection.goal.error.message
            if too_few is not None or not recover:
                raise _truncated(mcap_path, cat, too_few)
        selection.raise_first_error()
        by_topic = {c.topic: c for c in channels}
        roles = {pick.role: by_topic[pick.topic]
                 for pick in (selection.wrench, selection.pose, selection.goal)
                 if pick.topic is not None}
        sinks, cat = _read_messages(
            f, size, cat, lambda: _make_plans(cat, shapes, mcap_path, roles))
    warnings = list(cat.notes)
    if cat.damage is not None:
        too_few = _too_few({role: len(sinks[role].t_log) for role in ("wrench", "pose")})
        if too_few is not None or not recover:
            raise _truncated(mcap_path, cat, too_few)
        warnings.append(f"damaged log ({cat.damage}); recovered the first "
                        f"{cat.message_count} readable messages")
    base = _time_base(sinks, time_base, mcap_path, warnings)
    wrench = _stream(sinks["wrench"], base, mcap_path, warnings, recover=recover)
    pose = _stream(sinks["pose"], base, mcap_path, warnings, recover=recover)

    goal, goal_source, goal_from = None, "none", None
    if "goal" in sinks:
        goal = _goal_from_topic(sinks["goal"], base, mcap_path)
        if goal is not None:
            goal_source, goal_from = "topic", sinks["goal"].info.topic
        elif goal_topic is not None:
            raise StreamError(f"goal topic {goal_topic} has no messages", path=mcap_path,
                              hint="pass another --goal-topic, or --goal")
        else:
            warnings.append(f"goal topic {sinks['goal'].info.topic} has no messages")
    if goal is None:
        goal = _goal_from_metadata(cat, mcap_path)
        if goal is not None:
            goal_source = "metadata"
    return LogStreams(path=mcap_path, sha256=sha256, wrench=wrench, pose=pose, goal=goal,
                      goal_source=goal_source, goal_topic=goal_from,
                      warnings=tuple(warnings), recovered=cat.damage is not None)


def inspect_log(path: str | os.PathLike[str], *, wrench_topic: str | None = None,
                pose_topic: str | None = None, goal_topic: str | None = None) -> LogSummary:
    """What is in a log and what :func:`read_log` would pick from it, without decoding it.

    The topic flags are those of :func:`read_log`. Damage found while
    cataloguing (a truncated file, one without a sound summary) is reported in
    ``damage`` and ``readable``, not raised; so are selection failures (in the
    :class:`Pick` reasons). A log with a sound summary is not read through, so
    a corrupt chunk in it only shows when :func:`read_log` reads it.

    Raises:
        LogError: the path is missing or not an MCAP file.
    """
    mcap_path = resolve_log_path(path)
    f, size, sha256 = _open_checked(mcap_path)
    with f:
        cat = _catalogue(f, size)
    channels, _ = _channel_summaries(cat)
    selection = select_topics(channels, path=mcap_path, wrench_topic=wrench_topic,
                              pose_topic=pose_topic, goal_topic=goal_topic)
    goal, goal_source = selection.goal, "topic" if selection.goal.topic else "none"
    if goal.error is None and goal.topic is None:
        try:
            from_metadata = _goal_from_metadata(cat, mcap_path)
        except LogError as exc:
            goal = replace(goal, reason=str(exc))
        else:
            if from_metadata is not None:
                goal_source = "metadata"
                goal = replace(goal, reason="metadata record 'mapcli' key 'goal'")
            else:
                goal = replace(goal, reason=f"{goal.reason}, no 'mapcli' goal metadata: "
                               "the final pose will serve as the goal")
    by_topic = {c.topic: c for c in channels}
    base: str | None = None
    base_reason = "no wrench and pose streams to time"
    if selection.wrench.topic and selection.pose.topic:
        base, base_reason = _default_time_base(by_topic[selection.wrench.topic],
                                               by_topic[selection.pose.topic])
    return LogSummary(
        path=mcap_path, size=size, sha256=sha256, profile=cat.profile, library=cat.library,
        start_ns=cat.start_ns, end_ns=cat.end_ns, duration_s=_duration_s(cat),
        message_count=cat.message_count, channels=tuple(channels),
        wrench=selection.wrench, pose=selection.pose, goal=goal, goal_source=goal_source,
        time_base=base, time_base_reason=base_reason, damage=cat.damage,
        readable=cat.message_count, warnings=tuple(cat.notes))
