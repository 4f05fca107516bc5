"""ROS 2 adapter of the inclinometer model: node ``angle_sensor_sim`` (``angle-sensor-sim``).

Subscribes /rig/imu (its linear_acceleration is the specific force at the mount) and
publishes /rig/inclination (geometry_msgs/Vector3Stamped, rad: x = theta_x, y = theta_y)
with sensor-data QoS at ``rate_hz``, stamped with the IMU sample it was taken from. The
model runs on the IMU stamps, so it follows simulated time without use_sim_time.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from angle_sensor_sim.model import (
    MAX_BIAS_DEG,
    MIN_RESOLUTION_DEG,
    Inclinometer,
    InclinometerParams,
)

STATUS_NAME = "angle_sensor_sim: inclinometer"

_DESCRIPTIONS = {
    "rate_hz": ("output rate, Hz", (0.1, 1000.0)),
    "noise_std_deg": ("white noise std per output sample, deg", (0.0, 10.0)),
    "resolution_deg": (
        f"quantisation step, deg (0 = none, else at least {MIN_RESOLUTION_DEG})",
        (0.0, 1.0),
    ),
    "bias_deg": (
        f"[theta_x, theta_y] constant bias, deg, each within +-{MAX_BIAS_DEG}",
        (-MAX_BIAS_DEG, MAX_BIAS_DEG),
    ),
    "lowpass_hz": ("cut-off of the internal first-order low-pass, Hz", (0.01, 1000.0)),
    "range_deg": ("measuring range, +- deg (saturates)", (0.1, 90.0)),
    "dropout_probability": ("probability that an output sample is lost", (0.0, 0.99)),
    "gravity_m_s2": ("g used to turn specific force into an angle, m/s^2", (1.0, 20.0)),
    "half_length_m": ("half of the worktable's long side (mount diagonals), m", (0.01, 10.0)),
    "half_width_m": ("half of the worktable's short side (mount diagonals), m", (0.01, 10.0)),
}


class AngleSensorSimNode(Node):
    """Turns /rig/imu into /rig/inclination through the inclinometer model."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("angle_sensor_sim", **kwargs)
        defaults = InclinometerParams()
        for f in dataclasses.fields(InclinometerParams):
            text, rng = _DESCRIPTIONS[f.name]
            value = getattr(defaults, f.name)
            lo, hi = rng
            # rclpy enforces the range of a double only; InclinometerParams checks the bias.
            desc = ParameterDescriptor(
                description=text,
                floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)],
            )
            if isinstance(value, tuple):
                desc.type = ParameterType.PARAMETER_DOUBLE_ARRAY
                value = [float(v) for v in value]
            else:
                desc.type = ParameterType.PARAMETER_DOUBLE
                value = float(value)
            self.declare_parameter(f.name, value, desc)
        self.declare_parameter(
            "seed",
            0,
            ParameterDescriptor(
                description="random seed of noise and dropouts",
                integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1)],
            ),
        )
        self._model = Inclinometer(self._params(), self._seed())
        self._published = 0
        self._failed = 0  # samples the model could not process (dropped)
        self._nan_warned = False
        self._pub = self.create_publisher(
            Vector3Stamped, "/rig/inclination", qos_profile_sensor_data
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Imu, "/rig/imu", self._on_imu, qos_profile_sensor_data)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(1.0, self._publish_diagnostics)

    @property
    def model(self) -> Inclinometer:
        """The inclinometer model in use."""
        return self._model

    def _on_imu(self, msg: Imu) -> None:
        t_s = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        acc = msg.linear_acceleration
        try:
            reading_deg = self._model.update(t_s, np.array([acc.x, acc.y, acc.z]))
        except Exception as error:  # a bad sample must never take the node down
            self._failed += 1
            if self._failed == 1:  # once: a failing stream would flood the log
                self.get_logger().error(f"dropping /rig/imu samples the model fails on: {error!r}")
            return
        if reading_deg is None:
            if self._model.rejected_inputs and not self._nan_warned:
                self._nan_warned = True  # once: a NaN stream would flood the log
                self.get_logger().warning("ignoring /rig/imu samples with non-finite values")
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
            name=STATUS_NAME,
            message=message,
            hardware_id="angle_sensor_sim",
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    def _params(self, changes: dict[str, Any] | None = None) -> InclinometerParams:
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(InclinometerParams):
            v = (changes or {}).get(f.name, self.get_parameter(f.name).value)
            kwargs[f.name] = float(v) if isinstance(v, int | float) else tuple(map(float, v))
        return InclinometerParams(**kwargs)

    def _seed(self) -> int:
        return int(self.get_parameter("seed").value)

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            self._params({p.name: p.value for p in params})
        except (TypeError, ValueError) as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        del params  # any change rebuilds the model: filter and sample clock restart
        self._model = Inclinometer(self._params(), self._seed())
        self.get_logger().info(f"inclinometer parameters: {self._model.params}")


def main(args: list[str] | None = None) -> None:
    """Entry point of ``angle-sensor-sim``; standard ``--ros-args`` are honoured.

    Exits with code 2 and a one-line reason on stderr when a parameter is bad.
    """
    try:
        rclpy.init(args=args)
    except Exception as error:  # rcl's own error type is private: bad --ros-args
        print(f"angle_sensor_sim: cannot start: {error}".splitlines()[0], file=sys.stderr)
        sys.exit(2)
    node = None
    try:
        try:
            node = AngleSensorSimNode()
        except (TypeError, ValueError, ParameterException) as error:
            print(f"angle_sensor_sim: {error}".splitlines()[0], file=sys.stderr)
            sys.exit(2)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
