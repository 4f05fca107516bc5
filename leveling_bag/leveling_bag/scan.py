"""MCAP records read from bytes and checked: chunks with their CRCs, and a scan past damage.

Why our own parsing rather than the `mcap` package's readers: those trust what they read
(no chunk CRC unless asked, exceptions of many kinds on damage, a global log-time heap),
and the stream reader stops at the first bad record. Here a chunk is either delivered whole
with its CRC holding or reported as a `ChunkDamage`; `scan` walks a whole file and picks
up again at the next record that proves itself valid (a chunk whose CRC holds, a schema
or channel that parses exactly), which is what recovery needs.

Record layout (MCAP spec): opcode u8, content length u64, content. A chunk's content is
message_start_time u64, message_end_time u64, uncompressed_size u64, uncompressed_crc u32
(0: not computed), compression string (u32 length + UTF-8), records (u64 length + bytes).
"""

from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass, field
from typing import Any

from mcap.records import Channel, Schema

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = range(0x01, 0x07)
OP_MESSAGE_INDEX, OP_DATA_END = 0x07, 0x0F
KNOWN_OPCODES = frozenset(range(0x01, 0x10))
RECORD = struct.Struct("<BQ")  # opcode, length: the head of every record
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_RESYNC = re.compile(b"[\x03\x04\x06]")  # where a scan may pick up again: schema, channel, chunk
MAX_CHUNK_BYTES = 1 << 31  # an uncompressed size beyond this is damage, not data


class ChunkDamage(Exception):
    """A chunk that must not be used; the message says why (CRC, compression, structure)."""


@dataclass(frozen=True)
class ChunkHead:
    """A chunk record's fixed fields and where its compressed records lie in the buffer."""

    offset: int
    end: int  # offset just past the record
    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    data_start: int
    data_end: int


def chunk_head(buf: Any, offset: int) -> ChunkHead:
    """Parse the chunk record at ``offset`` of ``buf`` (bytes or mmap).

    Raises:
        ChunkDamage: No chunk record there, or its fields do not fit together.
    """
    size = len(buf)
    if offset + 9 + 32 > size:
        raise ChunkDamage("is cut off")
    op, length = RECORD.unpack_from(buf, offset)
    if op != OP_CHUNK:
        raise ChunkDamage(f"is not a chunk record (opcode {op:#04x})")
    end = offset + 9 + length
    if end > size:
        raise ChunkDamage("is cut off")
    start_ns, end_ns, usize, crc = _CHUNK_HEAD.unpack_from(buf, offset + 9)
    (clen,) = _U32.unpack_from(buf, offset + 37)
    if clen > 16 or offset + 41 + clen + 8 > end:
        raise ChunkDamage("has a garbled header")
    try:
        compression = bytes(buf[offset + 41 : offset + 41 + clen]).decode()
    except UnicodeDecodeError:
        raise ChunkDamage("has a garbled compression name") from None
    (rlen,) = _U64.unpack_from(buf, offset + 41 + clen)
    data_start = offset + 49 + clen
    if data_start + rlen != end or usize > MAX_CHUNK_BYTES:
        raise ChunkDamage("has a garbled header")
    return ChunkHead(offset, end, start_ns, end_ns, usize, crc, compression, data_start, end)


def chunk_records(buf: Any, head: ChunkHead) -> bytes:
    """The chunk's records, decompressed and CRC-checked.

    Raises:
        ChunkDamage: Unknown compression, data that do not decompress, wrong size or CRC.
    """
    data = bytes(buf[head.data_start : head.data_end])
    try:
        if head.compression == "":
            records = data
        elif head.compression == "zstd":
            import zstandard

            records = zstandard.ZstdDecompressor().decompress(
                data, max_output_size=head.uncompressed_size
            )
        elif head.compression == "lz4":
            records = _lz4_records(data, head.uncompressed_size)
        else:
            raise ChunkDamage(f"has unknown compression {head.compression!r}")
    except ChunkDamage:
        raise
    except Exception as exc:  # each codec has its own error types; all mean the same here
        raise ChunkDamage(f"does not decompress ({head.compression}: {exc})") from None
    if len(records) != head.uncompressed_size:
        raise ChunkDamage(f"decompresses to {len(records)} bytes, not {head.uncompressed_size}")
    if head.crc and zlib.crc32(records) != head.crc:
        raise ChunkDamage("fails its CRC")
    return records


def _lz4_records(data: bytes, size: int) -> bytes:
    """One lz4 frame decompressed to at most ``size`` bytes (a damaged frame or size field
    must not make a reader allocate what the frame claims).

    Raises:
        ChunkDamage: The frame holds more than ``size`` bytes, is cut short, or is followed
            by other bytes.
    """
    import lz4.frame

    decompressor = lz4.frame.LZ4FrameDecompressor()
    records: bytes = decompressor.decompress(data, max_length=size)
    if not decompressor.eof:
        more = not decompressor.needs_input  # stopped at the bound with output to come
        raise ChunkDamage(f"decompresses to more than {size} bytes" if more else "is cut short")
    if decompressor.unused_data:
        raise ChunkDamage(f"has {len(decompressor.unused_data)} bytes after its lz4 frame")
    return records


