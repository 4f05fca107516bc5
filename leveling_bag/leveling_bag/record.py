"""bag-record: record topics to a rosbag2-style MCAP bag.

`Recorder` is the core and runs in any process: give it a node and an open `BagWriter`,
call `poll_topics()` now and then (new topics, QoS changes) and spin the node. `main` is
the command line around it: a graph poll every second, a chunk flush every 0.25 s, a
progress line, and SIGINT/SIGTERM finalising the bag (leveling_common.node_main's stop
signals: they wake the executor in any state, and the spin keeps nothing per message).
"""

from __future__ import annotations

import argparse
import re
import struct
import sys
import time
from collections.abc import Callable, Collection, Sequence
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import schema
from .cli import ros_node, run_cli, without_ros_args
from .errors import BagError
from .topic import Topic, keep_last_qos
from .writer import COMPRESSIONS, BagWriter

if TYPE_CHECKING:
    from rclpy.executors import Executor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from rclpy.subscription import Subscription

    from leveling_common.node_main import StopSignals

_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time right after the 4-byte CDR header


def _stamp_ns(data: bytes) -> int:
    """The header stamp of a raw CDR message that starts with std_msgs/Header (0 if unset)."""
    if len(data) < 12:
        return 0
    sec, nsec = _STAMP.unpack_from(data, 4) if data[1] & 1 else struct.unpack_from(">iI", data, 4)
    stamp_ns: int = sec * 1_000_000_000 + nsec
    return max(stamp_ns, 0)


# As deep as the project's reliable publishers keep (leveling_common.interface.STREAM_DEPTH):
# after a stall they re-send up to that many messages per topic at once.
DEFAULT_DEPTH = 5000


