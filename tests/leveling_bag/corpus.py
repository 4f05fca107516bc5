"""The corruption corpus: damaged variants of small bags, and an independent count of what
in them is still readable.

`make_variants` writes 100+ variants of three small bags (zstd, uncompressed, lz4; ~40
chunks each): cut-off files, flipped and zeroed bytes in chunk data, chunk headers, message
indexes, schemas and channels, the summary, the footer and the magic; a cut-off file with
an earlier bad chunk; compression errors; bad timestamps; garbled or missing
metadata.yaml; non-MCAP files and empty directories.

`intact_messages` is the reference: written here from the MCAP specification, not with the
library's code. It tries every byte offset that could start a chunk record, keeps the
chunks whose uncompressed CRC holds, and counts their messages whose channel is declared
by some channel record (at any offset) that parses and names a schema record that parses.
"""

from __future__ import annotations

import random
import shutil
import struct
import zlib
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

DURATION_S = 4.0
T0_NS = 1_735_689_600 * 10**9
_HOURS_4_9_NS = int(4.9 * 3600 * 1e9)
REPORT: list[str] = []  # lines for the terminal summary (conftest.py), e.g. the corpus counts


@dataclass(frozen=True)
class Variant:
    """One damaged (or intact control) bag: a name saying what was done, and its path."""

    name: str
    path: Path
    kind: str


# ---------------------------------------------------------------------------- base bags
class _Cdr:
    """Little-endian CDR with the alignment rules of ROS 2 (deterministic bytes, unlike
    rclpy's serialize_message, whose buffer can end in uninitialised bytes)."""

    def __init__(self) -> None:
        self.body = bytearray()

    def _align(self, n: int) -> None:
        self.body += bytes(-len(self.body) % n)

    def u32(self, *values: int) -> _Cdr:
        for v in values:
            self._align(4)
            self.body += struct.pack("<I", v)
        return self

    def f64(self, *values: float) -> _Cdr:
        for v in values:
            self._align(8)
            self.body += struct.pack("<d", v)
        return self

    def string(self, text: str) -> _Cdr:
        data = text.encode() + b"\x00"
        self.u32(len(data))
        self.body += data
        return self

    def header(self, t_ns: int, frame: str = "") -> _Cdr:
        return self.u32(*divmod(t_ns, 10**9)).string(frame)

    def f64_seq(self, values: list[float]) -> _Cdr:
        return self.u32(len(values)).f64(*values)

    def bytes(self) -> bytes:
        return b"\x00\x01\x00\x00" + bytes(self.body)


def _messages(jitter: dict[int, int] | None = None) -> list[tuple[str, int, bytes]]:
    """(topic, log time, CDR) of a 4 s rig run: 100 Hz angle and joints, 10 Hz commands.

    Every message's bytes are unique (values carry the index), so a delivered message can be
    traced to the chunk it came from. ``jitter``: message number -> log-time shift (ns).
    """
    out = []
    for i in range(int(DURATION_S * 100)):
        t_ns = T0_NS + i * 10_000_000
        theta = (0.02 * (1 + i % 37) / 37, -0.01 * (i % 11) / 11, 0.0)
        out.append(("/rig/inclination", t_ns, _Cdr().header(t_ns, "payload").f64(*theta).bytes()))
        joints = _Cdr().header(t_ns).u32(2).string("unit_x").string("unit_y")
        joints.f64_seq([1e-5 * i, -2e-5 * i]).f64_seq([0.0, 0.0]).f64_seq([0.0, 0.0])
        out.append(("/rig/joint_states", t_ns + 2_000_000, joints.bytes()))
        if i % 10 == 0:
            cmd = _Cdr().u32(0, 0).f64_seq([1e-5 * i + 1e-4, -2e-5 * i])  # no dims, offset 0
            out.append(("/rig/position_commands", t_ns + 5_000_000, cmd.bytes()))
    for n, shift in (jitter or {}).items():
        topic, t_ns, data = out[n]
        out[n] = (topic, t_ns + shift, data)
    return out


TYPES = {
    "/rig/inclination": "geometry_msgs/msg/Vector3Stamped",
    "/rig/joint_states": "sensor_msgs/msg/JointState",
    "/rig/position_commands": "std_msgs/msg/Float64MultiArray",
}