def chunk_messages(
    records: bytes, channels: frozenset[int] | None = None
) -> list[tuple[int, int, int, bytes]]:
    """(log time, publish time, channel id, data) of the chunk's messages, in record order.

    Args:
        records: A chunk's decompressed records.
        channels: Only messages of these channel ids (all when None).

    Raises:
        ChunkDamage: A record runs past the end of the chunk or a message is too short.
    """
    out = []
    pos, size = 0, len(records)
    unpack_record, unpack_message = RECORD.unpack_from, _MESSAGE.unpack_from
    while pos < size:
        if pos + 9 > size:
            raise ChunkDamage("holds a truncated record")
        op, length = unpack_record(records, pos)
        end = pos + 9 + length
        if end > size:
            raise ChunkDamage("holds a record longer than the chunk")
        if op == OP_MESSAGE:
            if length < 22:
                raise ChunkDamage("holds a message record too short for its fields")
            _, _, channel, _, log_ns, pub_ns = unpack_message(records, pos)
            if channels is None or channel in channels:
                out.append((log_ns, pub_ns, channel, records[pos + 31 : end]))
        pos = end
    return out


def message_index_count(buf: Any, offset: int, limit: int) -> int | None:
    """Entries of the message index record at ``offset`` (None if there is none that parses)."""
    if offset + 15 > min(limit, len(buf)):
        return None
    op, length = RECORD.unpack_from(buf, offset)
    if op != OP_MESSAGE_INDEX or offset + 9 + length > len(buf) or length < 6:
        return None
    nbytes: int = _U32.unpack_from(buf, offset + 11)[0]
    if nbytes + 6 != length or nbytes % 16:
        return None
    return nbytes // 16


# ---------------------------------------------------------------------------- whole-file scan
@dataclass
class ScanResult:
    """What a scan of a whole file found."""

    header_profile: str | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    # In file order: (OP_CHUNK, its messages) for an intact chunk, (OP_MESSAGE, [message])
    # for a message outside chunks; a message is (log ns, publish ns, channel id, data).
    data: list[tuple[int, list[tuple[int, int, int, bytes]]]] = field(default_factory=list)
    compression: str | None = None  # of the first intact chunk
    chunks_kept: int = 0
    chunks_damaged: int = 0
    lost_by_channel: dict[int, int] = field(default_factory=dict)  # from damaged chunks' indexes
    bytes_unreadable: int = 0
    damage: list[str] = field(default_factory=list)  # one phrase per damaged span
    summary_intact: bool = False


def _string(buf: Any, pos: int, end: int) -> tuple[str, int]:
    if pos + 4 > end:
        raise ValueError("string past the record")
    (n,) = _U32.unpack_from(buf, pos)
    if pos + 4 + n > end:
        raise ValueError("string past the record")
    return bytes(buf[pos + 4 : pos + 4 + n]).decode(), pos + 4 + n


def _schema(buf: Any, pos: int, end: int) -> Schema:
    if pos + 2 > end:
        raise ValueError("short schema")
    (sid,) = _U16.unpack_from(buf, pos)
    name, pos = _string(buf, pos + 2, end)
    encoding, pos = _string(buf, pos, end)
    if pos + 4 > end:
        raise ValueError("short schema")
    (n,) = _U32.unpack_from(buf, pos)
    if pos + 4 + n != end or sid == 0 or not name:
        raise ValueError("schema fields do not fill the record")
    return Schema(id=sid, name=name, encoding=encoding, data=bytes(buf[pos + 4 : end]))


def _channel(buf: Any, pos: int, end: int) -> Channel:
    if pos + 4 > end:
        raise ValueError("short channel")
    cid, sid = struct.unpack_from("<HH", buf, pos)
    topic, pos = _string(buf, pos + 4, end)
    encoding, pos = _string(buf, pos, end)
    if pos + 4 > end:
        raise ValueError("short channel")
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n != end or not topic:
        raise ValueError("channel fields do not fill the record")
    metadata = {}
    while pos < end:
        key, pos = _string(buf, pos, end)
        metadata[key], pos = _string(buf, pos, end)
    return Channel(id=cid, topic=topic, message_encoding=encoding, schema_id=sid, metadata=metadata)


