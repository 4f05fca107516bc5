"""bag-recover: rebuild a damaged bag from every readable record, losing nothing it could keep.

Damage comes from a killed recorder or a power cut (no summary or footer, no
metadata.yaml), a full disk, or a flaky card or share (flipped or zeroed bytes anywhere).
`scan.scan` walks the whole file past any damage: every chunk whose CRC holds and every
complete record outside chunks is kept, damaged chunks are skipped whole, unreadable bytes
up to the next valid record. The result is written beside the original
(``<name>.mcap.recovering``), checked by reading it back, and only then put in place of
the original, which is kept as ``<name>.mcap.damaged``. A write error (a full disk) leaves
the original untouched. A bag directory gets a fresh metadata.yaml. Intact files are left
alone, so running it twice is harmless.
"""

from __future__ import annotations

import argparse
import mmap
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .cli import run_cli
from .errors import BagError
from .metadata import FILE_NAME, FileSummary, write_metadata
from .reader import BagReader, bag_files, mcap_files_in, topic_of
from .scan import ScanResult, scan
from .topic import Topic
from .writer import MAGIC, PROFILE, McapFile


@dataclass
class Recovered:
    """The outcome for one .mcap file: what was kept and what was lost."""

    path: Path
    rebuilt: bool
    kept: dict[str, int] = field(default_factory=dict)  # messages per topic
    lost: dict[str, int] = field(default_factory=dict)  # per topic: damaged chunks' + dropped
    dropped: dict[str, int] = field(default_factory=dict)  # readable, of an unusable channel
    unusable: dict[str, str] = field(default_factory=dict)  # topic -> why its channel is
    chunks_kept: int = 0
    chunks_lost: int = 0
    bytes_lost: int = 0
    damage: list[str] = field(default_factory=list)
    kept_as: Path | None = None  # where the damaged original now is

    @property
    def message_count(self) -> int:
        """Messages in the file after recovery."""
        return sum(self.kept.values())

    def line(self) -> str:
        """One line for the user: kept, lost, where the original went."""
        if not self.rebuilt:
            return f"{self.path}: intact, {self.message_count} messages"
        text = (
            f"{self.path}: rebuilt, kept {self.message_count} messages{_per_topic(self.kept)} "
            f"from {self.chunks_kept} chunks"
        )
        if self.chunks_lost or self.bytes_lost:
            damaged = {t: n - self.dropped.get(t, 0) for t, n in self.lost.items()}
            damaged = {t: n for t, n in damaged.items() if n}
            lost = sum(damaged.values())
            held = f" holding at least {lost} messages{_per_topic(damaged)}" if lost else ""
            text += (
                f"; lost {self.chunks_lost} damaged chunk{'' if self.chunks_lost == 1 else 's'}"
                f"{held}, "
                f"{self.bytes_lost} bytes unreadable ({'; '.join(self.damage[:3])}"
                f"{'; ...' if len(self.damage) > 3 else ''})"
            )
        else:
            text += "; nothing lost (only the index, footer or end marker was damaged)"
        for topic, n in sorted(self.dropped.items()):
            text += f"; dropped {n} messages of {topic}, no usable schema ({self.unusable[topic]})"
        return text + f"; original kept as {self.kept_as.name if self.kept_as else '-'}"


def _per_topic(counts: dict[str, int]) -> str:
    return f" ({', '.join(f'{t} {n}' for t, n in sorted(counts.items()))})" if counts else ""


def _scan_file(path: Path) -> ScanResult:
    try:
        with path.open("rb") as stream:
            if path.stat().st_size == 0:
                raise BagError(f"{path} is empty: not an MCAP file")
            with mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as buf:
                magic = buf[: len(MAGIC)] == MAGIC
                found = scan(buf, len(MAGIC) if magic else 0)
    except OSError as exc:
        raise BagError(f"cannot read {path}: {exc.strerror}") from None
    if not magic and found.header_profile is None and not found.data:
        raise BagError(f"{path} is not an MCAP file (no magic, no readable record)")
    if _foreign(found.header_profile):
        raise BagError(f"{path} has MCAP profile {found.header_profile!r}, expected {PROFILE!r}")
    return found


def _foreign(profile: str | None) -> bool:
    """Whether a header's profile says another kind of file; one byte off ``ros2`` is
    damage to our header, except for the well-known ``ros1``."""
    if profile is None or profile == PROFILE:
        return False
    if profile == "ros1" or len(profile) != len(PROFILE):
        return True
    return sum(a != b for a, b in zip(profile, PROFILE, strict=True)) != 1