def write_base(
    path: Path, compression: str, jitter: dict[int, int] | None = None, max_bag_size: int = 0
) -> Path:
    """A bag directory at ``path`` in chunks of 0.1 s (about 40 chunks), split when asked."""
    from rclpy.qos import QoSProfile

    from leveling_bag import schema
    from leveling_bag.topic import Topic
    from leveling_bag.writer import BagWriter

    reliable = schema.qos_dict(QoSProfile(depth=10))
    with BagWriter(
        path, compression=compression, chunk_interval_s=0.1, max_bag_size=max_bag_size
    ) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(Topic(topic, type_name, (reliable,), schema.type_hash(type_name)))
        for topic, t_ns, data in _messages(jitter):
            writer.write(topic, data, t_ns, t_ns)
    return path


# ---------------------------------------------------------------------------- file layout
@dataclass
class Layout:
    """Where the records of an intact MCAP file are (walked record by record, per the spec)."""

    size: int
    chunks: list[tuple[int, int, int]]  # (record start, data start, record end)
    indexes: list[tuple[int, int]]  # message index records (start, end)
    definitions: list[tuple[int, int]]  # schema and channel records of the data section
    header: tuple[int, int]
    summary_start: int
    footer: int


def layout(data: bytes) -> Layout:
    """The record layout of an intact file."""
    chunks, indexes, definitions = [], [], []
    pos, header, summary_start = 8, (0, 0), 0
    while pos < len(data) - 8:
        op = data[pos]
        end = pos + 9 + int.from_bytes(data[pos + 1 : pos + 9], "little")
        if op == 0x01:
            header = (pos, end)
        elif op == 0x06:
            clen = int.from_bytes(data[pos + 37 : pos + 41], "little")
            chunks.append((pos, pos + 49 + clen, end))
        elif op == 0x07:
            indexes.append((pos, end))
        elif op in (0x03, 0x04) and not summary_start:
            definitions.append((pos, end))
        elif op == 0x0F:
            summary_start = end
        elif op == 0x02:
            return Layout(len(data), chunks, indexes, definitions, header, summary_start, pos)
        pos = end
    raise AssertionError("no footer: not an intact file")


# ---------------------------------------------------------------------------- the reference
def _u(data: bytes, at: int, n: int) -> int:
    return int.from_bytes(data[at : at + n], "little")


def _text_fields(data: bytes, at: int, end: int, count: int) -> int | None:
    """Skip ``count`` length-prefixed strings from ``at``; where they end (None: they do not fit)."""
    for _ in range(count):
        if at + 4 > end:
            return None
        at += 4 + _u(data, at, 4)
    return at if at <= end else None


def _declared(data: bytes) -> tuple[set[int], dict[int, int]]:
    """Schema ids and channel id -> schema id of every record that parses, at any offset."""
    schemas, channels = set(), {}
    for op in (3, 4):
        at = data.find(bytes([op]))
        while at >= 0:
            end = at + 9 + _u(data, at + 1, 8)
            if end <= len(data):
                if op == 3:
                    fields_end = _text_fields(data, at + 11, end, 2)
                    if fields_end and fields_end + 4 + _u(data, fields_end, 4) == end:
                        schemas.add(_u(data, at + 9, 2))
                else:
                    fields_end = _text_fields(data, at + 13, end, 2)
                    if fields_end and fields_end + 4 + _u(data, fields_end, 4) == end:
                        channels.setdefault(_u(data, at + 9, 2), _u(data, at + 11, 2))
            at = data.find(bytes([op]), at + 1)
    return schemas, channels


def _decompress(name: bytes, payload: bytes, size: int) -> bytes | None:
    try:
        if name == b"":
            return payload
        if name == b"zstd":
            import zstandard

            return zstandard.ZstdDecompressor().decompress(payload, max_output_size=size)
        if name == b"lz4":
            import lz4.frame

            return lz4.frame.decompress(payload)
    except Exception:
        return None
    return None


def _chunk_messages(data: bytes, at: int) -> list[tuple[int, int, bytes]] | None:
    """(channel, log time, payload) of a chunk record at ``at`` whose CRC holds, else None."""
    end = at + 9 + _u(data, at + 1, 8)
    if end > len(data) or at + 41 > end:
        return None
    size, crc, clen = _u(data, at + 25, 8), _u(data, at + 33, 4), _u(data, at + 37, 4)
    if at + 49 + clen > end or at + 49 + clen + _u(data, at + 41 + clen, 8) != end or crc == 0:
        return None
    records = _decompress(data[at + 41 : at + 41 + clen], data[at + 49 + clen : end], size)
    if records is None or len(records) != size or zlib.crc32(records) != crc:
        return None
    found, pos = [], 0
    while pos < len(records):
        if pos + 9 > len(records):
            return None
        op, stop = records[pos], pos + 9 + _u(records, pos + 1, 8)
        if stop > len(records):
            return None
        if op == 0x05:
            found.append(
                (_u(records, pos + 9, 2), _u(records, pos + 15, 8), records[pos + 31 : stop])
            )
        pos = stop
    return found


