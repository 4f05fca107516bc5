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
import struct
from collections.abc import Collection, Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel

from . import schema
from .errors import BagError
from .metadata import FILE_NAME
from .topic import Topic
from .writer import MAGIC, PROFILE

_DAMAGED = (McapError, struct.error, ValueError, EOFError, KeyError, OSError)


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
        doc = yaml.safe_load(meta.read_text())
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
        qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]") or []
    except yaml.YAMLError:
        raise BagError(f"{path}: topic {channel.topic} has unreadable QoS metadata") from None
    return Topic(channel.topic, sch.name, tuple(qos), channel.metadata.get("topic_type_hash", ""))


class _File(NamedTuple):
    path: Path
    reader: SeekingReader
    topics: dict[int, Topic]


class BagReader:
    """Reads a bag directory (metadata.yaml and .mcap files) or a single .mcap file.

    Args:
        path: The bag directory or .mcap file.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._stack: ExitStack | None = None
        self._files: list[_File] = []
        self.topics: dict[str, Topic] = {}
        self.counts: dict[str, int] = {}
        self.compression: set[str] = set()
        self.chunk_count = 0
        self._spans: list[tuple[int, int]] = []

    def __enter__(self) -> BagReader:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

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
        try:
            reader = SeekingReader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
        except _DAMAGED as exc:
            raise BagError(f"{path} is damaged: {exc}") from None
        if header.profile != PROFILE:
            raise BagError(f"{path} has MCAP profile {header.profile!r}, expected {PROFILE!r}")
        if summary is None or summary.statistics is None:
            raise BagError(f"{path} has no summary; run `bag-recover {path}`")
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
        self._files.append(_File(path, reader, topics))

    def close(self) -> None:
        """Close all files."""
        if self._stack is not None:
            self._stack.close()
            self._stack = None
        self._files = []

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
        """Messages in log-time order.

        Args:
            topics: Only these topics (all when None).
            start_ns: Only messages logged at or after this time.
            stop_ns: Only messages logged before this time.

        Raises:
            BagError: A chunk cannot be read.
        """
        if self._stack is None:
            raise BagError(f"{self.path} is not open")
        wanted = None if topics is None else set(topics)
        streams = [self._iter_file(f, wanted, start_ns, stop_ns) for f in self._files]
        yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)

    def _iter_file(
        self, file: _File, topics: set[str] | None, start_ns: int | None, stop_ns: int | None
    ) -> Iterator[BagMessage]:
        try:
            for _, channel, msg in file.reader.iter_messages(
                topics=topics, starting_at=start_ns, ending_before=stop_ns
            ):
                topic = file.topics[channel.id]
                yield BagMessage(topic.name, topic.type, msg.log_time, msg.publish_time, msg.data)
        except _DAMAGED as exc:
            raise BagError(f"{file.path} is damaged: {exc}") from None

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
