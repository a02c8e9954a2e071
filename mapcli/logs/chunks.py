"""A chunk's records: where its messages are, found from its message indexes or walked.

:func:`chunk_records` takes one decompressed chunk (mcap's own decompression and CRC
check) to a :class:`ChunkRecords`: the positions and header fields of the chunk's Message
records of the wanted channels, in order, as numpy arrays, which hands the messages to
their channels' consumers all at once (:meth:`ChunkRecords.feed`) or one by one. The
messages are found from the MessageIndex records a writer puts after the chunk
(:func:`listed_offsets`) where those check out against the records, else by walking the
records one by one; both find the same records.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator, Mapping

import numpy as np
from mcap.opcode import Opcode
from mcap.records import Chunk, Message
from mcap.stream_reader import get_chunk_data_stream

from mapcli.logs.scan import Consumer

_RECORD_HEADER = struct.Struct("<BQ")     # opcode, length
_MESSAGE_HEADER = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


class ChunkRecords:
    """The Message records of the wanted channels in one chunk, in order.

    Attributes:
        data: the chunk's decompressed records.
        channels, sequences, log_times, publish_times: ndarrays of shape (k,) (uint16,
            uint32, uint64, uint64), each message's header fields.
        starts, ends: int64 ndarrays of shape (k,): message i's data is
            ``data[starts[i]:ends[i]]``.
    """

    def __init__(self, data: bytes, channels: np.ndarray, sequences: np.ndarray,
                 log_times: np.ndarray, publish_times: np.ndarray, starts: np.ndarray,
                 ends: np.ndarray) -> None:
        self.data, self.channels, self.sequences = data, channels, sequences
        self.log_times, self.publish_times = log_times, publish_times
        self.starts, self.ends = starts, ends

    def messages(self) -> Iterator[Message]:
        """Each as mcap's Message record."""
        data = self.data
        for cid, seq, t_log, t_pub, start, end in zip(
                self.channels.tolist(), self.sequences.tolist(), self.log_times.tolist(),
                self.publish_times.tolist(), self.starts.tolist(), self.ends.tolist(),
                strict=True):
            yield Message(channel_id=cid, log_time=t_log, data=data[start:end],
                          publish_time=t_pub, sequence=seq)

    def feed(self, consumers: Mapping[int, Consumer]) -> None:
        """Hands the messages to their channels' consumers.

        Each channel's at once (``prepare``, :class:`~mapcli.logs.streams.Plan`) when
        every channel in the chunk can take them so, which means none of them can fail;
        else message by message in file order (``take``), so an error is the one the
        first bad message gives.
        """
        commits = self._prepared(consumers) if len(self.channels) >= _BATCH_MIN else None
        if commits is not None:
            for commit in commits:
                commit()
            return
        for message in self.messages():
            consumers[message.channel_id].take(message)

    def _prepared(self, consumers: Mapping[int, Consumer]) -> list[Callable[[], None]] | None:
        commits = []
        for cid in dict.fromkeys(self.channels.tolist()):  # (np.unique imports numpy.ma)
            prepare = getattr(consumers[cid], "prepare", None)
            if prepare is None:
                return None
            mine = self.channels == cid
            commit = prepare(self.data, self.starts[mine], self.ends[mine],
                             self.log_times[mine])
            if commit is None:
                return None
            commits.append(commit)
        return commits


_BATCH_MIN = 8  # messages in a chunk below which reading them one by one is as fast
_GATHER_ROWS = 4096  # rows per block of gather(): its index arrays stay below 2 MiB