def intact_messages(target: Path) -> Counter[tuple[int, bytes]]:
    """(log time, payload) of every message readable in ``target`` (a file or a directory)."""
    files = (
        [target] if target.is_file() else sorted(target.glob("*.mcap")) if target.is_dir() else []
    )
    found: Counter[tuple[int, bytes]] = Counter()
    for path in files:
        data = path.read_bytes()
        schemas, channels = _declared(data)
        at = data.find(b"\x06")
        while at >= 0:
            messages = _chunk_messages(data, at)
            for channel, log_ns, payload in messages or ():
                if channels.get(channel) in schemas:
                    found[(log_ns, payload)] += 1
            at = data.find(b"\x06", at + 1)
    return found


# ---------------------------------------------------------------------------- the variants
def _flip(data: bytearray, rng: random.Random, lo: int, hi: int, n: int = 1) -> None:
    for _ in range(n):
        data[rng.randrange(lo, hi)] ^= rng.randrange(1, 256)


def _zero(data: bytearray, rng: random.Random, lo: int, hi: int) -> None:
    start = rng.randrange(lo, max(lo + 1, hi - 16))
    stop = min(hi, start + rng.randrange(16, 200))
    data[start:stop] = bytes(stop - start)


class _Maker:
    def __init__(self, root: Path) -> None:
        self.root = root
        self.variants: list[Variant] = []

    def bag(self, name: str, kind: str, base: Path, data: bytes) -> None:
        """A copy of the bag directory ``base`` with its .mcap replaced by ``data``."""
        target = self.root / name
        shutil.copytree(base, target)
        (target / f"{base.name}_0.mcap").write_bytes(bytes(data))
        self.variants.append(Variant(name, target, kind))

    def file(self, name: str, kind: str, data: bytes) -> None:
        target = self.root / f"{name}.mcap"
        target.write_bytes(bytes(data))
        self.variants.append(Variant(name, target, kind))


def _damaged_copies(make: _Maker, rng: random.Random, base: Path, share: float) -> None:
    """Variants of one base bag: every kind of damage, ``share`` of the full count."""
    original = (base / f"{base.name}_0.mcap").read_bytes()
    lay = layout(original)
    tag = base.name

    def variants(kind: str, count: float, damage: Callable[[bytearray], None]) -> None:
        for i in range(max(1, round(count * share))):
            data = bytearray(original)
            damage(data)
            make.bag(f"{tag}_{kind}_{i}", kind, base, data)

    def chunk(data_only: bool = True) -> tuple[int, int]:
        start, data_start, end = rng.choice(lay.chunks)
        return (data_start, end) if data_only else (start, data_start)

    variants("truncated", 12, lambda d: d.__delitem__(slice(rng.randrange(9, lay.size), None)))
    variants("chunk_flip", 8, lambda d: _flip(d, rng, *chunk()))
    variants("chunk_zeroed", 5, lambda d: _zero(d, rng, *chunk()))
    variants("chunk_header_flip", 4, lambda d: _flip(d, rng, *chunk(data_only=False)))
    variants("message_index_flip", 2, lambda d: _flip(d, rng, *rng.choice(lay.indexes)))
    variants("definition_flip", 2, lambda d: _flip(d, rng, *rng.choice(lay.definitions)))
    variants("summary_flip", 4, lambda d: _flip(d, rng, lay.summary_start, lay.footer))
    variants(
        "summary_zeroed",
        1,
        lambda d: d.__setitem__(
            slice(lay.summary_start, lay.footer), bytes(lay.footer - lay.summary_start)
        ),
    )
    variants("footer_flip", 2, lambda d: _flip(d, rng, lay.footer + 9, lay.size - 8))
    variants("end_magic", 1, lambda d: _flip(d, rng, lay.size - 8, lay.size))
    variants("head_flip", 2, lambda d: _flip(d, rng, 0, lay.header[1]))

    def cut_after_bad_chunk(d: bytearray, bad: int = 1) -> None:
        picks = sorted(rng.sample(range(2, len(lay.chunks) - 8), bad))
        for k in picks:
            _flip(d, rng, lay.chunks[k][1], lay.chunks[k][2])
        cut_from = lay.chunks[picks[-1] + 3][0]
        del d[rng.randrange(cut_from, lay.summary_start) :]

    variants("cut_after_bad_chunk", 5, cut_after_bad_chunk)
    variants("cut_after_two_bad_chunks", 2, lambda d: cut_after_bad_chunk(d, 2))
    variants("controls", 1, lambda d: None)