def adapted_qos(offered: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """The subscription QoS that receives from every offering publisher (rosbag2's rule).

    Reliable only when every publisher is reliable (a reliable subscription gets nothing from
    a best-effort publisher); transient-local only when every publisher offers it.
    """
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return keep_last_qos(depth, reliable=reliable, latched=latched)


class Recorder:
    """Records the selected topics of a ROS graph into a `BagWriter`, storing wire bytes.

    Args:
        node: The node whose subscriptions receive the messages (spun by the caller).
        writer: An open bag writer; the caller closes it after `destroy()`.
        topics: Record only these topic names (all topics when empty and no regex).
        regex: Record only topics this regular expression matches (re.search).
        exclude: Never record topics this regular expression matches.
        depth: Subscription queue depth: what can wait while the process is busy, and
            what a publisher re-sends after a stall arrives into (as deep as its history).
    """

    def __init__(
        self,
        node: Node,
        writer: BagWriter,
        *,
        topics: Collection[str] = (),
        regex: str | re.Pattern[str] | None = None,
        exclude: str | re.Pattern[str] | None = None,
        depth: int = DEFAULT_DEPTH,
    ) -> None:
        self.node = node
        self.writer = writer
        self._names = {t if t.startswith("/") else f"/{t}" for t in topics}
        self._regex = re.compile(regex) if regex else None
        self._exclude = re.compile(exclude) if exclude else None
        self._depth = depth
        self._subscriptions: dict[str, tuple[Subscription, QoSProfile]] = {}
        self._ignored: set[str] = set()

    def wanted(self, name: str) -> bool:
        """Whether a topic name is selected."""
        if self._exclude and self._exclude.search(name):
            return False
        if self._names or self._regex:
            return name in self._names or bool(self._regex and self._regex.search(name))
        return True

    @property
    def recorded_topics(self) -> list[str]:
        """Topics subscribed to so far."""
        return list(self._subscriptions)

    def poll_topics(self) -> list[str]:
        """Subscribe to selected topics that have publishers now; adapt QoS to new publishers.

        Returns:
            The topics subscribed (or re-subscribed with a new QoS) in this call.
        """
        from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

        changed = []
        for name, types in self.node.get_topic_names_and_types():
            if name in self._ignored or not self.wanted(name) or topic_or_service_is_hidden(name):
                continue
            offered = [i.qos_profile for i in self.node.get_publishers_info_by_topic(name)]
            if not offered:
                continue  # only subscribers so far: nothing to record, QoS unknown
            if len(types) != 1:
                self._ignore(name, f"has several types {types}")
                continue
            qos = adapted_qos(offered, self._depth)
            current = self._subscriptions.get(name)
            if current is not None and current[1] == qos:
                continue
            if current is None and not self._add_topic(name, types[0], offered):
                continue
            self._subscribe(name, types[0], qos, current)
            changed.append(name)
        return changed

    def _add_topic(self, name: str, type_name: str, offered: list[QoSProfile]) -> bool:
        try:
            schema.message_class(type_name)
            topic = Topic(
                name,
                type_name,
                tuple(schema.qos_dict(p) for p in offered),
                schema.type_hash(type_name),
            )
            self.writer.add_topic(topic)
        except BagError as exc:
            self._ignore(name, str(exc))
            return False
        return True

    def _subscribe(
        self,
        name: str,
        type_name: str,
        qos: QoSProfile,
        current: tuple[Subscription, QoSProfile] | None,
    ) -> None:
        if current is not None:
            self.node.destroy_subscription(current[0])
            self.node.get_logger().info(f"{name}: publishers changed, re-subscribed with {qos}")
        stamped = schema.header_first(type_name)
        write = self.writer.write
        cls = schema.message_class(type_name)

        def store(data: bytes, info: dict[str, Any]) -> None:
            log_ns = info.get("received_timestamp") or time.time_ns()
            pub_ns = (_stamp_ns(data) if stamped else 0) or info.get("source_timestamp") or log_ns
            write(name, data, log_ns, pub_ns)

        def on_message(data: bytes, info: dict[str, Any]) -> None:
            store(data, info)
            # The executor takes one message per wait, and a wait costs more than a message
            # here: take what else is queued now (as the executor itself takes it).
            with sub.handle:
                for _ in range(self._depth):
                    taken = sub.handle.take_message(cls, True)
                    if taken is None:
                        break
                    store(*taken)

        # rclpy also passes the message info to a callback of two parameters; its annotation
        # (Callable[[MsgType], None]) leaves that form out.
        sub = self.node.create_subscription(
            cls,
            name,
            on_message,  # type: ignore[arg-type]
            qos,
            raw=True,
        )
        self._subscriptions[name] = (sub, qos)

    def _ignore(self, name: str, why: str) -> None:
        self._ignored.add(name)
        self.node.get_logger().warning(f"not recording {name}: {why}")

    def destroy(self) -> None:
        """Remove all subscriptions (the writer stays open)."""
        for sub, _ in self._subscriptions.values():
            self.node.destroy_subscription(sub)
        self._subscriptions.clear()


def progress_line(writer: BagWriter, elapsed_s: float, rate_hz: float) -> str:
    """One line: total messages, current rate, size, elapsed time, messages per topic."""
    counts = writer.counts
    per_topic = " ".join(f"{t}:{n}" for t, n in sorted(counts.items()))
    return (
        f"{sum(counts.values())} msgs ({rate_hz:.0f}/s) {writer.size_bytes / 2**20:.2f} MiB "
        f"{elapsed_s:.0f} s | {per_topic}"
    )


def run(
    executor: Executor,
    recorder: Recorder,
    stop: StopSignals,
    *,
    poll_interval_s: float = 1.0,
    flush_interval_s: float = 0.25,
    progress: Callable[[str], None] | None = None,
    progress_interval_s: float = 1.0,
) -> None:
    """Spin until a stop signal (inside ``stop.waking``): poll the graph, flush chunks, show progress.

    The periodic work runs in steady-clock timers on the recorder's node (sim time never
    stalls them), so the executor spins without a timeout: rclpy's spin_once(timeout)
    builds a timer per call, which halves the message rate.
    """
    from rclpy.clock import Clock, ClockType

    from leveling_common.node_main import spin_until_stopped

    node = recorder.node
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    start = time.monotonic()
    timers = [
        node.create_timer(poll_interval_s, recorder.poll_topics, clock=steady),
        node.create_timer(flush_interval_s, recorder.writer.flush, clock=steady),
    ]
    if progress is not None:
        show = progress
        last = [start, 0]  # time and message count of the previous report

        def report() -> None:
            now, total = time.monotonic(), sum(recorder.writer.counts.values())
            rate = (total - last[1]) / max(now - last[0], 1e-9)
            last[:] = [now, total]
            show(progress_line(recorder.writer, now - start, rate))

        timers.append(node.create_timer(progress_interval_s, report, clock=steady))
    recorder.poll_topics()
    try:
        spin_until_stopped(executor, stop)
    finally:
        for timer in timers:
            node.destroy_timer(timer)


def _size(text: str) -> int:
    units = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30}
    match = re.fullmatch(r"(\d+)\s*([KMG]?)i?B?", text.strip(), re.IGNORECASE)
    if not match:
        raise argparse.ArgumentTypeError(f"{text!r} is not a size like 1000000, 500K or 2G")
    return int(match[1]) * units[match[2].upper()]


