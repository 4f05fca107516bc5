"""Benchmark of the bag tools: recording rate without a drop, replay throughput and timing.

Run: ``.venv/bin/python -m tests.benchmarks.bench_bag``. Prints one figure a line.

- Recording: ``bag-record`` and a publisher, each its own process as in a real run
  (localhost discovery, a private domain id). The publisher sends a numbered
  Float64MultiArray stream at a fixed rate for a few seconds; a rate passes when the bag
  holds every message. The rate rises until one drops; the highest passing one is reported.
- Writer: the in-process write path alone (what the recorder costs besides DDS and rclpy).
- Replay: ``Player`` publishing a 100k-message bag as fast as it can (reading, scheduling
  and publishing), and its timing error at rate 1 on a 100 Hz stream.
- Reading for training: ``BagReader.messages`` of the angle and joint-state topics of
  bags/manual_session (CRC-checked, only the chunks holding them, no global heap) against
  the previous path measured in the same run: mcap's SeekingReader.iter_messages in log-time
  order (its global heap over every message), which BagReader used before.
"""

from __future__ import annotations

import itertools
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from leveling_common.interface import ISOLATED_DOMAIN_IDS

PUBLISHER = """
import sys, time
import rclpy
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node("bench_publisher")
pub = node.create_publisher(Float64MultiArray, "/bench", QoSProfile(depth=1000))
deadline = time.monotonic() + 30
while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.05)
time.sleep(1.5)  # the recorder's subscription matched: let discovery settle
msg = Float64MultiArray(data=[0.0] * 8)
sent, n = 0, int(rate * seconds)
start = time.monotonic()
while sent < n:
    due = int((time.monotonic() - start) * rate) + 1
    while sent < min(due, n):
        msg.data[0] = float(sent)
        pub.publish(msg)
        sent += 1
    time.sleep(0.0005)
achieved = n / (time.monotonic() - start)
time.sleep(1.0)  # reliable delivery of the tail
print(sent, achieved, flush=True)
"""


def _env() -> dict[str, str]:
    return dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=str(random.choice(ISOLATED_DOMAIN_IDS)),
    )


def record_trial(rate: float, seconds: float, workdir: Path) -> tuple[int, int, float]:
    """Record ``rate`` msg/s for ``seconds``; returns (sent, recorded, achieved send rate)."""
    from leveling_bag.reader import BagReader

    env = _env()
    bag = workdir / f"rate_{int(rate)}"
    recorder = subprocess.Popen(
        [sys.executable, "-m", "leveling_bag.record", "-o", str(bag), "/bench",
         "--no-progress", "--poll-interval", "0.2"],
        env=env, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        out = subprocess.run(
            [sys.executable, "-c", PUBLISHER, str(rate), str(seconds)],
            env=env, capture_output=True, text=True, timeout=120, check=True,
        ).stdout.split()  # fmt: skip
    finally:
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=60)
    with BagReader(bag) as reader:
        recorded = reader.counts.get("/bench", 0)
    return int(out[0]), recorded, float(out[1])


def max_record_rate(workdir: Path, seconds: float = 4.0) -> float:
    """Raise the rate step by step until a trial drops a message."""
    best = 0.0
    for rate in (5000, 10000, 20000, 30000, 40000, 60000):
        sent, recorded, achieved = record_trial(rate, seconds, workdir)
        ok = recorded == sent
        print(
            f"record  {rate:>7.0f} msg/s target, {achieved:>7.0f} sent/s: "
            f"{recorded}/{sent} recorded {'ok' if ok else 'DROPPED'}"
        )
        if not ok:
            break
        best = achieved
        if achieved < 0.9 * rate:
            print("record  (the publisher process cannot send faster)")
            break
    return best


def writer_rate(workdir: Path, n: int = 200_000) -> float:
    """Messages per second through BagWriter.write (64-byte payloads, zstd chunks)."""
    from leveling_bag.topic import Topic
    from leveling_bag.writer import BagWriter

    data = bytes(64)
    with BagWriter(workdir / "writer", compression="zstd") as writer:
        writer.add_topic(Topic("/bench", "std_msgs/msg/Float64MultiArray"))
        start = time.perf_counter()
        for i in range(n):
            writer.write("/bench", data, i * 1000, i * 1000)
        elapsed = time.perf_counter() - start
    return n / elapsed


