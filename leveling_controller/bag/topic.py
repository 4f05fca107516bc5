"""The record of one recorded topic, shared by the writer, reader and tools."""

from __future__ import annotations

from typing import Any, NamedTuple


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