def rebuild(path: Path, out: Path) -> Recovered:
    """Write every readable message of ``path`` into a finished MCAP file ``out``.

    Raises:
        BagError: ``path`` is not a ros2 MCAP file, or ``out`` cannot be written (it is
            removed then). A channel whose schema is unusable (missing, not ros2msg, not
            cdr) loses only its own messages, counted in ``lost`` and ``dropped``.
    """
    found = _scan_file(path)
    result = Recovered(
        path,
        True,
        chunks_kept=found.chunks_kept,
        chunks_lost=found.chunks_damaged,
        bytes_lost=found.bytes_unreadable,
        damage=found.damage,
    )
    for cid, n in found.lost_by_channel.items():
        name = found.channels[cid].topic if cid in found.channels else f"channel {cid}"
        result.lost[name] = result.lost.get(name, 0) + n
    mcap = McapFile(out, compression=found.compression or "")
    mcap.open()
    try:
        ids: dict[int, int | None] = {}  # old channel id -> new (None: no usable channel)
        for _, messages in found.data:
            for log_ns, pub_ns, cid, data in messages:
                if cid not in ids:
                    try:
                        ids[cid] = _add_channel(path, mcap, found, cid)
                    except BagError as exc:  # this channel only: keep every other topic
                        ids[cid] = None
                        why = str(exc).removeprefix(f"{path}: ")
                        result.unusable[found.channels[cid].topic] = why
                new = ids[cid]
                if new is None:
                    channel = found.channels.get(cid)
                    name = channel.topic if channel else "(no channel record)"
                    result.lost[name] = result.lost.get(name, 0) + 1
                    if channel:
                        result.dropped[name] = result.dropped.get(name, 0) + 1
                    continue
                mcap.write(new, data, log_ns, pub_ns)
                topic = found.channels[cid].topic
                result.kept[topic] = result.kept.get(topic, 0) + 1
        mcap.close()
    except BaseException:
        mcap.abandon()
        out.unlink(missing_ok=True)
        raise
    return result


def _add_channel(path: Path, mcap: McapFile, found: ScanResult, cid: int) -> int | None:
    channel = found.channels.get(cid)
    if channel is None:
        return None
    topic: Topic = topic_of(path, channel, found.schemas)
    try:
        definition = found.schemas[channel.schema_id].data.decode()
    except UnicodeDecodeError:
        raise BagError(f"{path}: schema of {channel.topic} is not UTF-8 text") from None
    return mcap.add_topic(topic, definition)


def _intact(path: Path) -> int | None:
    """The message count of a file that reads back whole (None when damaged)."""
    try:
        with BagReader(path) as reader:
            return None if reader.check() else reader.message_count
    except BagError:
        return None


def recover_file(path: Path) -> Recovered:
    """Rebuild one .mcap if it is damaged; the original is replaced only once the result
    verifies.

    Raises:
        BagError: It cannot be rebuilt (not a ros2 MCAP file, or the result cannot be
            written, e.g. a full disk); the original is then untouched.
    """
    count = _intact(path)
    if count is not None:
        with BagReader(path) as reader:
            return Recovered(path, False, kept=dict(reader.counts))
    tmp = path.with_name(path.name + ".recovering")
    tmp.unlink(missing_ok=True)
    try:
        result = rebuild(path, tmp)
    except BagError as exc:
        raise BagError(f"{exc}; {path} is untouched") from None
    if _intact(tmp) != result.message_count:
        tmp.unlink(missing_ok=True)
        raise BagError(f"the rebuilt {tmp.name} does not read back whole; {path} is untouched")
    kept_as = path.with_name(path.name + ".damaged")
    n = 1
    while kept_as.exists():
        kept_as = path.with_name(f"{path.name}.damaged.{n}")
        n += 1
    path.replace(kept_as)
    tmp.replace(path)
    result.kept_as = kept_as
    return result


def recover(bag: Path) -> list[Recovered]:
    """Rebuild every damaged .mcap of a bag (directory or file); rewrite a directory's metadata.

    Raises:
        BagError: The bag does not exist, a file is not a ros2 MCAP file, or a result
            cannot be written.
    """
    # A directory's metadata.yaml may be missing, stale or damaged: go by its files.
    files = mcap_files_in(bag) if bag.is_dir() else bag_files(bag)
    results = [recover_file(path) for path in files]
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
        description="Rebuild a damaged bag (cut off, bytes flipped or lost, summary or footer "
        f"damaged) from every readable record, and write its {FILE_NAME}.",
    )
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run bag-recover; returns the exit code."""
    args = parser().parse_args(argv)

    def body() -> int:
        for r in recover(args.bag):
            print(r.line())
        if args.bag.is_dir():
            print(f"{args.bag / FILE_NAME}: written")
        return 0

    return run_cli("bag-recover", body)


if __name__ == "__main__":
    sys.exit(main())
