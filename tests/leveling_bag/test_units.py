"""Small pure pieces: QoS adaptation rule, header stamp from CDR, topic selection, arguments."""

from __future__ import annotations

import argparse
import struct
from types import SimpleNamespace
from typing import Any

import pytest

from leveling_bag import play, record
from leveling_bag.record import Recorder, adapted_qos


def _offered(reliability: str, durability: str) -> SimpleNamespace:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    return SimpleNamespace(
        reliability=ReliabilityPolicy[reliability], durability=DurabilityPolicy[durability]
    )


@pytest.mark.parametrize(
    ("offers", "expected"),
    [
        ([("RELIABLE", "VOLATILE")], ("RELIABLE", "VOLATILE")),
        ([("BEST_EFFORT", "VOLATILE")], ("BEST_EFFORT", "VOLATILE")),
        ([("RELIABLE", "VOLATILE"), ("BEST_EFFORT", "VOLATILE")], ("BEST_EFFORT", "VOLATILE")),
        ([("RELIABLE", "TRANSIENT_LOCAL")], ("RELIABLE", "TRANSIENT_LOCAL")),
        ([("RELIABLE", "TRANSIENT_LOCAL"), ("RELIABLE", "VOLATILE")], ("RELIABLE", "VOLATILE")),
    ],
)
def test_adapted_qos(offers: list[tuple[str, str]], expected: tuple[str, str]) -> None:
    qos = adapted_qos([_offered(*o) for o in offers], depth=7)
    assert (qos.reliability.name, qos.durability.name, qos.depth) == (*expected, 7)


def test_header_stamp_from_cdr_both_byte_orders() -> None:
    little = b"\x00\x01\x00\x00" + struct.pack("<iI", 12, 345) + b"\x00" * 8
    big = b"\x00\x00\x00\x00" + struct.pack(">iI", 12, 345) + b"\x00" * 8
    assert record._stamp_ns(little) == record._stamp_ns(big) == 12_000_000_345
    assert record._stamp_ns(b"\x00\x01\x00\x00") == 0


def test_topic_selection() -> None:
    everything = Recorder(None, None, exclude="^/rosout$")  # type: ignore[arg-type]
    assert everything.wanted("/rig/imu") and not everything.wanted("/rosout")
    some = Recorder(None, None, topics=["rig/imu"], regex="^/leveling/")  # type: ignore[arg-type]
    assert some.wanted("/rig/imu") and some.wanted("/leveling/output")
    assert not some.wanted("/rig/inclination")


def test_argument_parsing() -> None:
    assert record._size("500K") == 500 * 1024 and record._size("2G") == 2 * 2**30
    assert record._size("1000") == 1000
    with pytest.raises(argparse.ArgumentTypeError):
        record._size("lots")
    assert play._remap("/a:=/b") == ("/a", "/b")
    with pytest.raises(argparse.ArgumentTypeError):
        play._remap("/a=/b")
    args = play.parser().parse_args(["bag", "--clock"])
    assert args.clock == 100.0


def _lz4_chunk(raw: bytes, declared_size: int, cut: int = 0) -> tuple[bytes, Any]:
    """A buffer holding just one lz4 chunk's data, and its head (no CRC to fall back on)."""
    import lz4.frame

    from leveling_bag.scan import ChunkHead

    data = lz4.frame.compress(raw)
    data = data[: len(data) - cut]
    return data, ChunkHead(0, len(data), 0, 0, declared_size, 0, "lz4", 0, len(data))


def test_lz4_chunk_output_is_bounded_by_its_declared_size() -> None:
    import tracemalloc

    from leveling_bag.scan import ChunkDamage, chunk_records

    raw = bytes(range(256)) * 40
    assert chunk_records(*_lz4_chunk(raw, len(raw))) == raw
    with pytest.raises(ChunkDamage, match="decompresses to"):
        chunk_records(*_lz4_chunk(raw, len(raw) + 1))  # less than declared
    with pytest.raises(ChunkDamage):
        chunk_records(*_lz4_chunk(raw, len(raw), cut=7))  # a frame cut short
    bomb = _lz4_chunk(bytes(64 << 20), 1000)  # 64 MiB of zeros declared as 1000 bytes
    tracemalloc.start()
    try:
        with pytest.raises(ChunkDamage, match="more than 1000 bytes"):
            chunk_records(*bomb)
        peak_bytes = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak_bytes < 4 << 20  # never decompressed whole
