"""The record of one recorded topic, shared by the writer, reader and tools."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:  # rclpy is imported where a function needs it: reading a bag needs no ROS
    from rclpy.qos import QoSProfile


class Topic(NamedTuple):
    """A topic as a bag stores it.

    Attributes:
        name: Fully qualified topic name, e.g. ``/rig/imu``.
        type: Message type, e.g. ``sensor_msgs/msg/Imu``.
        offered_qos: The QoS profiles its publishers offered (rosbag2 version 9 dicts).
        type_hash: RIHS01 type hash, empty when unknown.
    """

    name: str
    type: str
    offered_qos: tuple[dict[str, Any], ...] = ()
    type_hash: str = ""


def keep_last_qos(depth: int, *, reliable: bool, latched: bool) -> QoSProfile:
    """A keep-last QoS profile: the one shape both the recorder and the player build."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
