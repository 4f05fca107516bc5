"""bag-play: original timing at rates 1 and 2, topic selection, offset, remap, loop, /clock."""

from __future__ import annotations

import itertools
import statistics
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from leveling_bag.play import Player
from leveling_bag.reader import BagReader
from leveling_bag.topic import Topic
from leveling_bag.writer import BagWriter

PERIOD_NS = 25_000_000  # 40 Hz
N = 41  # one second
T0 = 1_700_000_000 * 10**9
STRING = "std_msgs/msg/String"


def _string_cdr(text: str) -> bytes:
    data = text.encode() + b"\x00"
    return b"\x00\x01\x00\x00" + len(data).to_bytes(4, "little") + data


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """/t every 25 ms (text = index), /other every 100 ms."""
    path = tmp_path_factory.mktemp("play") / "timed"
    with BagWriter(path) as writer:
        writer.add_topic(Topic("/t", STRING))
        writer.add_topic(Topic("/other", STRING))
        for i in range(N):
            writer.write("/t", _string_cdr(str(i)), T0 + i * PERIOD_NS, 0)
            if i % 4 == 0:
                writer.write("/other", _string_cdr("o"), T0 + i * PERIOD_NS + 1, 0)
    return path


class Listener:
    """Subscriptions spun in a background thread, keeping (topic, text, receive time ns)."""

    def __init__(self, context: Any, topics: dict[str, Any]) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node("listener", context=context)
        self.received: list[tuple[str, Any, int]] = []
        for topic, cls in topics.items():
            self.node.create_subscription(
                cls, topic, lambda m, info, t=topic: self._keep(t, m, info), 100
            )
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def _keep(self, topic: str, msg: Any, info: dict[str, int]) -> None:
        self.received.append((topic, msg, info["received_timestamp"]))

    def messages(self, topic: str) -> list[Any]:
        return [m for t, m, _ in self.received if t == topic]

    def texts(self, topic: str) -> list[str]:
        return [m.data for m in self.messages(topic)]

    def times(self, topic: str) -> list[int]:
        return [ns for t, _, ns in self.received if t == topic]

    def stop(self) -> None:
        self._executor.shutdown()
        self._thread.join(timeout=5)


@pytest.fixture
def player_node(ros_context: Any) -> Iterator[Any]:
    import rclpy

    node = rclpy.create_node("player", context=ros_context)
    yield node
    node.destroy_node()


def _play(
    node: Any, listener: Listener, bag: Path, topic: str, expect: int, **options: Any
) -> Player:
    """Play until ``expect`` messages are out, and wait until ``topic`` received them."""
    import time

    with BagReader(bag) as reader:
        player = Player(node, reader, **options)
        player.wait_for_subscribers(5.0, lambda: False)
        player.play(lambda: player.published >= expect)
    deadline = time.monotonic() + 5
    while len(listener.texts(topic)) < expect and time.monotonic() < deadline:
        time.sleep(0.01)
    return player


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_keeps_recorded_timing(
    ros_context: Any, player_node: Any, bag: Path, rate: float
) -> None:
    from std_msgs.msg import String

    listener = Listener(ros_context, {"/t": String})
    try:
        _play(player_node, listener, bag, "/t", N, rate=rate, topics=["/t"])
    finally:
        listener.stop()
    assert listener.texts("/t") == [str(i) for i in range(N)]
    times = listener.times("/t")
    expected_ns = PERIOD_NS / rate
    ideal = [i * expected_ns for i in range(N)]  # send times relative to the first message
    # These are medians, so a few late wake-ups on a loaded machine (which make one interval
    # long and the next short) move none of them. A player that ignores timing (intervals
    # near 0) or plays at the wrong rate (off by 50 % or more) fails each one by far.
    # 1. The requirement: the median interval within 5 % of the recorded one.
    intervals = [b - a for a, b in itertools.pairwise(times)]
    interval_error = abs(statistics.median(intervals) - expected_ns) / expected_ns
    assert interval_error < 0.05, f"median interval off by {interval_error:.1%} at rate {rate}"
    # 2. No drift over the whole second, within the same 5 %. Not the first-to-last span:
    # one late first or last delivery moves that by its full delay. The Theil-Sen slope
    # (median over all message pairs) moves only if over a quarter of the messages are late.
    slopes = [
        (tb - ta) / (ib - ia)
        for (ia, ta), (ib, tb) in itertools.combinations(zip(ideal, times, strict=True), 2)
    ]
    speed_error = abs(statistics.median(slopes) - 1)
    assert speed_error < 0.05, f"replay speed off by {speed_error:.1%} at rate {rate}"
    # 3. Each message in its own slot, not in bursts: the median distance from the recorded
    # schedule below a quarter interval (measured with 4 busy processes on 2 cores: < 0.16).
    offset = statistics.median(t - i for t, i in zip(times, ideal, strict=True))
    lateness = statistics.median(abs(t - i - offset) for t, i in zip(times, ideal, strict=True))
    assert lateness < expected_ns / 4, f"off schedule by {lateness / 1e6:.1f} ms at rate {rate}"


def test_topics_offset_and_remap(ros_context: Any, player_node: Any, bag: Path) -> None:
    from std_msgs.msg import String

    listener = Listener(ros_context, {"/renamed": String, "/other": String})
    try:
        _play(
            player_node,
            listener,
            bag,
            "/renamed",
            N - 20,
            rate=4.0,
            topics=["/t"],
            start_offset_s=0.5,
            remap={"/t": "/renamed"},
        )
    finally:
        listener.stop()
    assert listener.texts("/renamed") == [str(i) for i in range(20, N)]
    assert listener.texts("/other") == []


def test_loop_and_clock(ros_context: Any, player_node: Any, bag: Path) -> None:
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    listener = Listener(ros_context, {"/t": String, "/clock": Clock})
    try:
        _play(
            player_node,
            listener,
            bag,
            "/t",
            2 * N,
            rate=4.0,
            topics=["/t"],
            loop=True,
            clock_hz=100,
        )
    finally:
        listener.stop()
    assert listener.texts("/t")[: 2 * N] == [str(i) for i in range(N)] * 2
    clock = [m.clock.sec * 10**9 + m.clock.nanosec for m in listener.messages("/clock")]
    # Bag time, not wall time; a late wake-up may publish a little past the last message.
    assert all(T0 <= c <= T0 + N * PERIOD_NS + 10**9 for c in clock)
    # Bag time runs forward within a pass and goes back only where the loop starts again:
    # at least once, and every step back is a jump from the end of the bag to its start.
    back = [a - b for a, b in itertools.pairwise(clock) if b < a]
    assert back, "bag time never went back at the loop"
    assert all(step > (N - 1) * PERIOD_NS / 2 for step in back), back
    assert len(clock) >= 20  # ~50 per pass at 100 Hz over 0.25 s x 2 passes, never fewer than 20
