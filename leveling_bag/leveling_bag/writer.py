"""rosbag2-style MCAP writing: one chunked file (`McapFile`), a split bag directory (`BagWriter`).

Layout (what rosbag2's MCAP storage writes): profile ``ros2``, one ``ros2msg`` schema per
type, one ``cdr`` channel per topic with ``offered_qos_profiles`` and ``topic_type_hash``
metadata, messages in chunks with message indexes, and a summary (schemas, channels,
statistics, chunk indexes) plus footer on close.

Schemas and channels are written outside chunks the moment they are added, and a chunk is
written and flushed to the OS once it is ``chunk_bytes`` large or holds ``chunk_interval_s``
of messages, so a process killed with SIGKILL loses at most the open chunk (bag-recover
rebuilds the rest).
"""

from __future__ import annotations

import contextlib
import struct
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import BinaryIO

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    MessageIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from . import schema
from .errors import BagError, OpenClose
from .metadata import FileSummary, write_metadata
from .topic import Topic

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
LIBRARY = "leveling_bag"
COMPRESSIONS = ("", "zstd", "lz4")
# opcode, record length, channel id, sequence, log time, publish time
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = _MESSAGE.size - 9


def _compressor(name: str) -> Callable[[bytes], bytes]:
    if name == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=1).compress
    if name == "lz4":
        import lz4.frame

        compress: Callable[[bytes], bytes] = lz4.frame.compress  # lz4 ships no annotations
        return compress
    if name == "":
        return bytes
    raise BagError(f"unknown compression {name!r}; use one of zstd, lz4 or none")


def topic_channel_metadata(topic: Topic) -> dict[str, str]:
    """The channel metadata rosbag2 writes for a topic."""
    return {
        "offered_qos_profiles": schema.qos_yaml(list(topic.offered_qos)),
        "topic_type_hash": topic.type_hash,
    }


