"""bag-play: publish a bag's messages with their original timing, like ``ros2 bag play``.

`Player` is the core: a node, an open `BagReader` and the options; `play()` publishes the
recorded wire bytes at log time / rate, optionally publishing /clock from the bag's time so
that use_sim_time nodes follow it, and returns when done (or when told to stop).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from . import schema
from .cli import ros_node, run_cli, without_ros_args
from .errors import BagError
from .reader import BagReader, Damage, damage_summary
from .topic import Topic, keep_last_qos

if TYPE_CHECKING:
    from rclpy.node import Node
    from rclpy.publisher import Publisher
    from rclpy.qos import QoSProfile

_SLICE_S = 0.05  # longest uninterrupted sleep: how quickly a stop request is noticed


def replay_qos(topic: Topic, depth: int = 100) -> QoSProfile:
    """The publisher QoS for a recorded topic: what its publishers offered when recorded."""
    offered = topic.offered_qos
    reliable = all(q.get("reliability") != "best_effort" for q in offered)
    latched = bool(offered) and all(q.get("durability") == "transient_local" for q in offered)
    return keep_last_qos(depth, reliable=reliable, latched=latched)


class Player:
    """Publishes the messages of an open bag with their recorded timing.

    Args:
        node: Node that owns the publishers.
        bag: An open bag.
        rate: Playback speed factor (2.0: twice as fast).
        topics: Play only these topics (all when None).
        start_offset_s: Skip this many seconds from the start of the bag.
        remap: Topic renames, recorded name -> published name.
        clock_hz: Publish /clock from bag time at this rate (0: no /clock).
        loop: Start again at the end, until stopped.
        max_gap_s: A log-time gap longer than this is skipped, not waited for (a bad
            timestamp must not stall playback for hours).
    """

    def __init__(
        self,
        node: Node,
        bag: BagReader,
        *,
        rate: float = 1.0,
        topics: Collection[str] | None = None,
        start_offset_s: float = 0.0,
        remap: Mapping[str, str] | None = None,
        clock_hz: float = 0.0,
        loop: bool = False,
        max_gap_s: float = 60.0,
    ) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise BagError(f"rate must be a positive number, got {rate}")
        if not (math.isfinite(start_offset_s) and start_offset_s >= 0):
            raise BagError(f"start offset must be a number of seconds >= 0, got {start_offset_s}")
        if not (math.isfinite(clock_hz) and clock_hz >= 0):
            raise BagError(f"clock rate must be a number of Hz >= 0, got {clock_hz}")
        if not max_gap_s > 0:
            raise BagError(f"max gap must be a number of seconds > 0, got {max_gap_s}")
        if unknown := set(topics or ()) - set(bag.topics):
            raise BagError(f"{bag.path} has no topic {', '.join(sorted(unknown))}")
        self.node = node
        self.bag = bag
        self.rate = rate
        self.topics = sorted(topics) if topics is not None else sorted(bag.topics)
        self.start_ns = bag.start_ns + int(start_offset_s * 1e9)
        self.clock_period_ns = int(1e9 / clock_hz) if clock_hz > 0 else 0
        self.loop = loop
        self.max_gap_ns = max_gap_s * 1e9
        remap = remap or {}
        self._publishers = {
            name: self._publisher(bag.topics[name], remap.get(name, name)) for name in self.topics
        }
        self._clock: Publisher | None = None
        if self.clock_period_ns:
            from rclpy.qos import QoSProfile
            from rosgraph_msgs.msg import Clock

            self._clock = node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
        self.published = 0

    def _publisher(self, topic: Topic, name: str) -> Publisher:
        from rclpy.exceptions import NameValidationException

        cls = schema.message_class(topic.type)
        try:
            return self.node.create_publisher(cls, name, replay_qos(topic))
        except NameValidationException as exc:
            what = topic.name if name == topic.name else f"{topic.name} as {name!r}"
            why = str(exc).splitlines()[0].rstrip(":")  # the next lines repeat the name
            raise BagError(f"cannot publish {what}: {why}") from None

    def play(self, should_stop: Callable[[], bool] = lambda: False) -> int:
        """Publish until the bag ends (or forever with loop) or `should_stop()`.

        Returns:
            Messages published.
        """
        while True:
            finished = self._play_once(should_stop)
            if not (self.loop and finished) or should_stop():
                return self.published

    def wait_for_subscribers(self, timeout_s: float, should_stop: Callable[[], bool]) -> None:
        """Wait until every topic has a subscriber (or timeout), so early messages arrive."""
        deadline = time.monotonic() + timeout_s
        publishers = list(self._publishers.values())
        while time.monotonic() < deadline and not should_stop():
            if all(p.get_subscription_count() for p in publishers):
                return
            time.sleep(_SLICE_S)

    def _play_once(self, should_stop: Callable[[], bool]) -> bool:
        wall0 = time.monotonic_ns()
        next_clock = wall0
        previous_ns, skipped_ns = self.start_ns, 0
        for m in self.bag.messages(self.topics, start_ns=self.start_ns):
            if m.log_time_ns - previous_ns > self.max_gap_ns:
                skipped_ns += m.log_time_ns - previous_ns
            previous_ns = m.log_time_ns
            due = wall0 + int((m.log_time_ns - skipped_ns - self.start_ns) / self.rate)
            while True:
                now = time.monotonic_ns()
                if self._clock is not None and now >= next_clock:
                    bag_ns = self.start_ns + skipped_ns + int((now - wall0) * self.rate)
                    self._publish_clock(bag_ns)
                    next_clock = now + self.clock_period_ns
                if should_stop():
                    return False
                if now >= due:
                    break
                wake = min(due, next_clock) if self._clock is not None else due
                time.sleep(min((wake - now) / 1e9, _SLICE_S))
            self._publishers[m.topic].publish(m.data)
            self.published += 1
        return True

    def _publish_clock(self, bag_ns: int) -> None:
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
        assert self._clock is not None
        self._clock.publish(msg)


def survey(
    bag: BagReader, topics: Collection[str] | None, start_ns: int, max_gap_ns: float
) -> tuple[int, list[tuple[int, int]]]:
    """Read what a playback will play once, before it starts: damage shows up now (a
    `BagError`, or the bag's ``on_damage``), not halfway through.

    Returns:
        The number of messages and the log-time gaps above ``max_gap_ns`` as
        (log time after the gap, gap length), in ns.
    """
    count, gaps, previous_ns = 0, [], start_ns
    for m in bag.messages(topics, start_ns=start_ns):
        if m.log_time_ns - previous_ns > max_gap_ns:
            gaps.append((m.log_time_ns, m.log_time_ns - previous_ns))
        previous_ns = m.log_time_ns
        count += 1
    return count, gaps


def _remap(text: str) -> tuple[str, str]:
    old, sep, new = text.partition(":=")
    if not (sep and old and new):
        raise argparse.ArgumentTypeError(f"{text!r} is not a remap like /old:=/new")
    return old, new


def parser() -> argparse.ArgumentParser:
    """The bag-play command line."""
    p = argparse.ArgumentParser(
        prog="bag-play",
        description="Publish a bag's messages with their recorded timing, like ros2 bag play.",
        epilog="ROS arguments go after --ros-args. ROS_DOMAIN_ID and "
        "ROS_AUTOMATIC_DISCOVERY_RANGE are taken from the environment.",
    )
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    p.add_argument("-r", "--rate", type=float, default=1.0, help="speed factor (default 1)")
    p.add_argument("-l", "--loop", action="store_true", help="play again and again")
    p.add_argument("--topics", nargs="+", help="play only these topics")
    p.add_argument("--start-offset", type=float, default=0.0, help="skip seconds from the start")
    p.add_argument("--remap", type=_remap, nargs="+", default=[], help="rename: /old:=/new")
    p.add_argument(
        "--clock",
        type=float,
        nargs="?",
        const=100.0,
        default=0.0,
        metavar="HZ",
        help="publish /clock from bag time (default 100 Hz when given)",
    )
    p.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=1.0,
        metavar="S",
        help="wait up to S seconds for discovery before the first message (default 1)",
    )
    p.add_argument(
        "--max-gap",
        type=float,
        default=60.0,
        metavar="S",
        help="skip log-time gaps longer than S seconds instead of waiting (default 60)",
    )
    p.add_argument(
        "--skip-damaged",
        action="store_true",
        help="play every intact chunk of a damaged bag (default: refuse it)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run bag-play; returns the exit code."""
    return run_cli("bag-play", lambda: _play(list(sys.argv[1:] if argv is None else argv)))


def _play(argv: list[str]) -> int:
    from leveling_common.node_main import StopSignals

    args = parser().parse_args(without_ros_args("bag-play", argv))
    skipped: list[Damage] = []
    count = 0
    on_damage = skipped.append if args.skip_damaged else None
    with StopSignals() as stop, BagReader(args.bag, on_damage=on_damage) as bag:
        _survey(bag, args, skipped)
        with ros_node("bag-play", argv, stop, "bag_player") as node:
            if stop.requested:  # asked to stop while rclpy started: make no publishers
                return _stopped(count, args.bag)
            player = Player(
                node,
                bag,
                rate=args.rate,
                topics=args.topics,
                start_offset_s=args.start_offset,
                remap=dict(args.remap),
                clock_hz=args.clock,
                loop=args.loop,
                max_gap_s=args.max_gap,
            )
            # The player sleeps in short slices: it sees a signal between two messages.
            player.wait_for_subscribers(args.wait_for_subscribers, lambda: bool(stop.requested))
            count = player.play(lambda: bool(stop.requested))
    return _stopped(count, args.bag)


def _stopped(count: int, bag: Path) -> int:
    print(f"bag-play: published {count} messages from {bag}", file=sys.stderr)
    return 0


def _survey(bag: BagReader, args: argparse.Namespace, skipped: list[Damage]) -> None:
    """Refuse a damaged bag, or say what --skip-damaged skips; say which gaps are skipped."""
    if not args.max_gap > 0:
        raise BagError(f"--max-gap must be a number of seconds > 0, got {args.max_gap}")
    offset_s = args.start_offset if math.isfinite(args.start_offset) else 0.0  # Player checks
    start_ns = bag.start_ns + int(max(offset_s, 0.0) * 1e9)
    try:
        _, gaps = survey(bag, args.topics, start_ns, args.max_gap * 1e9)
    except BagError as exc:
        raise BagError(f"{exc} (or play its intact chunks with --skip-damaged)") from None
    if skipped:
        print(
            f"bag-play: skipping {damage_summary(skipped)}: "
            f"{'; '.join(str(d) for d in skipped[:2])}{'; ...' if len(skipped) > 2 else ''}",
            file=sys.stderr,
        )
    if gaps:
        total_s = sum(gap for _, gap in gaps) / 1e9
        first_at, first = gaps[0]
        print(
            f"bag-play: {len(gaps)} log-time gaps above --max-gap {args.max_gap:g} s "
            f"({total_s:.1f} s in all, the first {first / 1e9:.1f} s before "
            f"{first_at / 1e9:.3f}): skipped, not waited for",
            file=sys.stderr,
        )


if __name__ == "__main__":
    sys.exit(main())
