"""bag-info: what a bag holds, laid out like ``ros2 bag info``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

from .cli import run_cli
from .reader import BagReader, Damage, damage_summary


def _time(ns: int) -> str:
    sec, nsec = divmod(ns, 1_000_000_000)
    stamp = datetime.fromtimestamp(sec).strftime("%b %d %Y %H:%M:%S")
    return f"{stamp}.{nsec:09d} ({sec}.{nsec:09d})"


def _size(n: int) -> str:
    if n < 1024:
        return f"{n} B"
    size = n / 1024
    for unit in ("KiB", "MiB"):
        if size < 1024:
            return f"{size:.1f} {unit}"
        size /= 1024
    return f"{size:.1f} GiB"


def describe(bag: BagReader, damage: Sequence[Damage] = ()) -> str:
    """The ``ros2 bag info``-style text of an open bag, with the damage `BagReader.check`
    found (which chunks, what they held) in place of a healthy count."""
    duration_s = bag.duration_ns / 1e9
    unreadable = f" (unreadable: {damage_summary(damage)})" if damage else ""
    lines = [
        f"Files:             {', '.join(p.name for p in bag.files)}",
        f"Bag size:          {_size(bag.size_bytes)}",
        "Storage id:        mcap",
        f"Duration:          {duration_s:.9f}s",
        f"Start:             {_time(bag.start_ns)}",
        f"End:               {_time(bag.end_ns)}",
        f"Messages:          {bag.message_count}{unreadable}",
        f"Chunks:            {bag.chunk_count}",
        f"Compression:       {', '.join(sorted(bag.compression)) or 'none'} (MCAP chunks)",
    ]
    width = max((len(t) for t in bag.topics), default=0)
    for i, topic in enumerate(sorted(bag.topics.values())):
        count = bag.counts.get(topic.name, 0)
        rate = f"{(count - 1) / duration_s:.2f} Hz" if duration_s > 0 and count > 1 else "-"
        reliability = ",".join(sorted({q.get("reliability", "?") for q in topic.offered_qos}))
        head = "Topic information: " if i == 0 else " " * 19
        lines.append(
            f"{head}Topic: {topic.name:<{width}} | Type: {topic.type} | Count: {count} | "
            f"Rate: {rate} | Serialization Format: cdr | QoS: {reliability or '-'}"
        )
    if not bag.topics:
        lines.append("Topic information: (none)")
    for i, d in enumerate(damage):
        lines.append(f"{'Damage: ' if i == 0 else ' ' * 8}{' ' * 11}{d}")
    if damage:
        lines.append(f"{' ' * 19}run `bag-recover {bag.path}` to rebuild it from what is intact")
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    """The bag-info command line."""
    p = argparse.ArgumentParser(prog="bag-info", description="Describe a bag, like ros2 bag info.")
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run bag-info; returns the exit code."""
    args = parser().parse_args(argv)

    def body() -> int:
        with BagReader(args.bag) as bag:
            print(describe(bag, bag.check()))
        return 0

    return run_cli("bag-info", body)


if __name__ == "__main__":
    sys.exit(main())
