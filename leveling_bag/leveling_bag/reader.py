"""Reading bags: a rosbag2 directory or a single .mcap, raw or decoded.

The API others use (offline replay, tools, tests)::

    with BagReader("bags/run") as bag:
        bag.topics                    # {name: Topic(name, type, offered_qos, type_hash)}
        bag.counts, bag.start_ns, bag.end_ns, bag.message_count
        for m in bag.messages(["/rig/inclination"]):
            m.topic, m.type, m.log_time_ns, m.publish_time_ns, m.data   # raw CDR bytes
        for m, msg in bag.decoded(["/rig/joint_states"]):
            msg.position                  # an ordinary rclpy message object

Every problem with the input (missing, not MCAP, cut off, no schema, wrong profile or
encoding, broken metadata.yaml) is a `BagError` that names the file and what is wrong.
"""

from __future__ import annotations

import heapq
import mmap
import struct
import zlib
from collections.abc import Callable, Collection, Iterator, Sequence
from contextlib import ExitStack
from operator import itemgetter
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, ChunkIndex

from . import schema
from .errors import BagError, OpenClose
from .metadata import FILE_NAME
from .scan import (
    KNOWN_OPCODES,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    RECORD,
    ChunkDamage,
    chunk_head,
    chunk_messages,
    chunk_records,
    message_index_count,
    scan,
)
from .topic import Topic
from .writer import MAGIC, PROFILE

_DAMAGED = (McapError, struct.error, ValueError, EOFError, KeyError, OSError)
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: 10x faster to open a bag


def _load_yaml(text: str) -> Any:
    """``yaml.safe_load`` through libyaml where it is built in."""
    return yaml.load(text, Loader=_YAML_LOADER)


