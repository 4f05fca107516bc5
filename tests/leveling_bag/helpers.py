"""Shared pieces of the bag tests: messages of the project's types, plain-value views, spinning."""

from __future__ import annotations

import array
import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np


def plain(x: Any) -> Any:
    """A message (rclpy, rosbags or mcap_ros2 object) as nested dicts/lists of Python values.

    Makes messages decoded by different libraries comparable: byte fields become ints,
    numpy and array.array sequences become lists.
    """
    if hasattr(x, "get_fields_and_field_types"):
        return {k: plain(getattr(x, k)) for k in x.get_fields_and_field_types()}
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        # ROS field names are lower case; rosbags also lists constants (upper case).
        fields = (f.name for f in dataclasses.fields(x) if f.name.islower() and f.name[0] != "_")
        return {name: plain(getattr(x, name)) for name in fields}
    if hasattr(x, "__slots__") and hasattr(x, "__dict__"):  # mcap_ros2 dynamic types
        return {k: plain(getattr(x, k)) for k in x.__slots__}
    if isinstance(x, bytes | bytearray):
        return x[0] if len(x) == 1 else list(x)
    if isinstance(x, list | tuple | array.array | np.ndarray):
        return [plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def sample_messages(i: int) -> dict[str, Any]:
    """One message per test topic; ``i`` varies the content."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    cmd = Float64MultiArray(data=[0.001 * i, -0.002 * i, 1e-9, 3.5])
    cmd.layout.dim = [MultiArrayDimension(label="units", size=2, stride=2)]
    inc = Vector3Stamped()
    inc.header.stamp.sec, inc.header.stamp.nanosec = 1000 + i, 123_456_789
    inc.header.frame_id = "payload"
    inc.vector.x, inc.vector.y = 0.01 * i, -0.02 * i
    joints = JointState()  # empty arrays: the serialize_message trap on every other message
    joints.header.stamp.sec = 2000 + i
    if i % 2:
        joints.name = ["unit_x", "unit_y"]
        joints.position = [0.1 * i, -0.1 * i]
        joints.velocity = [0.0, 0.5]
    imu = Imu()
    imu.header.stamp.sec, imu.header.frame_id = 3000 + i, "imu_link"
    imu.orientation.w = 1.0
    imu.angular_velocity.z = 0.25 * i
    imu.linear_acceleration.z = 9.81
    imu.orientation_covariance = [float(k) for k in range(9)]
    status = DiagnosticStatus(level=bytes([i % 4]), name="leveling_controller", message="LEVEL")
    status.hardware_id = "rig"
    status.values = [KeyValue(key="state", value=f"s{i}")]
    diag = DiagnosticArray(status=[status])
    diag.header.stamp.sec = 4000 + i
    return {
        "/rig/position_commands": cmd,
        "/rig/inclination": inc,
        "/rig/joint_states": joints,
        "/rig/imu": imu,
        "/diagnostics": diag,
    }


def spin_until(executor: Any, done: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Spin until ``done()`` or the timeout (a bound on a hang, not a timed assertion)."""
    deadline = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


def poll_until(executor: Any, recorder: Any, count: int) -> bool:
    """Poll the graph and spin until the recorder has subscribed to ``count`` topics."""

    def done() -> bool:
        recorder.poll_topics()
        return len(recorder.recorded_topics) == count

    return spin_until(executor, done)


class _Publisher:
    def __init__(self, sink: list[bytes]) -> None:
        self.sink = sink

    def publish(self, data: bytes) -> None:
        self.sink.append(bytes(data))

    def get_subscription_count(self) -> int:
        return 1


class CaptureNode:
    """What Player needs of a node; keeps every published payload."""

    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def create_publisher(self, *_args: Any) -> _Publisher:
        return _Publisher(self.sent)