class _Scan:
    """One pass over a file's records; see `scan`."""

    def __init__(self, buf: Any) -> None:
        self.buf = buf
        self.size = len(buf)
        self.result = ScanResult()
        self.summary_schemas: dict[int, Schema] = {}
        self.summary_channels: dict[int, Channel] = {}
        self.in_summary = False
        self.after_damaged_chunk = False

    def run(self, start: int) -> ScanResult:
        pos = start
        while pos < self.size:
            end = self._record(pos)
            if end is None:
                end = self._resync(pos + 1)
                self.result.bytes_unreadable += end - pos
                what = "cut off" if end >= self.size else f"unreadable up to byte {end}"
                self.result.damage.append(f"bytes {pos}..{end} {what}")
                self.after_damaged_chunk = False
            pos = end
        r = self.result
        # The summary's copies are CRC-checked (when `summary_intact`): they win.
        if r.summary_intact:
            r.schemas.update(self.summary_schemas)
            r.channels.update(self.summary_channels)
        else:
            for sid, sch in self.summary_schemas.items():
                r.schemas.setdefault(sid, sch)
            for cid, ch in self.summary_channels.items():
                r.channels.setdefault(cid, ch)
        return r

    def _resync(self, pos: int) -> int:
        """The offset of the next record that proves itself valid (or the end of the file)."""
        while (match := _RESYNC.search(self.buf, pos)) is not None:
            at = match.start()
            if self._proves_itself(at):
                return at
            pos = at + 1
        return self.size

    def _proves_itself(self, pos: int) -> bool:
        """Whether a record to pick up again at starts at ``pos``: a chunk whose CRC holds,
        or a schema or channel that parses exactly (nothing is taken in here)."""
        buf = self.buf
        if pos + 9 > self.size:
            return False
        op, length = RECORD.unpack_from(buf, pos)
        end = pos + 9 + length
        try:
            if op == OP_CHUNK:
                chunk_messages(chunk_records(buf, chunk_head(buf, pos)), frozenset())
            elif op == OP_SCHEMA and end <= self.size:
                _schema(buf, pos + 9, end)
            elif op == OP_CHANNEL and end <= self.size:
                _channel(buf, pos + 9, end)
            else:
                return False
        except (ChunkDamage, ValueError, UnicodeDecodeError, struct.error):
            return False
        return True

    def _record(self, pos: int) -> int | None:
        """Take the record at ``pos`` in; its end offset, or None when it is not valid there."""
        buf, r = self.buf, self.result
        if pos + 9 > self.size:
            return None
        op, length = RECORD.unpack_from(buf, pos)
        end: int = pos + 9 + length
        if op not in KNOWN_OPCODES or end > self.size:
            return None
        if op == OP_CHUNK:
            return self._chunk(pos)
        if op == OP_MESSAGE_INDEX:
            count = message_index_count(buf, pos, end)
            if count is None:
                return None
            if self.after_damaged_chunk:
                (cid,) = _U16.unpack_from(buf, pos + 9)
                r.lost_by_channel[cid] = r.lost_by_channel.get(cid, 0) + count
            return end
        self.after_damaged_chunk = False
        try:
            if op == OP_SCHEMA:
                sch = _schema(buf, pos + 9, end)
                target = self.summary_schemas if self.in_summary else r.schemas
                target.setdefault(sch.id, sch)
            elif op == OP_CHANNEL:
                ch = _channel(buf, pos + 9, end)
                channels = self.summary_channels if self.in_summary else r.channels
                channels.setdefault(ch.id, ch)
            elif op == OP_HEADER:
                r.header_profile, _ = _string(buf, pos + 9, end)
            elif op == OP_MESSAGE:
                if length < 22:
                    return None
                _, _, cid, _, log_ns, pub_ns = _MESSAGE.unpack_from(buf, pos)
                r.data.append((OP_MESSAGE, [(log_ns, pub_ns, cid, bytes(buf[pos + 31 : end]))]))
            elif op == OP_DATA_END:
                self.in_summary = True
            elif op == OP_FOOTER:
                if length != 20:
                    return None
                r.summary_intact = self._summary_crc_holds(pos)
        except (ValueError, UnicodeDecodeError, struct.error):
            return None
        return end

    def _chunk(self, pos: int) -> int | None:
        r = self.result
        try:
            head = chunk_head(self.buf, pos)
        except ChunkDamage:
            return None
        try:
            messages = chunk_messages(chunk_records(self.buf, head))
        except ChunkDamage as exc:
            # The record's frame holds (its length fits its fields): skip exactly it, and
            # count what the message indexes after it say it held.
            r.chunks_damaged += 1
            r.bytes_unreadable += head.end - pos
            r.damage.append(f"chunk at byte {pos} {exc}")
            self.after_damaged_chunk = True
            return head.end
        self.after_damaged_chunk = False
        r.chunks_kept += 1
        if r.compression is None:
            r.compression = head.compression
        r.data.append((OP_CHUNK, messages))
        return head.end

    def _summary_crc_holds(self, footer_pos: int) -> bool:
        footer: tuple[int, int, int] = struct.unpack_from("<QQI", self.buf, footer_pos + 9)
        summary_start, _, crc = footer
        if not summary_start or crc == 0 or summary_start > footer_pos:
            return False
        return zlib.crc32(self.buf[summary_start : footer_pos + 9 + 16]) == crc


def scan(buf: Any, start: int = 8) -> ScanResult:
    """Every readable record of a whole MCAP file, past any damage.

    Chunks whose CRC holds are kept with their messages; a damaged chunk is skipped whole
    and the message indexes after it say what it held; unreadable bytes are skipped up to
    the next record that proves itself (`_resync`). Schemas and channels come from the data
    section and the summary (the summary's copies win when its CRC holds).
    """
    return _Scan(buf).run(start)
