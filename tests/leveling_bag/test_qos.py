"""The recorder adapts each subscription to what the publishers offer."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import yaml

from leveling_bag.reader import BagReader
from leveling_bag.record import Recorder
from leveling_bag.writer import BagWriter

from .helpers import poll_until, spin_until


def _qos(reliability: str, durability: str = "volatile") -> Any:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=10,
        reliability=ReliabilityPolicy[reliability.upper()],
        durability=DurabilityPolicy[durability.upper()],
    )


def test_best_effort_and_transient_local_publishers_are_recorded(
    ros_context: Any, tmp_path: Path
) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray, String

    pub_node = rclpy.create_node("publisher", context=ros_context)
    rec_node = rclpy.create_node("recorder", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(pub_node)
    executor.add_node(rec_node)
    sensor = pub_node.create_publisher(Float64MultiArray, "/sensor", _qos("best_effort"))
    latched = pub_node.create_publisher(String, "/latched", _qos("reliable", "transient_local"))
    latched.publish(String(data="published before the recorder existed"))
    bag = tmp_path / "qos"
    with BagWriter(bag) as writer:
        recorder = Recorder(rec_node, writer, topics=["/sensor", "latched"])
        assert poll_until(executor, recorder, 2)
        assert spin_until(executor, lambda: sensor.get_subscription_count() == 1)
        for i in range(5):
            sensor.publish(Float64MultiArray(data=[float(i)]))
            assert spin_until(executor, lambda i=i: writer.counts["/sensor"] == i + 1)
        assert spin_until(executor, lambda: writer.counts["/latched"] == 1)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    offered = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in info["topics_with_message_count"]
    }
    assert [(q["reliability"], q["durability"]) for q in offered["/sensor"]] == [
        ("best_effort", "volatile")
    ]
    assert [(q["reliability"], q["durability"]) for q in offered["/latched"]] == [
        ("reliable", "transient_local")
    ]
    # rosbags in directory mode returns nothing when the yaml QoS differs from the channel's.
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        counts = Counter(c.topic for c, _, _ in reader.messages())
    assert counts == {"/sensor": 5, "/latched": 1}
    with BagReader(bag) as reader:
        assert [msg.data for _, msg in reader.decoded(["/latched"])] == [
            "published before the recorder existed"
        ]
        assert [list(msg.data) for _, msg in reader.decoded(["/sensor"])] == [
            [float(i)] for i in range(5)
        ]


def test_subscription_follows_a_best_effort_publisher_joining_later(
    ros_context: Any, tmp_path: Path
) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import ReliabilityPolicy
    from std_msgs.msg import String

    node = rclpy.create_node("graph", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    reliable = node.create_publisher(String, "/mixed", _qos("reliable"))
    with BagWriter(tmp_path / "mixed") as writer:
        recorder = Recorder(node, writer, topics=["/mixed"])
        assert spin_until(executor, lambda: recorder.poll_topics() == ["/mixed"])
        best_effort = node.create_publisher(String, "/mixed", _qos("best_effort"))
        assert spin_until(executor, lambda: recorder.poll_topics() == ["/mixed"])
        sub_qos = node.get_subscriptions_info_by_topic("/mixed")[0].qos_profile
        assert sub_qos.reliability == ReliabilityPolicy.BEST_EFFORT
        assert spin_until(executor, lambda: best_effort.get_subscription_count() == 1)
        best_effort.publish(String(data="from best effort"))
        reliable.publish(String(data="from reliable"))
        assert spin_until(executor, lambda: writer.counts["/mixed"] == 2)
