"""Fuzzing: damaged copies of valid logs through ingest and assess (issue 6).

Every mutated log must give a result or a clean :class:`~mapcli.errors.MapcliError`,
never another exception; and a log whose chunks carry CRCs must never be read
*silently wrong*: a strict read that succeeds returns exactly the original
streams. Mutations: bit flips, overwritten bytes, truncation, bytes spliced in
from the log itself or another log, and whole top-level records dropped,
duplicated or swapped.

The CI part runs ``FUZZ_EXAMPLES`` derandomized hypothesis examples (about 20 s);
``tests/fuzz_campaign.py`` drives the same mutations for a long campaign.
"""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers.surgery import chunk_crcs, record_spans
from helpers.toy import snap_fit_arrays
from helpers.writers import (
    write_json_log,
    write_plain_ros2,
    write_ros1_log,
    write_ros2_log,
    write_rosbags_log,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mapcli.errors import MapcliError, TruncatedLogError
from mapcli.logs import inspect_log, read_log

FUZZ_EXAMPLES = 120
SAMPLE_LOG = Path(__file__).parent.parent / "sample_logs/square_snap_fit/dataset1/rep_03.mcap"

# --------------------------------------------------------------------------- mutations
# An op is a tuple; positions are fractions in [0, 1) of the current length, so one op
# list applies to any log.

Op = tuple[Any, ...]


def mutate(data: bytes, ops: Sequence[Op], donor: bytes) -> bytes:
    """Apply ``ops`` in order to a copy of ``data``; ``donor`` is another valid log."""
    out = bytearray(data)

    def at(fraction: float, n: int | None = None) -> int:
        size = len(out) if n is None else n
        return min(int(fraction * size), max(size - 1, 0))

    for op in ops:
        kind = op[0]
        if not out:
            break
        if kind == "flip":  # ("flip", where, bit)
            out[at(op[1])] ^= 1 << op[2]
        elif kind == "bytes":  # ("bytes", where, replacement)
            i = at(op[1])
            out[i:i + len(op[2])] = op[2]
        elif kind == "truncate":  # ("truncate", where)
            del out[at(op[1]):]
        elif kind == "splice":  # ("splice", from_donor, src, length, dst)
            source = donor if op[1] else bytes(out)
            i = at(op[2], len(source))
            j = at(op[4])
            out[j:j] = source[i:i + op[3]]
        elif kind in ("drop", "dup", "swap"):  # (kind, record, other record)
            records = record_spans(bytes(out))
            if len(records) < 2:
                continue
            a, b = records[at(op[1], len(records))]
            if kind == "drop":
                del out[a:b]
            elif kind == "dup":
                out[b:b] = out[a:b]
            else:
                c, d = records[at(op[2], len(records))]
                if (a, b) == (c, d):
                    continue
                (a, b), (c, d) = sorted([(a, b), (c, d)])
                out[:] = out[:a] + out[c:d] + out[b:c] + out[a:b] + out[d:]
    return bytes(out)


def random_ops(rng: np.random.Generator) -> list[Op]:
    """1-3 ops drawn like :func:`op_strategy` draws them (for the campaign)."""
    ops: list[Op] = []
    for _ in range(int(rng.integers(1, 4))):
        kind = str(rng.choice(["flip", "flip", "bytes", "truncate", "splice", "drop", "dup",
                               "swap"]))
        u = float(rng.random())
        if kind == "flip":
            ops.append((kind, u, int(rng.integers(0, 8))))
        elif kind == "bytes":
            ops.append((kind, u, rng.bytes(int(rng.integers(1, 17)))))
        elif kind == "truncate":
            ops.append((kind, u))
        elif kind == "splice":
            ops.append((kind, bool(rng.integers(0, 2)), u, int(rng.integers(1, 3000)),
                        float(rng.random())))
        else:
            ops.append((kind, u, float(rng.random())))
    return ops


fraction = st.floats(0.0, 1.0, exclude_max=True, allow_nan=False)
op_strategy = st.one_of(
    st.tuples(st.just("flip"), fraction, st.integers(0, 7)),
    st.tuples(st.just("bytes"), fraction, st.binary(min_size=1, max_size=16)),
    st.tuples(st.just("truncate"), fraction),
    st.tuples(st.just("splice"), st.booleans(), fraction, st.integers(1, 3000), fraction),
    st.tuples(st.sampled_from(["drop", "dup", "swap"]), fraction, fraction),
)


# --------------------------------------------------------------------------- the bases


@dataclass(frozen=True, repr=False)
class Base:
    """A valid log to mutate, with what a strict read of it returns."""

    name: str
    data: bytes
    protected: bool  # every chunk carries a CRC: damage can never be silent
    wrench: np.ndarray
    pose: np.ndarray

    def __repr__(self) -> str:
        return f"Base({self.name!r}, {len(self.data)} bytes)"


def write_bases(folder: Path) -> list[Base]:
    """ROS 2 (zstd, chunk CRCs), ROS 2 uncompressed without CRCs, ROS 1, JSON, rosbags, sample."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(2024)
    paths = {
        "ros2": write_ros2_log(folder / "ros2.mcap", **snap_fit_arrays(rng, success=True)),
        "ros1": write_ros1_log(folder / "ros1.mcap", **snap_fit_arrays(rng, success=False)),
        "json": write_json_log(folder / "json.mcap", **snap_fit_arrays(rng, success=True)),
    }
    bag = write_rosbags_log(folder / "bag", **snap_fit_arrays(rng, success=False))
    paths["rosbags"] = next(bag.glob("*.mcap"))
    # ROS 2 without chunk CRCs or compression: flipped bits reach the decoder
    paths["ros2_plain"] = write_plain_ros2(folder / "plain.mcap",
                                           snap_fit_arrays(rng, success=True), crcs=False)
    if SAMPLE_LOG.is_file():
        paths["sample"] = SAMPLE_LOG
    bases = []
    for name, path in paths.items():
        streams = read_log(path)
        bases.append(Base(name, path.read_bytes(), chunk_crcs(path), streams.wrench.values,
                          streams.pose.values))
    return bases


# --------------------------------------------------------------------------- one case


def normalized(message: str, path: Path) -> str:
    """An error message with its file and numbers (decimal, 0x hex) blanked, to count
    distinct messages."""
    return re.sub(r"0x[0-9a-fA-F]+|\d+", "N", message.replace(str(path), "LOG"))


def run_case(path: Path, base: Base, assessor: Any) -> tuple[str, str]:
    """Ingest, inspect and assess one mutated log; returns (outcome, detail).

    Outcome ``ok``, ``recovered`` or ``error`` (detail: the normalized message).
    Anything but a MapcliError propagates: that is a crash. A CRC-protected log
    read strictly must give exactly the original streams.
    """
    from mapcli.ingest import ingest

    with contextlib.suppress(MapcliError):
        inspect_log(path)
    try:
        streams = read_log(path)
    except TruncatedLogError as damaged:
        try:
            result = assessor.assess(path, jobs=1, recover=True)
        except MapcliError as error:
            return "error", normalized(str(error), path)
        check_assessment(result)
        assert any("recovered" in w for w in result.warnings)
        return "recovered", normalized(str(damaged), path)
    except MapcliError as error:
        return "error", normalized(str(error), path)
    if base.protected:
        np.testing.assert_array_equal(streams.wrench.values, base.wrench)
        np.testing.assert_array_equal(streams.pose.values, base.pose)
    try:
        ingest(path, assessor.demo.settings)
        result = assessor.assess(path, jobs=1)
    except MapcliError as error:
        return "error", normalized(str(error), path)
    check_assessment(result)
    return "ok", ""


def check_assessment(result: Any) -> None:
    assert result.verdict in ("pass", "fail")
    assert 0.0 <= result.p_success <= 1.0
    assert all(math.isfinite(v) for v in result.features)


# --------------------------------------------------------------------------- the CI part


@pytest.fixture(scope="module")
def bases(tmp_path_factory: pytest.TempPathFactory) -> list[Base]:
    return write_bases(tmp_path_factory.mktemp("fuzz_bases"))


@pytest.fixture(scope="module")
def assessor(toy_model: Path) -> Any:
    from mapcli.station import load_assessor

    return load_assessor(toy_model)


def test_bases_are_valid_and_mixed(bases: list[Base]) -> None:
    kinds = {b.name: b.protected for b in bases}
    assert kinds["ros2"] and not kinds["ros2_plain"]
    assert all(len(b.wrench) > 100 for b in bases)


def test_mutations_do_what_they_say() -> None:
    data = bytes(range(256)) * 4
    assert mutate(data, [("truncate", 0.5)], b"") == data[:512]
    assert mutate(data, [("flip", 0.0, 0)], b"")[0] == 1
    assert len(mutate(data, [("splice", True, 0.0, 10, 0.5)], b"x" * 20)) == len(data) + 10


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(which=st.integers(0, 63), ops=st.lists(op_strategy, min_size=1, max_size=3))
def test_mutated_logs_give_a_result_or_a_clean_error(bases: list[Base], assessor: Any,
                                                     fuzz_dir: Path, which: int,
                                                     ops: list[Op]) -> None:
    base, donor = bases[which % len(bases)], bases[(which + 1) % len(bases)]
    path = fuzz_dir / "case.mcap"
    path.write_bytes(mutate(base.data, ops, donor.data))
    outcome, _ = run_case(path, base, assessor)
    assert outcome in ("ok", "recovered", "error")


# --------------------------------------------------------------------------- campaign finds

# Inputs tests/fuzz_campaign.py (seed 0) found read *silently wrong*: a strict read of a
# CRC-protected log returned fewer wrench messages than written (465 to 468 of 500),
# without an error. Each lost a whole chunk while its message index records stayed,
# and the summary section was damaged (so the log was read by scanning) in a way that
# also hid the loss from the statistics check. Now: a damaged log.
LOST_CHUNK = "does not match the chunk before it: a chunk is missing or damaged"
CAMPAIGN_FINDS: dict[str, tuple[str, list[Op]]] = {
    # a chunk dropped, another one duplicated: the message count matched the statistics
    "case_1576": ("ros1", [("drop", 0.09276775032228224, 0.5491680798936374),
                           ("dup", 0.3815833543106103, 0.7504501453742364)]),
    # a chunk swapped into the summary section, then the file cut inside it
    "case_1681": ("ros1", [("swap", 0.5030221512899484, 0.6838879971756003),
                           ("swap", 0.2522542170792229, 0.2862279735967135),
                           ("truncate", 0.9514353205447378)]),
    # a chunk dropped, then bytes overwritten in the summary (its statistics unreadable)
    "case_8017": ("ros1", [("drop", 0.2514611692325093, 0.36871481249587845),
                           ("bytes", 0.9448333709213375, b"\x93\xfd\x86\x8f^\xa0U")]),
    # a chunk dropped, another duplicated, bytes of the log spliced into its summary
    "case_8737": ("ros2", [("drop", 0.490803794992698, 0.04049680705072023),
                           ("dup", 0.6248960443539808, 0.3043923955142447),
                           ("splice", False, 0.587430386353072, 418, 0.9429648779292434)]),
}


@pytest.mark.parametrize("name", CAMPAIGN_FINDS)
def test_campaign_finds_are_damage_not_silent_loss(bases: list[Base], assessor: Any,
                                                   tmp_path: Path, name: str) -> None:
    base_name, ops = CAMPAIGN_FINDS[name]
    by_name = {b.name: b for b in bases}
    base = by_name[base_name]
    donor = bases[(bases.index(base) + 1) % len(bases)]
    path = tmp_path / "case.mcap"
    path.write_bytes(mutate(base.data, ops, donor.data))
    with pytest.raises(TruncatedLogError, match=LOST_CHUNK):
        read_log(path)
    assert run_case(path, base, assessor)[0] == "recovered"


def without_message_indexes(data: bytes) -> bytes:
    """The log with its (optional) message index records cut out."""
    records = record_spans(data)
    kept = [data[a:b] for a, b in records if data[a] != 0x07]
    return data[:8] + b"".join(kept) + data[records[-1][1]:]


def test_without_message_indexes_a_lost_chunk_still_shows(bases: list[Base],
                                                          tmp_path: Path) -> None:
    """The checks behind the message index one: a byte-for-byte repeated chunk is not
    counted (so it cannot make up for a lost one in the statistics), and a chunk
    cut inside the summary section is damage of the data."""
    base = next(b for b in bases if b.name == "ros1")
    plain = without_message_indexes(base.data)
    path = tmp_path / "plain.mcap"
    path.write_bytes(plain)
    streams = read_log(path)  # no message indexes, offsets off: read whole by scanning
    np.testing.assert_array_equal(streams.wrench.values, base.wrench)
    records = record_spans(plain)
    chunks = [i for i, (a, _) in enumerate(records) if plain[a] == 0x06]
    n = len(records)
    dropped_and_repeated = mutate(plain, [("drop", (chunks[2] + 0.5) / n, 0.0),
                                          ("dup", (chunks[5] - 1 + 0.5) / (n - 1), 0.0)], b"")
    path.write_bytes(dropped_and_repeated)
    with pytest.raises(TruncatedLogError, match="the data section holds .* of the 601 messages "
                                                "its statistics list"):
        read_log(path)
    data_end = next(i for i, (a, _) in enumerate(records) if plain[a] == 0x0F)
    (a, b), (c, d) = records[chunks[-1]], records[data_end + 2]
    moved = plain[:a] + plain[c:d] + plain[b:c] + plain[a:b] + plain[d:]
    start = a + (d - c) + (c - b)  # where the chunk now sits, past the data end record
    path.write_bytes(moved[:start + (b - a) // 2])
    with pytest.raises(TruncatedLogError, match="a message follows the data end record"):
        read_log(path)


def test_a_repeated_chunk_alone_is_ignored_and_noted(bases: list[Base], tmp_path: Path) -> None:
    base = next(b for b in bases if b.name == "ros1")
    records = record_spans(base.data)
    chunk = next(i for i, (a, _) in enumerate(records) if base.data[a] == 0x06)
    path = tmp_path / "repeated.mcap"
    path.write_bytes(mutate(base.data, [("dup", (chunk + 0.5) / len(records), 0.0)], b""))
    streams = read_log(path)
    np.testing.assert_array_equal(streams.wrench.values, base.wrench)
    np.testing.assert_array_equal(streams.pose.values, base.pose)
    assert "1 chunk(s) repeat an earlier chunk byte for byte; the copies were ignored" in \
        streams.warnings