def _synthetic_bag(path: Path, n: int, period_ns: int) -> None:
    import struct

    from leveling_bag.topic import Topic
    from leveling_bag.writer import BagWriter

    with BagWriter(path) as writer:
        writer.add_topic(Topic("/bench", "std_msgs/msg/Float64MultiArray"))
        for i in range(n):
            cdr = b"\x00\x01\x00\x00" + struct.pack("<IIIId", 0, 0, 1, 0, float(i))
            writer.write("/bench", cdr, 10**18 + i * period_ns, 0)


def replay(workdir: Path) -> tuple[float, float, float]:
    """(reader msg/s, player msg/s at an unbounded rate, median interval error at rate 1)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    from leveling_bag.play import Player
    from leveling_bag.reader import BagReader

    fast, timed = workdir / "fast", workdir / "timed"
    _synthetic_bag(fast, 100_000, 1_000_000)
    _synthetic_bag(timed, 201, 10_000_000)
    with BagReader(fast) as reader:
        start = time.perf_counter()
        count = sum(1 for _ in reader.messages())
        read_rate = count / (time.perf_counter() - start)
    context = Context()
    rclpy.init(context=context, domain_id=random.choice(ISOLATED_DOMAIN_IDS))
    try:
        node = rclpy.create_node("bench_player", context=context)
        with BagReader(fast) as reader:
            player = Player(node, reader, rate=1e9)
            start = time.perf_counter()
            player.play()
            play_rate = player.published / (time.perf_counter() - start)
        received: list[int] = []
        listener = rclpy.create_node("bench_listener", context=context)
        listener.create_subscription(
            Float64MultiArray, "/bench", lambda _m, info: received.append(
                info["received_timestamp"]), 100
        )  # fmt: skip
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        import threading

        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        with BagReader(timed) as reader:
            player = Player(node, reader, rate=1.0)
            player.wait_for_subscribers(5.0, lambda: False)
            player.play()
        time.sleep(0.2)
        executor.shutdown()
        intervals = [b - a for a, b in itertools.pairwise(received)]
        error = statistics.median(abs(dt - 10_000_000) for dt in intervals) / 10_000_000
    finally:
        context.try_shutdown()
    return read_rate, play_rate, error


SESSION = Path(__file__).resolve().parents[2] / "bags" / "manual_session"
TRAINING_TOPICS = ["/rig/inclination", "/rig/joint_states"]


def _previous_reader(bag: Path, topics: list[str]) -> int:
    """The baseline: BagReader.messages before CRC checks and chunk selection, as it was."""
    from mcap.reader import SeekingReader

    from leveling_bag.reader import BagMessage, BagReader

    with BagReader(bag) as reader:
        files, names = reader.files, reader.topics
    count = 0
    for path in files:
        with path.open("rb") as stream:
            for _, channel, m in SeekingReader(stream).iter_messages(
                topics=topics, log_time_order=True
            ):
                BagMessage(channel.topic, names[channel.topic].type, m.log_time, m.publish_time,
                           m.data)  # fmt: skip
                count += 1
    return count


def _reader(bag: Path, topics: list[str]) -> int:
    from leveling_bag.reader import BagReader

    with BagReader(bag) as reader:
        return sum(1 for _ in reader.messages(topics))


def training_read(repeats: int = 3) -> tuple[int, float, float]:
    """(messages, previous msg/s, BagReader msg/s): best of ``repeats``, interleaved."""
    best = {_previous_reader: 0.0, _reader: 0.0}
    count = 0
    for _ in range(repeats):
        for read in best:
            start = time.perf_counter()
            count = read(SESSION, TRAINING_TOPICS)
            best[read] = max(best[read], count / (time.perf_counter() - start))
    return count, best[_previous_reader], best[_reader]


def main() -> None:
    """Run every figure and print it."""
    if SESSION.is_dir():
        count, before, after = training_read()
        print(
            f"read    {after:,.0f} msg/s BagReader.messages(angle, joints) of {SESSION.name} "
            f"({count} messages) vs {before:,.0f} msg/s previous path (mcap log-time heap): "
            f"{after / before:.1f}x"
        )
    with tempfile.TemporaryDirectory(prefix="bench_bag_") as tmp:
        workdir = Path(tmp)
        print(f"writer  {writer_rate(workdir):,.0f} msg/s through BagWriter.write (zstd)")
        read_rate, play_rate, error = replay(workdir)
        print(f"replay  {read_rate:,.0f} msg/s read (BagReader.messages)")
        print(f"replay  {play_rate:,.0f} msg/s published (Player, unbounded rate)")
        print(f"replay  median interval error {error:.2%} at rate 1 (100 Hz, 2 s)")
        best = max_record_rate(workdir)
        print(f"record  highest sustained rate without a drop: {best:,.0f} msg/s")


if __name__ == "__main__":
    main()
