"""The sensor node refuses parameters the model cannot run on and survives a failing sample."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from angle_sensor_sim.node import STATUS_NAME, AngleSensorSimNode
from tests.ros_harness import Nodes


class Sensor(Nodes):
    """The sensor node and a probe that publishes /rig/imu and listens to its outputs."""

    def __init__(self, context: Any) -> None:
        super().__init__(context)
        self.node = self.add(AngleSensorSimNode(context=context))
        self.imu = self.probe.create_publisher(Imu, "/rig/imu", qos_profile_sensor_data)
        self.got: list[Vector3Stamped] = []
        self.diag: list[DiagnosticArray] = []
        sub = self.probe.create_subscription
        sub(Vector3Stamped, "/rig/inclination", self.got.append, qos_profile_sensor_data)
        sub(DiagnosticArray, "/diagnostics", self.diag.append, 10)
        self.spin_until(lambda: self.imu.get_subscription_count() > 0)

    def publish(self, sec: int) -> None:
        msg = Imu()
        msg.header.stamp.sec = sec
        msg.linear_acceleration.z = 9.81
        self.imu.publish(msg)


@pytest.fixture
def sensor(ros_context: Any) -> Iterator[Sensor]:
    s = Sensor(ros_context)
    try:
        yield s
    finally:
        s.close()


def test_parameters_that_would_overflow_the_quantisation_are_refused(sensor: Sensor) -> None:
    for name, value in (("resolution_deg", 1e-310), ("bias_deg", [1e307, 0.0])):
        result = sensor.node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and name in result.reason, (name, result.reason)
    bias = sensor.node.describe_parameter("bias_deg").floating_point_range[0]
    assert (bias.from_value, bias.to_value) == (-90.0, 90.0)
    sensor.publish(10)
    sensor.spin_until(lambda: len(sensor.got) == 1)


def test_a_sample_the_model_fails_on_is_dropped_and_counted(
    sensor: Sensor, monkeypatch: pytest.MonkeyPatch
) -> None:
    model = sensor.node.model
    update = model.update

    def overflowing(t_s: float, force: Any) -> Any:
        if t_s < 11.0:
            raise OverflowError("cannot convert float infinity to integer")
        return update(t_s, force)

    monkeypatch.setattr(model, "update", overflowing)
    sensor.publish(10)  # fails inside the model: must not escape the callback
    sensor.publish(11)
    sensor.spin_until(lambda: len(sensor.got) == 1)  # the next sample goes through
    sensor.node._publish_diagnostics()
    sensor.spin_until(lambda: bool(sensor.diag))
    status = next(s for s in sensor.diag[-1].status if s.name == STATUS_NAME)
    assert "1 IMU samples dropped" in status.message
    assert {kv.key: kv.value for kv in status.values}["failed_samples"] == "1"


def test_a_misaligned_mount_reads_a_level_payload_as_tilted(sensor: Sensor) -> None:
    # SensorErrors as ROS parameters: rotated about x by 0.5 deg, a level payload reads
    # theta_x = asin(z . R e_x), which is 0.5 deg scaled by the diagonal's direction.
    ok = sensor.node.set_parameters([Parameter("misalignment_deg", value=[0.5, 0.0, 0.0])])
    assert ok[0].successful and sensor.node.model.errors.misalignment_deg == (0.5, 0.0, 0.0)
    bad = sensor.node.set_parameters([Parameter("misalignment_deg", value=[11.0, 0.0, 0.0])])
    assert not bad[0].successful
    for sec in range(10, 16):
        sensor.publish(sec)
    sensor.spin_until(lambda: len(sensor.got) >= 1)
    reading_deg = [math.degrees(sensor.got[-1].vector.x), math.degrees(sensor.got[-1].vector.y)]
    assert max(abs(v) for v in reading_deg) > 0.1  # level, yet the mount reads a tilt
    assert sensor.node.describe_parameter("drift_deg_per_sqrt_s").floating_point_range
