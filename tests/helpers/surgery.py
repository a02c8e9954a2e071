"""MCAP surgery: the top-level records of a file's bytes, bit flips, chunk offsets.

Tests break logs on purpose (cut them, flip bits, drop or move records) to check
that damage is refused or recovered, never read silently wrong. These helpers
find where to cut; the MCAP layout is the spec's: 8 magic bytes, then records of
``opcode (1 byte) | length (uint64 LE) | body``.
"""

from __future__ import annotations

import struct
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import ChunkIndex

CHUNK_OPCODE, MESSAGE_INDEX_OPCODE, DATA_END_OPCODE = 0x06, 0x07, 0x0F
MAGIC_LENGTH = 8


def top_records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of each whole top-level record after the magic."""
    out, pos = [], MAGIC_LENGTH
    while pos + 9 <= len(data):
        end = pos + 9 + struct.unpack_from("<Q", data, pos + 1)[0]
        if end > len(data):
            break
        out.append((data[pos], pos, end))
        pos = end
    return out


def record_spans(data: bytes) -> list[tuple[int, int]]:
    """(start, end) of each whole top-level record after the magic."""
    return [(start, end) for _, start, end in top_records(data)]


def data_end_offset(data: bytes) -> int:
    """Byte offset of the DataEnd record (opcode 0x0F) among the top-level records."""
    pos = MAGIC_LENGTH
    while pos + 9 <= len(data):
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        if opcode == DATA_END_OPCODE:
            return pos
        pos += 9 + length
    raise AssertionError("no DataEnd record")


def flip(data: bytes, where: int, mask: int = 0xFF) -> bytes:
    """A copy of ``data`` with the byte at ``where`` XORed with ``mask``."""
    out = bytearray(data)
    out[where] ^= mask
    return bytes(out)


def chunk_indexes(path: Path) -> list[ChunkIndex]:
    """The chunk index records of a sound log's summary (where each chunk sits)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None, f"{path} has no summary"
    return summary.chunk_indexes


def chunk_crcs(path: Path) -> bool:
    """Whether every chunk of the log carries a CRC (so damage can never be silent)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None or not summary.chunk_indexes:
        return False
    data = path.read_bytes()
    for index in summary.chunk_indexes:  # uncompressed_crc sits 8+8+8 bytes into the body
        crc = struct.unpack_from("<I", data, index.chunk_start_offset + 9 + 24)[0]
        if crc == 0:
            return False
    return True