def gather(buf: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray:
    """``buf[o:o + width]`` for each offset, as a uint8 ndarray of shape (k, width).

    Args:
        buf: uint8 ndarray of shape (n,), the bytes.
        offsets: int64 ndarray of shape (k,); every ``o + width <= n``.
        width: bytes per row.

    Gathered in blocks of :data:`_GATHER_ROWS` rows, so that a chunk of many messages
    costs memory for its result only (fancy indexing builds an int64 index per byte).
    """
    out = np.empty((len(offsets), width), dtype=np.uint8)
    columns = np.arange(width)
    for first in range(0, len(offsets), _GATHER_ROWS):
        block = offsets[first:first + _GATHER_ROWS]
        out[first:first + len(block)] = buf[block[:, None] + columns]
    return out


def listed_offsets(block: bytes | memoryview) -> np.ndarray | None:
    """The offsets of the Message records a chunk's MessageIndex records list.

    Args:
        block: the bytes that follow a chunk in the file, ``message_index_length`` of
            them (its ChunkIndex says how many): MessageIndex records, one per channel.

    Returns:
        int64 ndarray of shape (k,), sorted, each an offset into the chunk's
        decompressed records; None when the block is not a run of well-formed records
        or lists an offset twice (the chunk is then walked record by record).
    """
    header = _RECORD_HEADER.unpack_from
    parts = []
    pos = 0
    while pos < len(block):
        if len(block) - pos < _RECORD_HEADER.size:
            return None
        opcode, length = header(block, pos)
        body = pos + _RECORD_HEADER.size
        pos = body + length
        if pos > len(block):
            return None
        if opcode == Opcode.MESSAGE_INDEX:
            if length < 6:
                return None
            listed = struct.unpack_from("<I", block, body + 2)[0]  # after the channel id
            if listed % 16 or 6 + listed != length:
                return None
            parts.append(np.frombuffer(block, dtype="<u8", count=listed // 8,
                                       offset=body + 6)[1::2])  # (log time, offset) pairs
    offsets = np.sort(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.uint64)
    if not offsets.size or offsets[-1] >= 1 << 62 or np.any(offsets[1:] == offsets[:-1]):
        return None
    return offsets.astype(np.int64)


def _walk(data: bytes, pos: int, stop: int, size: int) -> tuple[list[int], list[int]]:
    """Walks the records in ``data[pos:stop]``; returns the messages' body starts and ends.

    Raises ValueError on a record that runs past ``size`` (the chunk's end) or a message
    shorter than its header, and on a record that runs past ``stop`` (a stretch between
    two listed messages that does not end where the next one starts).
    """
    header = _RECORD_HEADER.unpack_from
    bodies: list[int] = []
    ends: list[int] = []
    while pos < stop:
        if size - pos < _RECORD_HEADER.size:
            raise ValueError(f"a chunk ends inside a record header (byte {pos} of {size})")
        opcode, length = header(data, pos)
        body = pos + _RECORD_HEADER.size
        pos = body + length
        if pos > size:
            raise ValueError(f"a record runs past its chunk's end ({pos} > {size} bytes)")
        if opcode == Opcode.MESSAGE:
            if length < _MESSAGE_HEADER.size:
                raise ValueError(f"a message record of {length} bytes is shorter than its "
                                 "header")
            bodies.append(body)
            ends.append(pos)
    if pos != stop:
        raise ValueError(f"a record runs past byte {stop} of its chunk")
    return bodies, ends


def _listed_spans(data: bytes, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The message bodies' starts and ends (int64, shape (k,)) of a chunk, from the
    offsets its message indexes list, checked: each listed offset must hold a Message
    record that ends at or before the next, and the records between them (schemas,
    channels, messages the indexes leave out) are walked and must end exactly where
    the next listed one starts. None when any check fails."""
    size = len(data)
    if offsets[0] < 0 or offsets[-1] > size - _RECORD_HEADER.size - _MESSAGE_HEADER.size:
        return None
    buf = np.frombuffer(data, dtype=np.uint8)
    if np.any(buf[offsets] != Opcode.MESSAGE):
        return None
    lengths = gather(buf, offsets + 1, 8).view("<u8")[:, 0]
    if np.any(lengths < _MESSAGE_HEADER.size) or np.any(lengths > size):
        return None
    bodies = offsets + _RECORD_HEADER.size
    ends = bodies + lengths.astype(np.int64)
    if ends[-1] > size or np.any(ends[:-1] > offsets[1:]):
        return None
    gap_starts = np.concatenate(([0], ends))
    gap_stops = np.concatenate((offsets, [size]))
    found_bodies: list[int] = []
    found_ends: list[int] = []
    for start, stop in zip(gap_starts[gap_starts < gap_stops].tolist(),
                           gap_stops[gap_starts < gap_stops].tolist(), strict=True):
        try:
            more_bodies, more_ends = _walk(data, start, stop, size)
        except ValueError:
            return None
        found_bodies += more_bodies
        found_ends += more_ends
    if found_bodies:
        bodies = np.concatenate((bodies, np.array(found_bodies, dtype=np.int64)))
        ends = np.concatenate((ends, np.array(found_ends, dtype=np.int64)))
        order = np.argsort(bodies, kind="stable")
        bodies, ends = bodies[order], ends[order]
    return bodies, ends


def chunk_records(chunk: Chunk, wanted: set[int],
                  listed: np.ndarray | None = None) -> ChunkRecords:
    """The Message records of ``wanted`` channels in one chunk, in order.

    The chunk's bytes come from mcap's own decompression and CRC check
    (``get_chunk_data_stream``). Where the chunk's message indexes are given
    (``listed``, from :func:`listed_offsets`) and check out against the records
    (:func:`_listed_spans`), the messages are found from them with numpy; else the
    records are walked one by one with ``struct`` (mcap's ``breakup_chunk`` parses
    every record field by field through a byte stream, about 20 us a message). Both
    find the same records: the listed offsets are only used where the walk would land
    on them. The message headers are read with numpy. Records other than messages
    (schemas, channels: the summary already gave them; unknown opcodes) are skipped by
    their length, as ``breakup_chunk`` skips unknown ones. Raises ValueError on a record
    that runs past the chunk's end or a message shorter than its header.
    """
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(size)
    spans = _listed_spans(data, listed) if listed is not None else None
    if spans is None:
        bodies, ends = _walk(data, 0, size, size)
        at, end_at = np.array(bodies, dtype=np.int64), np.array(ends, dtype=np.int64)
    else:
        at, end_at = spans
    heads = gather(np.frombuffer(data, dtype=np.uint8), at, _MESSAGE_HEADER.size)  # (k, 22)
    channels = np.ascontiguousarray(heads[:, 0:2]).view("<u2")[:, 0]
    mine = np.isin(channels, np.fromiter(wanted, dtype=np.int64, count=len(wanted)))
    heads = heads[mine]
    return ChunkRecords(
        data, channels=channels[mine].astype(np.uint16),
        sequences=np.ascontiguousarray(heads[:, 2:6]).view("<u4")[:, 0].astype(np.uint32),
        log_times=np.ascontiguousarray(heads[:, 6:14]).view("<u8")[:, 0].astype(np.uint64),
        publish_times=np.ascontiguousarray(heads[:, 14:22]).view("<u8")[:, 0].astype(np.uint64),
        starts=at[mine] + _MESSAGE_HEADER.size, ends=end_at[mine])