def _regex(text: str) -> re.Pattern[str]:
    try:
        return re.compile(text)
    except re.error as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a regular expression: {exc}") from None


def parser() -> argparse.ArgumentParser:
    """The bag-record command line."""
    p = argparse.ArgumentParser(
        prog="bag-record",
        description="Record ROS 2 topics to a rosbag2-style MCAP bag (DIR/metadata.yaml, "
        "DIR/DIR_0.mcap). Records all topics unless topics or --regex are given.",
        epilog="ROS arguments go after --ros-args. ROS_DOMAIN_ID and "
        "ROS_AUTOMATIC_DISCOVERY_RANGE are taken from the environment.",
    )
    p.add_argument("topics", nargs="*", help="topic names to record")
    p.add_argument("-a", "--all", action="store_true", help="record all topics (the default)")
    p.add_argument(
        "-e", "--regex", type=_regex, help="record topics matching this regular expression"
    )
    p.add_argument(
        "-x", "--exclude", type=_regex, help="do not record topics matching this expression"
    )
    p.add_argument("-o", "--output", type=Path, help="bag directory (default rosbag2_<time>)")
    p.add_argument("--compression-format", choices=[c for c in COMPRESSIONS if c], default="")
    p.add_argument("--max-bag-size", type=_size, default=0, help="split at this size (bytes)")
    p.add_argument("--max-bag-duration", type=float, default=0.0, help="split after seconds")
    p.add_argument(
        "--qos-depth",
        type=int,
        default=DEFAULT_DEPTH,
        help=f"subscription queue depth (default {DEFAULT_DEPTH})",
    )
    p.add_argument("--poll-interval", type=float, default=1.0, help="graph poll period (s)")
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run bag-record; returns the exit code."""
    return run_cli("bag-record", lambda: _record(list(sys.argv[1:] if argv is None else argv)))


def _record(argv: list[str]) -> int:
    from leveling_common.node_main import StopSignals

    args = parser().parse_args(without_ros_args("bag-record", argv))
    if args.all and (args.topics or args.regex):
        parser().error("--all excludes topic names and --regex")
    out = args.output or Path(datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    # Nothing is on disk before writer.open(): a usage or ROS error leaves no half bag.
    writer = BagWriter(
        out,
        compression=args.compression_format,
        max_bag_size=args.max_bag_size,
        max_bag_duration_s=args.max_bag_duration,
    )
    # A signal once ROS is up gives a finished (maybe empty) bag. The recorder has no
    # parameters; fewer entities make every executor wait cheaper.
    with (
        StopSignals() as stop,
        ros_node("bag-record", argv, stop, "bag_recorder", start_parameter_services=False) as node,
    ):
        _record_with(node, writer, args, stop)
    print(f"bag-record: wrote {out} ({sum(writer.counts.values())} messages)", file=sys.stderr)
    return 0


def _record_with(
    node: Node, writer: BagWriter, args: argparse.Namespace, stop: StopSignals
) -> None:
    from rclpy.executors import SingleThreadedExecutor

    recorder = Recorder(
        node,
        writer,
        topics=args.topics,
        regex=args.regex,
        exclude=args.exclude,
        depth=args.qos_depth,
    )
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    tty = sys.stderr.isatty()
    show = None if args.no_progress else _progress_printer(tty)
    try:
        writer.open()
        # A signal only ends the spin: no exception lands inside a write.
        with stop.waking(node, executor):
            run(
                executor,
                recorder,
                stop,
                poll_interval_s=args.poll_interval,
                progress=show,
                progress_interval_s=1.0 if tty else 10.0,
            )
    finally:
        # A write error (a full disk) ends the spin as a BagError; close() then closes the
        # file as it is and raises the one line that names the file, the cause and the fix.
        recorder.destroy()
        executor.shutdown()
        writer.close()
    if show:
        print(file=sys.stderr)


def _progress_printer(tty: bool) -> Callable[[str], None]:
    def show(line: str) -> None:
        print(("\r\x1b[K" if tty else "") + line, end="" if tty else "\n", file=sys.stderr)

    return show


if __name__ == "__main__":
    sys.exit(main())