class McapFile:
    """One rosbag2-style MCAP file, written in small flushed chunks.

    Args:
        path: File to create; it must not exist.
        compression: Chunk compression: ``""``, ``"zstd"`` or ``"lz4"``.
        chunk_bytes: Uncompressed size at which a chunk is written.
        chunk_interval_s: Log-time span at which a chunk is written.
    """

    def __init__(
        self,
        path: Path,
        *,
        compression: str = "",
        chunk_bytes: int = 1 << 20,
        chunk_interval_s: float = 0.5,
    ) -> None:
        self.path = path
        self.compression = compression
        self._compress = _compressor(compression)
        self._chunk_bytes = chunk_bytes
        self._chunk_interval_ns = int(chunk_interval_s * 1e9)
        self._stream: BinaryIO | None = None
        self._failed: BagError | None = None
        self._schemas: dict[str, Schema] = {}
        self._channels: dict[str, Channel] = {}
        self._sequence: dict[int, int] = {}
        self._chunk = bytearray()
        self._index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start = self._chunk_end = 0
        # The summary's chunk indexes, serialized as each chunk is written: 193 B per chunk
        # with 12 channels against 1.4 kB as record objects (a recorder's growth over a soak;
        # a chunk every 0.5 s is 1.4 MB a day).
        self._chunk_indexes = bytearray()
        self._chunk_count = 0
        self._counts: dict[int, int] = {}
        self._total = 0
        self._start_ns = self._end_ns = 0

    def open(self) -> None:
        """Create the file and write the header.

        Raises:
            BagError: The file exists already or cannot be created.
        """
        try:
            self._stream = self.path.open("xb")
        except FileExistsError:
            raise BagError(f"{self.path} exists already, not overwriting") from None
        except OSError as exc:
            raise BagError(f"cannot create {self.path}: {exc.strerror}") from None
        builder = RecordBuilder()
        Header(profile=PROFILE, library=LIBRARY).write(builder)
        self._write(MAGIC + builder.end())

    @property
    def size_bytes(self) -> int:
        """Bytes written so far, the open chunk included."""
        return (self._stream.tell() if self._stream else 0) + len(self._chunk)

    @property
    def start_ns(self) -> int:
        """Log time of the first message written (0 before any)."""
        return self._start_ns

    def add_topic(self, topic: Topic, definition: str) -> int:
        """Register a topic (and its type's schema, once) and return its channel id."""
        self._open_stream(f"add topic {topic.name}")
        builder = RecordBuilder()
        sch = self._schemas.get(topic.type)
        if sch is None:
            sch = Schema(
                id=len(self._schemas) + 1,
                name=topic.type,
                encoding="ros2msg",
                data=definition.encode(),
            )
            self._schemas[topic.type] = sch
            sch.write(builder)
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic.name,
            message_encoding="cdr",
            schema_id=sch.id,
            metadata=topic_channel_metadata(topic),
        )
        self._channels[topic.name] = channel
        self._counts[channel.id] = 0
        channel.write(builder)
        self._write(builder.end())
        return channel.id

    def write(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one message (raw CDR bytes) to the open chunk."""
        # Checked inline, so that no error text is formatted per message.
        if self._stream is None or channel_id not in self._counts:
            self._open_stream(f"write to channel {channel_id}")
            raise BagError(f"{self.path}: no channel {channel_id}; add its topic first")
        if not self._index:
            self._chunk_start = self._chunk_end = log_time_ns
        seq = self._sequence.get(channel_id, 0) + 1
        self._sequence[channel_id] = seq
        self._index.setdefault(channel_id, []).append((log_time_ns, len(self._chunk)))
        self._chunk += _MESSAGE.pack(
            Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, seq, log_time_ns,
            publish_time_ns,
        )  # fmt: skip
        self._chunk += data
        self._chunk_start = min(self._chunk_start, log_time_ns)
        self._chunk_end = max(self._chunk_end, log_time_ns)
        if not self._total:
            self._start_ns = self._end_ns = log_time_ns
        self._total += 1
        self._counts[channel_id] += 1
        self._start_ns = min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)
        if (
            len(self._chunk) >= self._chunk_bytes
            or self._chunk_end - self._chunk_start >= self._chunk_interval_ns
        ):
            self.flush()

    def flush(self) -> None:
        """Write the open chunk and its message indexes, and hand them to the OS."""
        if not self._index:
            return
        records = bytes(self._chunk)
        data = self._compress(records)
        builder = RecordBuilder()
        Chunk(
            compression=self.compression,
            data=data,
            message_start_time=self._chunk_start,
            message_end_time=self._chunk_end,
            uncompressed_crc=zlib.crc32(records),
            uncompressed_size=len(records),
        ).write(builder)
        chunk_length = builder.count
        offsets: dict[int, int] = {}
        for channel_id, entries in self._index.items():
            offsets[channel_id] = builder.count
            MessageIndex(channel_id=channel_id, records=entries).write(builder)
        start = self._tell()
        index = RecordBuilder()
        ChunkIndex(
            message_start_time=self._chunk_start,
            message_end_time=self._chunk_end,
            chunk_start_offset=start,
            chunk_length=chunk_length,
            message_index_offsets={k: start + v for k, v in offsets.items()},
            message_index_length=builder.count - chunk_length,
            compression=self.compression,
            compressed_size=len(data),
            uncompressed_size=len(records),
        ).write(index)
        self._write(builder.end())
        self._chunk_indexes += index.end()
        self._chunk_count += 1
        self._chunk.clear()
        self._index = {}

    def close(self) -> None:
        """Write the last chunk, the summary and the footer, and close the file.

        Raises:
            BagError: A write fails (the file is closed and left cut off: recoverable).
        """
        if self._stream is None:
            return
        try:
            self._finish()
        finally:
            self.abandon()

    def abandon(self) -> None:
        """Close the file as it is, without summary or footer (after a write error)."""
        stream, self._stream = self._stream, None
        if stream is not None:
            # The buffered tail may not be writable either: the file then ends earlier.
            with contextlib.suppress(OSError):
                stream.close()

    def _finish(self) -> None:
        self.flush()
        builder = RecordBuilder()
        DataEnd(data_section_crc=0).write(builder)
        self._write(builder.end())
        summary_start = self._tell()
        groups: list[SummaryOffset] = []

        def group(opcode: int, records: Sequence[McapRecord] | bytearray) -> None:
            begin = builder.count
            if isinstance(records, bytearray):
                builder.write(records)  # already serialized
            else:
                for record in records:
                    record.write(builder)
            groups.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + begin,
                    group_length=builder.count - begin,
                )
            )

        group(Opcode.SCHEMA, list(self._schemas.values()))
        group(Opcode.CHANNEL, list(self._channels.values()))
        group(Opcode.STATISTICS, [self._statistics()])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        offsets_start = summary_start + builder.count
        for offset in groups:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start), crc)
        Footer(
            summary_start=summary_start, summary_offset_start=offsets_start, summary_crc=crc
        ).write(builder)
        self._write(summary + builder.end() + MAGIC)

    def _statistics(self) -> Statistics:
        return Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=dict(self._counts),
            chunk_count=self._chunk_count,
            message_count=self._total,
            message_end_time=self._end_ns,
            message_start_time=self._start_ns,
            metadata_count=0,
            schema_count=len(self._schemas),
        )

    def _open_stream(self, doing: str) -> BinaryIO:
        if self._stream is None:
            raise BagError(f"{self.path} is not open: cannot {doing}")
        return self._stream

    def _tell(self) -> int:
        return self._open_stream("write").tell()

    def _write(self, data: bytes) -> None:
        """Write and hand to the OS; a write error (ENOSPC, EIO, ...) becomes a BagError.

        After one, every later write fails the same way: the file ends at its last
        complete chunk, which `bag-recover` restores.
        """
        if self._failed is not None:
            raise BagError(str(self._failed))
        stream = self._open_stream("write")
        try:
            stream.write(data)
            stream.flush()
        except OSError as exc:
            self._failed = BagError(f"cannot write {self.path}: {exc.strerror or exc}")
            raise self._failed from None


class BagWriter(OpenClose):
    """A rosbag2 directory: ``DIR/DIR_0.mcap`` (split into ``DIR_1.mcap``, ...) and metadata.yaml.

    Args:
        path: Bag directory to create; it must not exist or be empty.
        compression: Chunk compression: ``""``, ``"zstd"`` or ``"lz4"``.
        max_bag_size: Start a new file once one reaches this many bytes (0: never).
        max_bag_duration_s: Start a new file once one spans this long (0: never).
        chunk_interval_s: Longest log-time span of a chunk (bounds the loss on SIGKILL).
    """

    def __init__(
        self,
        path: Path,
        *,
        compression: str = "",
        max_bag_size: int = 0,
        max_bag_duration_s: float = 0.0,
        chunk_interval_s: float = 0.5,
    ) -> None:
        _compressor(compression)
        self.path = path
        self._compression = compression
        self._max_size = max_bag_size
        self._max_span_ns = int(max_bag_duration_s * 1e9)
        self._chunk_interval_s = chunk_interval_s
        self._topics: dict[str, Topic] = {}
        self._channel: dict[str, int] = {}
        self._files: list[FileSummary] = []
        self._file: McapFile | None = None
        self.bytes_closed = 0

    def open(self) -> None:
        """Create the directory and its first file.

        Raises:
            BagError: The directory exists and is not empty, or cannot be created.
        """
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"{self.path} exists already, not overwriting")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f"cannot create {self.path}: {exc.strerror}") from None
        self._next_file()

    @property
    def topics(self) -> list[Topic]:
        """Topics added so far."""
        return list(self._topics.values())

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic, over all files."""
        return {t: sum(f.counts.get(t, 0) for f in self._files) for t in self._topics}

    @property
    def size_bytes(self) -> int:
        """Bytes written over all files."""
        return self.bytes_closed + (self._file.size_bytes if self._file else 0)

    def add_topic(self, topic: Topic) -> None:
        """Register a topic; its messages can then be written. Re-adding one is a no-op.

        Raises:
            BagError: The bag is not open, or the topic's type is not installed.
        """
        file = self._open_file(f"add topic {topic.name}")
        if topic.name in self._topics:
            return
        definition = schema.message_definition(topic.type)
        self._topics[topic.name] = topic
        self._channel[topic.name] = file.add_topic(topic, definition)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Write one message of an added topic.

        Raises:
            BagError: The bag is not open, the topic was not added, or the write failed.
        """
        file = self._file
        if file is None or topic not in self._channel:  # inline, as in McapFile.write
            self._open_file(f"write {topic}")
            raise BagError(f"{self.path}: cannot write {topic}: no such topic added")
        if self._files[-1].message_count and self._split_due(file, log_time_ns):
            file = self._next_file()
        file.write(self._channel[topic], data, log_time_ns, publish_time_ns)
        self._files[-1].add(topic, log_time_ns)

    def _open_file(self, doing: str) -> McapFile:
        if self._file is None:
            raise BagError(f"{self.path} is not open: cannot {doing}")
        return self._file

    def _split_due(self, file: McapFile, log_time_ns: int) -> bool:
        if self._max_size and file.size_bytes >= self._max_size:
            return True
        return bool(self._max_span_ns) and log_time_ns - file.start_ns >= self._max_span_ns

    def flush(self) -> None:
        """Write the open chunk now (the recorder calls this periodically when traffic is low)."""
        if self._file:
            self._file.flush()

    def close(self) -> None:
        """Finish the current file and write metadata.yaml."""
        if self._file is None:
            return
        file, self._file = self._file, None
        try:
            file.close()
        except BagError as exc:
            raise BagError(
                f"{exc}; recording stopped, {file.path.name} ends at its last complete chunk: "
                f"free space, then run `bag-recover {self.path}`"
            ) from None
        write_metadata(self.path, self.topics, self._files)

    def _next_file(self) -> McapFile:
        if self._file is not None:
            self._file.close()
            self.bytes_closed += self._file.path.stat().st_size
        name = f"{self.path.name}_{len(self._files)}.mcap"
        self._file = McapFile(
            self.path / name,
            compression=self._compression,
            chunk_interval_s=self._chunk_interval_s,
        )
        self._file.open()
        self._files.append(FileSummary(name))
        for topic in self._topics.values():
            self._channel[topic.name] = self._file.add_topic(
                topic, schema.message_definition(topic.type)
            )
        return self._file
