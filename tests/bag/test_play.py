"""bag-play: original timing at rates 1 and 2, topic selection, offset, remap, loop, /clock."""

from __future__ import annotations

import itertools
import statistics
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from leveling_controller.bag.play import Player
from leveling_controller.bag.reader import BagReader
from leveling_controller.bag.topic import Topic
from leveling_controller.bag.writer import BagWriter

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
    intervals = [b - a for a, b in itertools.pairwise(times)]
    # Median interval error: robust to one late wake-up on a loaded machine.
    median_error = statistics.median(abs(dt - expected_ns) for dt in intervals) / expected_ns
    span_error = abs((times[-1] - times[0]) - (N - 1) * expected_ns) / ((N - 1) * expected_ns)
    assert median_error < 0.05, f"median interval error {median_error:.1%} at rate {rate}"
    assert span_error < 0.05, f"span error {span_error:.1%} at rate {rate}"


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
    assert all(T0 <= c <= T0 + N * PERIOD_NS for c in clock)
    # Bag time runs forward within a pass and goes back once, where the loop starts again.
    assert sum(b < a for a, b in itertools.pairwise(clock)) == 1
    assert len(clock) >= 20  # ~50 per pass at 100 Hz over 0.25 s x 2 passes, never fewer than 20
