"""bag-record as a process: SIGTERM finalises the bag; after SIGKILL, bag-recover keeps all but
the last moments (at most about a second)."""

from __future__ import annotations

import itertools
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from leveling_bag import recover
from leveling_bag.errors import BagError
from leveling_bag.reader import BagReader
from leveling_common.interface import ISOLATED_DOMAIN_IDS

pytestmark = pytest.mark.slow  # recorder processes killed mid-run

TOPIC = "/rig/inclination"
# 100 Hz Vector3Stamped with vector.x = sequence number, until killed.
PUBLISHER = """
import rclpy
from geometry_msgs.msg import Vector3Stamped
rclpy.init()
node = rclpy.create_node("inclination_publisher")
pub = node.create_publisher(Vector3Stamped, "/rig/inclination", 10)
seq = iter(range(10**9))
def tick():
    msg = Vector3Stamped()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.vector.x = float(next(seq))
    pub.publish(msg)
node.create_timer(0.01, tick)
rclpy.spin(node)
"""


def _command(name: str) -> list[str]:
    script = Path(sys.executable).with_name(name)
    module = "leveling_bag." + name.removeprefix("bag-")
    return [str(script)] if script.exists() else [sys.executable, "-m", module]


def _sequence(bag: Path) -> list[tuple[int, int]]:
    """(sequence number, log time) of every message, read by rosbags from the directory."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return [
            (int(reader.deserialize(raw, c.msgtype).vector.x), t) for c, t, raw in reader.messages()
        ]


def _wait_for_chunks(path: Path, size: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not (path.exists() and path.stat().st_size > size):
        assert time.monotonic() < deadline, f"{path} did not grow (no discovery?)"
        time.sleep(0.1)


@pytest.fixture(scope="module")
def killed_and_stopped(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("kill")
    env = dict(
        os.environ,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=str(random.choice(ISOLATED_DOMAIN_IDS)),
    )
    publisher = subprocess.Popen([sys.executable, "-c", PUBLISHER], env=env)
    recorders = {
        name: subprocess.Popen(
            [*_command("bag-record"), "-o", str(tmp / name), TOPIC, "--no-progress"],
            env=env,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("killed", "stopped")
    }
    try:
        for name in recorders:
            _wait_for_chunks(tmp / name / f"{name}_0.mcap", 4000)
        time.sleep(2.0)  # several chunks on disk, one open
        killed_at_ns = time.time_ns()
        recorders["killed"].kill()
        recorders["stopped"].send_signal(signal.SIGTERM)
        results = {name: p.communicate(timeout=30) for name, p in recorders.items()}
    finally:
        publisher.kill()
        publisher.wait()
        for p in recorders.values():
            p.kill()
    return {
        "tmp": tmp,
        "killed_at_ns": killed_at_ns,
        "codes": {name: p.returncode for name, p in recorders.items()},
        "stderr": {name: err for name, (_, err) in results.items()},
    }


def test_sigterm_finalises_the_bag(killed_and_stopped: dict) -> None:
    bag = killed_and_stopped["tmp"] / "stopped"
    assert killed_and_stopped["codes"]["stopped"] == 0
    assert "Traceback" not in killed_and_stopped["stderr"]["stopped"]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    seq = [s for s, _ in _sequence(bag)]
    assert info["message_count"] == len(seq) > 100
    assert seq == list(range(seq[0], seq[0] + len(seq)))  # no message lost on the way


def test_sigkill_then_recover_keeps_all_but_the_last_second(killed_and_stopped: dict) -> None:
    bag = killed_and_stopped["tmp"] / "killed"
    assert killed_and_stopped["codes"]["killed"] == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match="cut off"):
        BagReader(bag).open()

    assert recover.main([str(bag)]) == 0
    assert (bag / "killed_0.mcap.damaged").exists()
    records = _sequence(bag)
    seq = [s for s, _ in records]
    assert len(seq) > 100
    assert seq == list(range(seq[0], seq[0] + len(seq)))  # complete up to the cut
    lost_s = (killed_and_stopped["killed_at_ns"] - records[-1][1]) / 1e9
    assert lost_s < 1.0, f"{lost_s:.2f} s lost"
    # The recorder still running then says how many messages the kill cost: at most ~1 s (100).
    other = _sequence(killed_and_stopped["tmp"] / "stopped")
    lost = [s for s, t in other if s > seq[-1] and t <= killed_and_stopped["killed_at_ns"]]
    assert len(lost) <= 110, f"{len(lost)} messages lost"
    assert recover.main([str(bag)]) == 0  # again: now intact, left alone
    assert list(itertools.islice(_sequence(bag), 3)) == records[:3]