def make_variants(root: Path, seed: int = 10) -> list[Variant]:
    """Write the corpus under ``root``; the variants, each named by what was done to it."""
    rng = random.Random(seed)
    bases = root / "bases"
    zstd = write_base(bases / "zbag", "zstd")
    plain = write_base(bases / "pbag", "")
    lz4 = write_base(bases / "lbag", "lz4")
    make = _Maker(root)
    for base, share in ((zstd, 1.0), (plain, 0.7)):  # zstd gets the most variants
        _damaged_copies(make, rng, base, share)
    # Compression errors: a zstd frame's magic, a codec name nobody knows.
    original = (zstd / "zbag_0.mcap").read_bytes()
    lay = layout(original)
    for i in range(2):
        data = bytearray(original)
        _, data_start, _ = rng.choice(lay.chunks)
        _flip(data, rng, data_start, data_start + 4)
        make.bag(f"zbag_zstd_frame_{i}", "compression", zstd, data)
    data = bytearray(original)
    start, _, _ = lay.chunks[5]
    data[start + 41 : start + 45] = b"zstx"
    make.bag("zbag_unknown_codec", "compression", zstd, data)
    # lz4 as a bare .mcap file.
    original = (lz4 / "lbag_0.mcap").read_bytes()
    lay = layout(original)
    make.file("lbag_control", "controls", original)
    for i in range(2):
        data = bytearray(original)
        _flip(data, rng, *rng.choice(lay.chunks)[1:])
        make.file(f"lbag_chunk_flip_{i}", "chunk_flip", data)
        make.file(f"lbag_truncated_{i}", "truncated", original[: rng.randrange(9, lay.size)])
    # A bag split in three files: the last cut off (a kill), a chunk of the first damaged.
    for name in ("split_cut", "split_flip"):
        base = write_base(root / name, "zstd", max_bag_size=25_000)
        files = sorted(base.glob("*.mcap"))
        data = bytearray(files[0 if name == "split_flip" else -1].read_bytes())
        if name == "split_cut":
            del data[rng.randrange(9, len(data)) :]
        else:
            _flip(data, rng, *rng.choice(layout(bytes(data)).chunks)[1:])
        files[0 if name == "split_flip" else -1].write_bytes(bytes(data))
        make.variants.append(Variant(name, base, "split"))
    # Bad timestamps: 4.9 h ahead, 4.9 h back, a chunk that overlaps its neighbours in time.
    for name, jitter in (
        ("ahead", {500: _HOURS_4_9_NS}),
        ("back", {300: -_HOURS_4_9_NS}),
        ("overlap", {700: -1_500_000_000}),
    ):
        base = write_base(bases / f"t{name}", "zstd", jitter)
        make.variants.append(Variant(f"timestamp_{name}", base, "timestamps"))
    # metadata.yaml: garbled, binary, cut, missing, naming a missing file, another storage.
    meta_text = (zstd / "metadata.yaml").read_text()
    for name, text in (
        ("garbled", meta_text.replace(":", " ", 7)[:-40] + "\n  - [unclosed"),
        ("binary", "\x00\xff\xfe garbage \x89PNG"),
        ("cut", meta_text[: len(meta_text) // 2]),
        ("missing_file", meta_text.replace("zbag_0.mcap", "zbag_9.mcap")),
        ("sqlite", meta_text.replace("storage_identifier: mcap", "storage_identifier: sqlite3")),
    ):
        target = root / f"meta_{name}"
        shutil.copytree(zstd, target)
        (target / "metadata.yaml").write_bytes(text.encode("latin-1"))
        make.variants.append(Variant(f"meta_{name}", target, "metadata"))
    target = root / "meta_none"
    shutil.copytree(zstd, target)
    (target / "metadata.yaml").unlink()
    make.variants.append(Variant("meta_none", target, "metadata"))
    # Not MCAP at all, and directories that are no bag.
    make.file("text", "not_mcap", b"just some notes\n")
    make.file("empty_file", "not_mcap", b"")
    make.file("random_bytes", "not_mcap", rng.randbytes(5000))
    make.file("png", "not_mcap", b"\x89PNG\r\n\x1a\n" + rng.randbytes(300))
    make.file("magic_only", "not_mcap", b"\x89MCAP0\r\n")
    (root / "empty_dir").mkdir()
    make.variants.append(Variant("empty_dir", root / "empty_dir", "not_a_bag"))
    (root / "only_metadata").mkdir()
    (root / "only_metadata" / "metadata.yaml").write_text(meta_text)
    make.variants.append(Variant("only_metadata", root / "only_metadata", "not_a_bag"))
    make.variants.append(Variant("nowhere", root / "nowhere", "not_a_bag"))
    return make.variants
