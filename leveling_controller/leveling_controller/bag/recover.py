"""bag-recover: rebuild a bag cut off by a kill or power loss from its complete chunks.

A recorder killed with SIGKILL leaves an .mcap without summary and footer, and no
metadata.yaml. Every complete chunk is still in the file: this reads them sequentially
(CRC-checked), writes them into a new, finished .mcap in place of the damaged one (kept as
``<name>.mcap.damaged``), and writes metadata.yaml for a bag directory. Intact files are
left untouched.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

from mcap.records import Channel, Chunk, Header, McapRecord, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from .cli import run_cli
from .errors import BagError
from .metadata import FileSummary, write_metadata
from .reader import _DAMAGED, BagReader, bag_files, check_mcap_ends, mcap_files_in, topic_of
from .topic import Topic
from .writer import PROFILE, McapFile


class Recovered(NamedTuple):
    """The outcome for one .mcap file."""

    path: Path
    rebuilt: bool
    message_count: int


def _complete_records(path: Path, stream: Iterator[McapRecord]) -> Iterator[McapRecord]:
    """Records up to the first incomplete or corrupt one; chunks broken into their records."""
    try:
        for record in stream:
            if isinstance(record, Chunk):
                yield from breakup_chunk(record, validate_crc=True)
            else:
                yield record
    except _DAMAGED:
        return  # the cut-off tail


def rebuild(path: Path, out: Path) -> int:
    """Write every message of complete chunks of ``path`` into a finished MCAP ``out``.

    Returns:
        The number of messages recovered.

    Raises:
        BagError: ``path`` is not an MCAP file of profile ros2, or ``out`` exists.
    """
    with path.open("rb") as stream:
        records = _complete_records(path, StreamReader(stream, emit_chunks=True).records)
        first = next(records, None)
        if not isinstance(first, Header):
            raise BagError(f"{path} is not an MCAP file (no header record)")
        if first.profile != PROFILE:
            raise BagError(f"{path} has MCAP profile {first.profile!r}, expected {PROFILE!r}")
        compression = _first_compression(path)
        schemas: dict[int, Schema] = {}
        channels: dict[int, int] = {}  # old channel id -> new
        count = 0
        mcap = McapFile(out, compression=compression)
        mcap.open()
        try:
            for record in records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel) and record.id not in channels:
                    topic: Topic = topic_of(path, record, schemas)
                    definition = schemas[record.schema_id].data.decode()
                    channels[record.id] = mcap.add_topic(topic, definition)
                elif isinstance(record, Message) and record.channel_id in channels:
                    mcap.write(
                        channels[record.channel_id],
                        record.data,
                        record.log_time,
                        record.publish_time,
                    )
                    count += 1
        finally:
            mcap.close()
    return count


def _first_compression(path: Path) -> str:
    with path.open("rb") as stream:
        try:
            for record in StreamReader(stream, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    return record.compression
        except _DAMAGED:
            pass
    return ""


def recover(bag: Path) -> list[Recovered]:
    """Rebuild every damaged .mcap of a bag (directory or file); rewrite a directory's metadata.

    Raises:
        BagError: The bag does not exist or a file is not a ros2 MCAP file.
    """
    results = []
    # A directory's metadata.yaml may be missing or stale after a kill: go by its files.
    files = mcap_files_in(bag) if bag.is_dir() else bag_files(bag)
    for path in files:
        with path.open("rb") as stream:
            try:
                check_mcap_ends(path, stream)
                damaged = False
            except BagError:
                damaged = True
        if not damaged:
            with BagReader(path) as reader:
                results.append(Recovered(path, False, reader.message_count))
            continue
        tmp = path.with_name(path.name + ".recovering")
        tmp.unlink(missing_ok=True)
        count = rebuild(path, tmp)
        path.replace(path.with_name(path.name + ".damaged"))
        tmp.replace(path)
        results.append(Recovered(path, True, count))
    if bag.is_dir():
        _write_metadata(bag, [r.path for r in results])
    return results


def _write_metadata(bag: Path, files: list[Path]) -> None:
    topics: dict[str, Topic] = {}
    summaries = []
    for path in files:
        with BagReader(path) as reader:
            for name, topic in reader.topics.items():
                topics.setdefault(name, topic)
            summaries.append(
                FileSummary(path.name, dict(reader.counts), reader.start_ns, reader.end_ns)
            )
    write_metadata(bag, list(topics.values()), summaries)


def parser() -> argparse.ArgumentParser:
    """The bag-recover command line."""
    p = argparse.ArgumentParser(
        prog="bag-recover",
        description="Rebuild a bag cut off by a kill or power loss from every complete chunk, "
        "and write its metadata.yaml.",
    )
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run bag-recover; returns the exit code."""
    args = parser().parse_args(argv)

    def body() -> int:
        for r in recover(args.bag):
            state = "rebuilt" if r.rebuilt else "intact"
            print(f"{r.path}: {state}, {r.message_count} messages")
        return 0

    return run_cli("bag-recover", body)


if __name__ == "__main__":
    sys.exit(main())
