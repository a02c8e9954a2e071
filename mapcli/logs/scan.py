"""Scanning an MCAP file front to back, and what its damage looks like.

:func:`scan` reads the data section record by record into a
:class:`Catalogue` (schemas, channels, counts, metadata), stopping at the
first damage, which it describes in ``Catalogue.damage`` for an operator. It
is how a log without a sound summary is read (:class:`~mapcli.logs.container.
ScanningReader`), and the fallback when an indexed read meets damage.
"""

from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import IO, Any, Protocol, TypeVar, cast

from mcap.opcode import Opcode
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

SNIFF_MESSAGES = 5  # messages decoded to classify a JSON channel whose schema says nothing
# A chunk claiming more than this many uncompressed bytes is corrupt: writers cut chunks
# at about 1 MiB, and a damaged size field must not make the decompressor ask for terabytes.
MAX_CHUNK_BYTES = 1 << 30

T = TypeVar("T")


class Consumer(Protocol):
    """What reads the messages of one channel (a :class:`~mapcli.logs.streams.Plan`)."""

    seen: int

    def take(self, message: Message) -> None: ...


class Damage(Exception):
    """The mcap reader failed on the file's bytes (any exception it raised)."""


def guarded(records: Iterator[T]) -> Iterator[T]:
    """Yields from an mcap iterator, turning whatever it raises into :class:`Damage`.

    mcap raises much more than McapError on damaged bytes (struct.error,
    zstandard/lz4 errors, UnicodeDecodeError, CRCValidationError, KeyError...).
    """
    while True:
        try:
            item = next(records)
        except StopIteration:
            return
        except Exception as exc:  # noqa: BLE001 - see docstring
            raise Damage(exc) from exc
        yield item


@dataclass
class Catalogue:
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
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    damage: str | None = None
    notes: list[str] = field(default_factory=list)

    def schema(self, channel: Channel) -> Schema | None:
        return self.schemas.get(channel.schema_id) if channel.schema_id else None



def plausible(chunk: Chunk) -> Chunk:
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
            for inner in breakup_chunk(plausible(record), validate_crc=True):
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


def scan(f: IO[bytes], size: int, consumers: Mapping[int, Consumer] | None = None
         ) -> Catalogue:
    """Reads the data section front to back, stopping at the first damage; feeds ``consumers``."""
    cat = Catalogue()
    f.seek(0)
    reader = StreamReader(cast(IO[bytes], _Clamped(f, size)), validate_crcs=True,
                          record_size_limit=size, emit_chunks=True)
    ended = False  # past the DataEnd record: only summary records may follow
    summary_start = 0  # where the summary section begins (just after DataEnd)
    listed: int | None = None  # the message count in the summary's Statistics record
    repeats = [0]
    try:
        for record in guarded(_unique_chunks(reader.records, repeats)):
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
                if consumers is not None:
                    consumer = consumers.get(cid)
                    if consumer is not None:
                        consumer.take(record)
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
    except Damage as damage:
        if not ended:
            where = min(f.tell(), size)
            cut = _cut_record(damage.__cause__, size - where)
            if cut is not None:  # a record running past the end of the file: cut, not corrupt
                cat.damage = f"truncated at byte {size} of {size} (ends inside a {cut} record)"
            else:
                kind = "truncated" if where >= size else "corrupt"
                cat.damage = f"{kind} at byte {where} of {size} ({describe(damage.__cause__)})"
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


def describe(exc: BaseException | None) -> str:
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
