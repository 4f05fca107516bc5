"""``leveling-view``: one rig set's topics, live in Foxglove, over a WebSocket server.

    leveling-view [--ros-args -r __ns:=/cellA -p port:=8765 -p host:=127.0.0.1]

A node that subscribes to the set's scene, angles, joint states, commands, output and
/diagnostics (names relative, so a namespace moves it with its set) and forwards each
message's CDR bytes as they came, on a channel with the type's ros2msg schema, through a
foxglove-sdk WebSocket server (subprotocol ``foxglove.sdk.v1``). In Foxglove: Open
connection -> Foxglove WebSocket -> the URL it prints; then import
``leveling_bringup/config/foxglove_layout.json``. A channel nobody subscribes to forwards
nothing. A port in use or a bad parameter is one line and exit code 2.
"""

from __future__ import annotations

import functools
import sys
import time
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from leveling_bag.schema import message_class, message_definition
from leveling_common import interface as wire
from leveling_common.node_main import NodeSpec

# What a viewer of one set shows, with the ROS type of each.
TOPICS = {
    wire.SCENE: "visualization_msgs/msg/MarkerArray",
    wire.BODY_TRANSFORM: "geometry_msgs/msg/TransformStamped",
    wire.INCLINATION: "geometry_msgs/msg/Vector3Stamped",
    wire.TRUE_INCLINATION: "geometry_msgs/msg/Vector3Stamped",
    wire.JOINT_STATES: "sensor_msgs/msg/JointState",
    wire.POSITION_COMMANDS: "std_msgs/msg/Float64MultiArray",
    wire.OUTPUT: "std_msgs/msg/Float64MultiArray",
    wire.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}
VIEW_NODE = "leveling_view"


class ViewError(ValueError):
    """The view cannot start: a bad parameter or a port that cannot be had."""


class LevelingViewNode(Node):
    """Forwards the set's topics to the Foxglove clients that subscribe to them."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(VIEW_NODE, **kwargs)
        host = self.declare_parameter(
            "host", "127.0.0.1", ParameterDescriptor(description="address to listen on")
        ).value
        port = self.declare_parameter(
            "port", 8765, ParameterDescriptor(description="TCP port (0: a free one)")
        ).value
        if not isinstance(host, str) or not host:
            raise ViewError(f"host must be an address, got {host!r}")
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise ViewError(f"port must be an integer in [0, 65535], got {port!r}")
        import foxglove

        try:
            self.server = foxglove.start_server(
                name=f"leveling-view {self.get_namespace()}",
                host=host,
                port=port,
                supported_encodings=["cdr"],
            )
        except RuntimeError as error:  # foxglove's error type: a port in use, a bad host
            raise ViewError(f"cannot listen on {host}:{port}: {error}") from error
        self.forwarded: dict[str, int] = {}  # per resolved topic
        self.channels: dict[str, Any] = {}  # foxglove.Channel by resolved topic
        for name, type_name in TOPICS.items():
            topic = self.resolve_topic_name(name)
            schema = foxglove.Schema(
                name=type_name, encoding="ros2msg", data=message_definition(type_name).encode()
            )
            channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
            self.channels[topic] = channel
            self.forwarded[topic] = 0
            self.create_subscription(
                message_class(type_name),
                topic,
                functools.partial(self._forward, channel, topic),
                qos_profile_sensor_data,  # best effort takes from reliable and best-effort writers
                raw=True,
            )
        self.url = f"ws://{host}:{self.server.port}"
        print(f"leveling-view: open {self.url} in Foxglove (Open connection, Foxglove WebSocket)")
        sys.stdout.flush()

    def _forward(self, channel: Any, topic: str, raw: bytes) -> None:
        if channel.has_sinks():  # some client subscribes: else nothing is sent
            channel.log(bytes(raw), log_time=time.time_ns())
            self.forwarded[topic] += 1

    def destroy_node(self) -> None:
        self.server.stop()
        for channel in self.channels.values():
            channel.close()
        super().destroy_node()


# Started by ``leveling-view`` (leveling_bringup.view_main).
NODE_SPEC = NodeSpec(LevelingViewNode, (ViewError, ParameterException))