class BagMessage(NamedTuple):
    """One recorded message: its topic and type, times in ns and the raw CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def bag_files(path: Path) -> list[Path]:
    """The .mcap files of a bag (directory or single file), in recording order.

    Raises:
        BagError: The path does not exist, or a directory holds no bag.
    """
    if not path.exists():
        raise BagError(f"{path} does not exist")
    if path.is_file():
        return [path]
    meta = path / FILE_NAME
    if meta.is_file():
        files = [path / Path(p).name for p in metadata_file_paths(meta)]
        if missing := [str(f) for f in files if not f.is_file()]:
            raise BagError(f"{meta} lists files that are missing: {', '.join(missing)}")
        return files
    return mcap_files_in(path)


def metadata_file_paths(meta: Path) -> list[str]:
    """The ``relative_file_paths`` of a rosbag2 metadata.yaml, checked to be an mcap bag.

    Raises:
        BagError: The file cannot be read, is not YAML, or a field has the wrong shape.
    """

    def bad(why: str) -> BagError:
        return BagError(f"{meta}: not a rosbag2 metadata file ({why})")

    try:
        doc = _load_yaml(meta.read_text())
    except UnicodeDecodeError:
        raise bad("not UTF-8 text") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise bad(f"invalid YAML{where}: {getattr(exc, 'problem', None) or exc}") from None
    except OSError as exc:
        raise BagError(f"cannot read {meta}: {exc.strerror}") from None
    if not isinstance(doc, dict) or "rosbag2_bagfile_information" not in doc:
        raise bad("no rosbag2_bagfile_information")
    info = doc["rosbag2_bagfile_information"]
    if not isinstance(info, dict):
        raise bad("rosbag2_bagfile_information is not a mapping")
    storage = info.get("storage_identifier", "mcap")
    if storage != "mcap":
        raise BagError(f"{meta}: storage {storage!r} is not mcap")
    paths = info.get("relative_file_paths")
    if not (isinstance(paths, list) and all(isinstance(p, str) for p in paths)):
        raise bad("relative_file_paths is not a list of file names")
    return paths


def mcap_files_in(directory: Path) -> list[Path]:
    """The .mcap files of a directory in split order (``x_0.mcap``, ``x_1.mcap``, ...).

    Raises:
        BagError: There is none.
    """

    def split_index(path: Path) -> tuple[int, str]:
        stem, _, index = path.stem.rpartition("_")
        return (int(index), stem) if index.isdigit() else (-1, path.stem)

    files = sorted(directory.glob("*.mcap"), key=split_index)
    if not files:
        raise BagError(f"{directory} holds no .mcap file and no {FILE_NAME}: not a bag")
    return files


def check_mcap_ends(path: Path, stream: BinaryIO, bag: Path | None = None) -> None:
    """Check the leading and trailing MCAP magic of an open file (of the bag ``bag``).

    Raises:
        BagError: Not an MCAP file, or one cut off before its footer.
    """
    head = stream.read(len(MAGIC))
    if head != MAGIC:
        raise BagError(f"{path} is not an MCAP file (it starts with {head[:8]!r})")
    size = stream.seek(0, 2)
    stream.seek(size - len(MAGIC))
    if size < 2 * len(MAGIC) or stream.read(len(MAGIC)) != MAGIC:
        raise BagError(
            f"{path} is cut off (no footer: the recorder was killed or lost power); "
            f"run `bag-recover {bag or path}` first"
        )
    stream.seek(0)


def topic_of(path: Path, channel: Channel, schemas: dict[int, Any]) -> Topic:
    """The Topic a rosbag2 channel describes.

    Raises:
        BagError: The channel is not cdr, or its schema is missing or not ros2msg.
    """
    if channel.message_encoding != "cdr":
        raise BagError(f"{path}: topic {channel.topic} is {channel.message_encoding!r}, not cdr")
    sch = schemas.get(channel.schema_id)
    if sch is None:
        raise BagError(f"{path}: topic {channel.topic} has no schema (message type unknown)")
    if sch.encoding != "ros2msg":
        raise BagError(f"{path}: schema {sch.name} is {sch.encoding!r}, not ros2msg")
    try:
        qos = _load_yaml(channel.metadata.get("offered_qos_profiles", "") or "[]") or []
    except yaml.YAMLError:
        raise BagError(f"{path}: topic {channel.topic} has unreadable QoS metadata") from None
    return Topic(channel.topic, sch.name, tuple(qos), channel.metadata.get("topic_type_hash", ""))


class Damage(NamedTuple):
    """A part of a file that fails its check: a chunk (by position and byte offset) or the
    data section as a whole (``chunk`` 0), with what its message indexes say it held."""

    path: Path
    chunk: int  # 1-based position among the file's chunks; 0: the data section
    chunks: int
    offset: int
    why: str
    messages: dict[str, int]

    def __str__(self) -> str:
        where = "data section"
        if self.chunk:
            where = f"chunk {self.chunk} of {self.chunks} (byte {self.offset})"
        held = f", held {sum(self.messages.values())} messages" if self.messages else ""
        return f"{self.path}: {where} {self.why}{held}"


def damage_summary(damages: Sequence[Damage]) -> str:
    """``2 damaged chunks (44 messages)``: how much a list of damage amounts to."""
    chunks = sum(1 for d in damages if d.chunk)
    held = sum(sum(d.messages.values()) for d in damages)
    return f"{chunks} damaged chunk{'' if chunks == 1 else 's'} ({held} messages)"


class _File(NamedTuple):
    path: Path
    buf: Any  # the file's bytes (an mmap)
    topics: dict[int, Topic]
    chunks: list[ChunkIndex]  # by file offset
    data_end: int  # offset of the DataEnd record (0: none found)
    unchunked: bool  # messages outside chunks, no chunk index (an unchunked writer)


_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary start, summary offset start, crc


def _summary_damage(path: Path, buf: Any) -> str | None:
    """Why the footer or summary cannot be trusted (None when its CRC holds or is absent)."""
    at = len(buf) - len(MAGIC) - _FOOTER.size
    if at < len(MAGIC):
        return "has no room for a footer"
    op, length, summary_start, _, crc = _FOOTER.unpack_from(buf, at)
    if op != OP_FOOTER or length != _FOOTER.size - 9:
        return "has a damaged footer"
    if summary_start == 0:
        return None
    if summary_start > at:
        return "has a damaged footer (summary offset past the end)"
    if crc and zlib.crc32(buf[summary_start : at + _FOOTER.size - 4]) != crc:
        return "has a damaged summary (its CRC fails)"
    return None


def _clusters(chunks: list[ChunkIndex]) -> Iterator[list[ChunkIndex]]:
    """Chunks in groups whose log-time ranges overlap, groups in log-time order.

    A group of one chunk is the common case (a recorder writes chunks in time order) and
    needs no merge; overlapping chunks are merged by log time, ties in file order.
    """
    group: list[ChunkIndex] = []
    group_end = 0
    for c in sorted(chunks, key=lambda c: (c.message_start_time, c.chunk_start_offset)):
        if group and c.message_start_time > group_end:
            yield sorted(group, key=lambda c: c.chunk_start_offset)
            group = []
        group_end = max(group_end, c.message_end_time) if group else c.message_end_time
        group.append(c)
    if group:
        yield sorted(group, key=lambda c: c.chunk_start_offset)


class BagReader(OpenClose):
    """Reads a bag directory (metadata.yaml and .mcap files) or a single .mcap file.

    Every chunk read is CRC-checked; a chunk that fails is never delivered. By default it
    raises a `BagError` naming file, chunk and byte offset; with ``on_damage`` it is skipped
    and reported to that function instead (``--skip-damaged`` of the tools).

    Args:
        path: The bag directory or .mcap file.
        on_damage: Called once per damaged chunk met while reading; None: raise.
    """

    def __init__(self, path: str | Path, on_damage: Callable[[Damage], None] | None = None) -> None:
        self.path = Path(path)
        self.on_damage = on_damage
        self._stack: ExitStack | None = None
        self._files: list[_File] = []
        self._reported: set[tuple[Path, int]] = set()
        self.topics: dict[str, Topic] = {}
        self.counts: dict[str, int] = {}
        self.compression: set[str] = set()
        self.chunk_count = 0
        self._spans: list[tuple[int, int]] = []

    def open(self) -> None:
        """Open every file of the bag and read its summary.

        Raises:
            BagError: The bag cannot be read; the message says which file and why.
        """
        self._stack = ExitStack()
        try:
            for path in bag_files(self.path):
                self._open_file(path)
        except BaseException:
            self.close()
            raise

    def _open_file(self, path: Path) -> None:
        assert self._stack is not None
        try:
            stream = self._stack.enter_context(path.open("rb"))
        except OSError as exc:
            raise BagError(f"cannot open {path}: {exc.strerror}") from None
        check_mcap_ends(path, stream, self.path)
        buf = self._stack.enter_context(mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ))
        if why := _summary_damage(path, buf):
            raise BagError(f"{path} {why}; run `bag-recover {self.path}`")
        try:
            reader = SeekingReader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
        except _DAMAGED as exc:
            raise BagError(f"{path} is damaged: {exc}; run `bag-recover {self.path}`") from None
        if header.profile != PROFILE:
            raise BagError(f"{path} has MCAP profile {header.profile!r}, expected {PROFILE!r}")
        if summary is None or summary.statistics is None:
            raise BagError(f"{path} has no summary; run `bag-recover {self.path}`")
        topics = {cid: topic_of(path, ch, summary.schemas) for cid, ch in summary.channels.items()}
        stats = summary.statistics
        for cid, topic in topics.items():
            self.topics.setdefault(topic.name, topic)
            self.counts[topic.name] = self.counts.get(
                topic.name, 0
            ) + stats.channel_message_counts.get(cid, 0)
        if stats.message_count:
            self._spans.append((stats.message_start_time, stats.message_end_time))
        self.compression |= {c.compression or "none" for c in summary.chunk_indexes}
        self.chunk_count += len(summary.chunk_indexes)
        footer_at = len(buf) - len(MAGIC) - _FOOTER.size
        summary_start = _FOOTER.unpack_from(buf, footer_at)[2]
        data_end = summary_start - 13 if summary_start >= 13 + len(MAGIC) else 0
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        unchunked = not chunks and stats.message_count > 0
        self._files.append(_File(path, buf, topics, chunks, data_end, unchunked))

    def close(self) -> None:
        """Close all files."""
        self._files = []
        if self._stack is not None:
            self._stack.close()
            self._stack = None

    @property
    def start_ns(self) -> int:
        """Log time of the first message (0 for an empty bag)."""
        return min((s for s, _ in self._spans), default=0)

    @property
    def end_ns(self) -> int:
        """Log time of the last message (0 for an empty bag)."""
        return max((e for _, e in self._spans), default=0)

    @property
    def files(self) -> list[Path]:
        """The .mcap files of the bag."""
        return [f.path for f in self._files]

    @property
    def message_count(self) -> int:
        """Messages over all topics."""
        return sum(self.counts.values())

    @property
    def duration_ns(self) -> int:
        """Log-time span from the first to the last message."""
        return self.end_ns - self.start_ns

    @property
    def size_bytes(self) -> int:
        """Bytes of the .mcap files."""
        return sum(f.path.stat().st_size for f in self._files)

    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[BagMessage]:
        """Messages in log-time order (ties in file order), from CRC-checked chunks only.

        Reads only the chunks that hold a wanted topic, each decompressed once.

        Args:
            topics: Only these topics (all when None).
            start_ns: Only messages logged at or after this time.
            stop_ns: Only messages logged before this time.

        Raises:
            BagError: A chunk is damaged (unless ``on_damage`` is set).
        """
        if self._stack is None:
            raise BagError(f"{self.path} is not open")
        wanted = None if topics is None else set(topics)
        streams = [self._iter_file(f, wanted, start_ns, stop_ns) for f in self._files]
        if len(streams) == 1:
            return streams[0]
        return heapq.merge(*streams, key=lambda m: m.log_time_ns)

    def _iter_file(
        self, file: _File, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[BagMessage]:
        names = {cid: (t.name, t.type) for cid, t in file.topics.items()}
        ids = None
        if topics is not None:
            ids = frozenset(cid for cid, (name, _) in names.items() if name in topics)
            if not ids:
                return
        chunks = [
            c
            for c in file.chunks
            if (ids is None or not c.message_index_offsets or ids & c.message_index_offsets.keys())
            and (start_ns is None or c.message_end_time >= start_ns)
            and (stop_ns is None or c.message_start_time < stop_ns)
        ]
        lo = -1 if start_ns is None else start_ns
        hi = 1 << 64 if stop_ns is None else stop_ns
        groups: Iterator[list[tuple[int, int, int, bytes]]] = (
            [r for c in group for r in self._chunk_rows(file, c, ids)]
            for group in _clusters(chunks)
        )
        if file.unchunked:  # messages are records of their own (no CRC of their own either)
            groups = iter([[r for r in _loose_messages(file.buf) if ids is None or r[2] in ids]])
        for rows in groups:
            rows.sort(key=_LOG_TIME)  # stable: ties stay in file order
            for log_ns, pub_ns, cid, data in rows:
                if lo <= log_ns < hi and cid in names:
                    name, type_name = names[cid]
                    yield BagMessage(name, type_name, log_ns, pub_ns, data)

    def _chunk_rows(
        self, file: _File, chunk: ChunkIndex, ids: frozenset[int] | None
    ) -> list[tuple[int, int, int, bytes]]:
        try:
            return chunk_messages(self._chunk_records(file, chunk), ids)
        except ChunkDamage as exc:
            damage = self._damage(file, chunk, str(exc))
        if self.on_damage is None:
            raise BagError(f"{damage}; run `bag-recover {self.path}`")
        if (file.path, chunk.chunk_start_offset) not in self._reported:
            self._reported.add((file.path, chunk.chunk_start_offset))
            self.on_damage(damage)
        return []

    @staticmethod
    def _chunk_records(file: _File, chunk: ChunkIndex) -> bytes:
        head = chunk_head(file.buf, chunk.chunk_start_offset)
        if head.end != chunk.chunk_start_offset + chunk.chunk_length:
            raise ChunkDamage("does not match its chunk index (length)")
        return chunk_records(file.buf, head)

    def _damage(self, file: _File, chunk: ChunkIndex, why: str) -> Damage:
        held: dict[str, int] = {}
        end = chunk.chunk_start_offset + chunk.chunk_length + chunk.message_index_length
        for cid, offset in chunk.message_index_offsets.items():
            count = message_index_count(file.buf, offset, end)
            if count and cid in file.topics:
                name = file.topics[cid].name
                held[name] = held.get(name, 0) + count
        ordinal = file.chunks.index(chunk) + 1
        return Damage(file.path, ordinal, len(file.chunks), chunk.chunk_start_offset, why, held)

    def check(self) -> list[Damage]:
        """Check every chunk (and the data-section CRC where written); what fails.

        Reads and decompresses the whole bag once, delivering nothing.
        """
        if self._stack is None:
            raise BagError(f"{self.path} is not open")
        found = []
        for file in self._files:
            for chunk in file.chunks:
                try:
                    chunk_messages(self._chunk_records(file, chunk), frozenset())
                except ChunkDamage as exc:
                    found.append(self._damage(file, chunk, str(exc)))
            if why := _data_section_damage(file) or _lead_in_damage(file):
                found.append(Damage(file.path, 0, len(file.chunks), 0, why, {}))
        return found

    def decoded(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[tuple[BagMessage, Any]]:
        """Like `messages`, each paired with its rclpy message object.

        Raises:
            BagError: A chunk cannot be read or a message type is not installed.
        """
        from rclpy.serialization import deserialize_message

        for m in self.messages(topics, start_ns, stop_ns):
            yield m, deserialize_message(m.data, schema.message_class(m.type))


_LOG_TIME = itemgetter(0)


def _loose_messages(buf: Any) -> list[tuple[int, int, int, bytes]]:
    """The messages outside chunks of a file, in file order."""
    return [row for op, rows in scan(buf).data if op == OP_MESSAGE for row in rows]


def _lead_in_damage(file: _File) -> str | None:
    """Why the records before the first chunk do not chain from the header to it.

    A reader that seeks through the summary never reads them; one that reads the file
    from the start (rosbags, mcap's stream reader) does, and a damaged length there ends it.
    """
    end = min((c.chunk_start_offset for c in file.chunks), default=file.data_end)
    if not end:
        return None
    at = len(MAGIC)
    if len(file.buf) < at + RECORD.size or file.buf[at] != OP_HEADER:
        return "has a damaged header record"
    while at < end:
        op, length = RECORD.unpack_from(file.buf, at)
        if op not in KNOWN_OPCODES or at + RECORD.size + length > end:
            return "has damaged records before its first chunk (header, schemas, channels)"
        at += RECORD.size + length
    return None


def _data_section_damage(file: _File) -> str | None:
    """Why the data section's CRC fails (None when it holds or was not written)."""
    at = file.data_end
    if not at or at + 13 > len(file.buf) or file.buf[at] != OP_DATA_END:
        return None
    (crc,) = struct.unpack_from("<I", file.buf, at + 9)
    if crc and zlib.crc32(file.buf[:at]) != crc:
        return "fails its CRC (damage outside the chunks: schemas, channels or indexes)"
    return None
