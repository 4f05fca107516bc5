"""ROS 2 adapter of the inclinometer model: node ``angle_sensor_sim`` (``angle-sensor-sim``).

Subscribes rig/imu (its linear_acceleration is the specific force at the mount) and
publishes rig/inclination (geometry_msgs/Vector3Stamped, rad: x = theta_x, y = theta_y)
with sensor-data QoS at ``rate_hz``, stamped with the IMU sample it was taken from. The
model runs on the IMU stamps, so it follows simulated time without use_sim_time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from angle_sensor_sim.model import (
    MAX_BIAS_DEG,
    MIN_RESOLUTION_DEG,
    Inclinometer,
    InclinometerParams,
    SensorErrors,
    compile_kernels,
)
from leveling_common import interface as wire
from leveling_common import params as ros
from leveling_common.node_main import NodeSpec, events_executor

# The status name of a sensor started without a namespace.
STATUS_NAME = wire.status_name(f"/{wire.SENSOR_NODE}", wire.SENSOR_STATUS)

# InclinometerParams belongs to the pure model: its ROS specs are this table. rclpy
# enforces the range of a double only; InclinometerParams checks the bias elements.
SPECS = {
    "rate_hz": ros.Param("output rate, Hz", (0.1, 1000.0)),
    "noise_std_deg": ros.Param("white noise std per output sample, deg", (0.0, 10.0)),
    "resolution_deg": ros.Param(
        f"quantisation step, deg (0 = none, else at least {MIN_RESOLUTION_DEG})", (0.0, 1.0)
    ),
    "bias_deg": ros.Param(
        f"[theta_x, theta_y] constant bias, deg, each within +-{MAX_BIAS_DEG}",
        (-MAX_BIAS_DEG, MAX_BIAS_DEG),
    ),
    "lowpass_hz": ros.Param("cut-off of the internal first-order low-pass, Hz", (0.01, 1000.0)),
    "range_deg": ros.Param("measuring range, +- deg (saturates)", (0.1, 90.0)),
    "dropout_probability": ros.Param("probability that an output sample is lost", (0.0, 0.99)),
    "gravity_m_s2": ros.Param("g used to turn specific force into an angle, m/s^2", (1.0, 20.0)),
    "half_length_m": ros.Param(
        "half of the worktable's long side (mount diagonals), m", (0.01, 10.0)
    ),
    "half_width_m": ros.Param(
        "half of the worktable's short side (mount diagonals), m", (0.01, 10.0)
    ),
}

# Errors of the installation beyond the datasheet (SensorErrors), off by default.
ERROR_SPECS = {
    "drift_deg_per_sqrt_s": ros.Param(
        "bias instability: random walk of each axis's bias, deg/sqrt(s) (0: none)", (0.0, 1.0)
    ),
    "misalignment_deg": ros.Param(
        "[about x, y, z] rotation of the sensor frame on its mount, deg, each within +-10",
        (-10.0, 10.0),
    ),
}


@dataclass(frozen=True)
class SensorNodeConfig:
    """The node's own settings (the model's are InclinometerParams)."""

    seed: int = field(
        default=0, metadata=ros.param("random seed of noise and dropouts", (0, 2**31 - 1))
    )


class AngleSensorSimNode(Node):
    """Turns /rig/imu into /rig/inclination through the inclinometer model."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(wire.SENSOR_NODE, **kwargs)
        ros.declare(self, InclinometerParams, SPECS)
        ros.declare(self, SensorErrors, ERROR_SPECS)
        ros.declare(self, SensorNodeConfig)
        self._model = self._build()
        self._published = 0
        self._received = 0  # rig/imu messages
        self._failed = 0  # samples the model could not process (dropped)
        self.status_name = wire.status_name(self.get_fully_qualified_name(), wire.SENSOR_STATUS)
        self._pub = self.create_publisher(Vector3Stamped, wire.INCLINATION, qos_profile_sensor_data)
        self._diag_pub = self.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, 10)
        self.create_subscription(Imu, wire.IMU, self._on_imu, qos_profile_sensor_data)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(1.0, self._publish_diagnostics)

    @property
    def model(self) -> Inclinometer:
        """The inclinometer model in use."""
        return self._model

    def destroy_node(self) -> None:
        self.get_logger().info(
            f"stopping: {self._received} received, {self._published} published "
            "(rig/imu samples in, inclination samples out)"
        )
        super().destroy_node()

    def _on_imu(self, msg: Imu) -> None:
        self._received += 1
        t_s = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        acc = msg.linear_acceleration
        try:
            reading_deg = self._model.update(t_s, np.array([acc.x, acc.y, acc.z]))
        except Exception as error:  # a bad sample must never take the node down
            self._failed += 1  # logged once: a failing stream would flood the log
            self.get_logger().error(
                f"dropping rig/imu samples the model fails on: {error!r}", once=True
            )
            return
        if reading_deg is None:
            if self._model.rejected_inputs:  # logged once: a NaN stream would flood the log
                self.get_logger().warning(
                    "ignoring rig/imu samples with non-finite values", once=True
                )
            return
        out = Vector3Stamped()
        out.header = msg.header
        out.vector.x, out.vector.y = (math.radians(v) for v in reading_deg.tolist())
        self._pub.publish(out)
        self._published += 1

    def _publish_diagnostics(self) -> None:
        m = self._model
        problems = []
        if m.rejected_inputs:
            problems.append(f"{m.rejected_inputs} non-finite IMU samples ignored")
        if self._failed:
            problems.append(f"{self._failed} IMU samples dropped: the model failed on them")
        level = DiagnosticStatus.WARN if problems else DiagnosticStatus.OK
        message = "; ".join(problems) or "ok"
        values = {
            "published": self._published,
            "rejected_inputs": m.rejected_inputs,
            "failed_samples": self._failed,
            "dropouts": m.dropouts,
        }
        status = DiagnosticStatus(
            level=level,
            name=self.status_name,
            message=message,
            hardware_id=wire.SENSOR_NODE,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    def _params(self, changes: dict[str, Any] | None = None) -> InclinometerParams:
        return ros.read(self, InclinometerParams, changes)

    def _build(self) -> Inclinometer:
        return Inclinometer(self._params(), self._seed(), ros.read(self, SensorErrors))

    def _seed(self) -> int:
        return int(self.get_parameter("seed").value)

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            changes = {p.name: p.value for p in params}
            self._params(changes)
            ros.read(self, SensorErrors, changes)
        except (TypeError, ValueError) as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        del params  # any change rebuilds the model: filter and sample clock restart
        self._model = self._build()
        self.get_logger().info(f"inclinometer parameters: {self._model.params}")


# Started by ``angle-sensor-sim`` (angle_sensor_sim.main): a bad parameter is one line, exit 2.
# The events executor: a fraction of the CPU of rclpy's wait-set rebuild on every message.
# The model's compiled kernels load before rclpy starts, so that a stop signal need not wait.
NODE_SPEC = NodeSpec(
    AngleSensorSimNode,
    (TypeError, ValueError, ParameterException),
    events_executor,
    prepare=compile_kernels,
)
