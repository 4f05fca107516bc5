"""ROS 2 adapter of the levelling policy: node ``leveling_controller`` (``leveling-controller``).

Subscribes /rig/inclination (sensor-data QoS, rad) and /rig/joint_states; publishes
/rig/position_commands (absolute targets, m), /leveling/output (the network's change and
its interval, m) and /diagnostics; offers /leveling_controller/enable (std_srvs/SetBool).
All behaviour is in ``leveling_controller.policy``: this module converts units (rad -> deg
in, mm -> m out) and messages, once, and runs the policy on a timer at ``rate_hz``.

With ``use_sim_time`` the timer and the sample clock follow /clock. A missing or invalid
model file ends the process at start-up with a one-line reason and exit code 2.
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, fields
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from leveling_controller.policy import (
    NETWORKS,
    Decision,
    LevelingPolicy,
    PolicyConfig,
    State,
    load_inverse_model,
    model_source,
)
from t2fnn_core import ModelFileError

STATUS_NAME = "leveling_controller: leveling"
JOINTS = ("unit_x", "unit_y")
_LEVELS = {
    State.LEVELING: DiagnosticStatus.OK,
    State.LEVEL: DiagnosticStatus.OK,
    State.HOLD: DiagnosticStatus.WARN,
    State.DISABLED: DiagnosticStatus.WARN,
    State.FAULT: DiagnosticStatus.ERROR,
}
# Tuning parameters: one per PolicyConfig field, settable at run time, validated together.
_TUNING = {
    "step_fraction": ("fraction of the network's change commanded ahead of the units", 1e-3, 1.0),
    "filter_window_s": ("moving-average window over the angle samples, s", 0.01, 10.0),
    "warmup_s": ("samples needed (s) before the first decision after start or HOLD", 1e-3, 10.0),
    "level_enter_deg": ("LEVEL when the averaged |theta| is below this on both axes", 1e-3, 6.0),
    "level_exit_deg": ("back to LEVELING when the averaged |theta| exceeds this", 1e-3, 6.0),
    "fault_limit_deg": ("FAULT when the averaged |theta| exceeds this (network universe)", 0.1, 30),
    "spike_limit_deg": ("FAULT at once on a single sample beyond this", 0.1, 90.0),
    "sample_timeout_s": ("HOLD when no angle sample arrived for this long, s", 0.01, 60.0),
    "unit_stroke_m": ("targets are clipped to +- this, m", 1e-3, 1.0),
}


class LevelingControllerNode(Node):
    """Runs the T2FNN (or T1FNN) inverse controller in closed loop with the rig."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("leveling_controller", **kwargs)
        self._declare()
        network = str(self.get_parameter("network").value)
        model_path = str(self.get_parameter("model_path").value)
        self.model = load_inverse_model(model_path, network)
        self.policy = LevelingPolicy(
            self.model, self._config(), enabled=bool(self.get_parameter("enabled").value)
        )
        self._model_name = model_source(model_path)
        self._joint_pos_m: np.ndarray | None = None
        self._joint_time_s = -math.inf
        self._bad_joint_states = 0
        self._received = {"samples": 0, "joint_states": 0}
        self._last_target_m: np.ndarray | None = None
        self._last_decision: Decision | None = None
        self._next_diag_s = -math.inf

        self._cmd_pub = self.create_publisher(Float64MultiArray, "/rig/position_commands", 10)
        self._out_pub = self.create_publisher(Float64MultiArray, "/leveling/output", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(
            Vector3Stamped, "/rig/inclination", self._on_inclination, qos_profile_sensor_data
        )
        self.create_subscription(JointState, "/rig/joint_states", self._on_joints, 10)
        self.create_service(SetBool, "/leveling_controller/enable", self._on_enable)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(1.0 / float(self.get_parameter("rate_hz").value), self._tick)
        self.get_logger().info(
            f"{network} from {self._model_name}, {self.get_parameter('rate_hz').value:g} Hz, "
            f"step fraction {self.policy.config.step_fraction:g}"
        )

    # ------------------------------------------------------------------ parameters
    def _declare(self) -> None:
        def desc(text: str, read_only: bool = False, **extra: Any) -> ParameterDescriptor:
            return ParameterDescriptor(description=text, read_only=read_only, **extra)

        self.declare_parameter(
            "model_path",
            "",
            desc(
                "model file (JSON); empty: the shipped trained model, else the paper preset", True
            ),
        )
        self.declare_parameter(
            "network", "t2fnn", desc(f"which network runs: {' or '.join(NETWORKS)}", True)
        )
        self.declare_parameter(
            "rate_hz",
            50.0,
            desc(
                "control rate, Hz (each new angle sample is used at the next tick)",
                True,
                floating_point_range=[FloatingPointRange(from_value=1.0, to_value=1000.0)],
            ),
        )
        self.declare_parameter("enabled", True, desc("levelling enabled at start-up", True))
        self.declare_parameter(
            "joint_timeout_s",
            0.5,
            desc(
                "unit positions older than this count as missing (HOLD), s",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)],
            ),
        )
        self.declare_parameter(
            "diagnostics_period_s",
            1.0,
            desc(
                "period of /diagnostics reports (also sent at once on a state change), s",
                floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)],
            ),
        )
        defaults = PolicyConfig()
        for name, (text, lo, hi) in _TUNING.items():
            self.declare_parameter(
                name,
                float(getattr(defaults, name)),
                desc(
                    text,
                    type=ParameterType.PARAMETER_DOUBLE,
                    floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)],
                ),
            )
        network = self.get_parameter("network").value
        if network not in NETWORKS:
            raise ValueError(
                f"parameter network must be one of {', '.join(NETWORKS)}, got {network!r}"
            )

    def _config(self, changes: dict[str, Any] | None = None) -> PolicyConfig:
        values = {f.name: float(self.get_parameter(f.name).value) for f in fields(PolicyConfig)}
        values.update({k: float(v) for k, v in (changes or {}).items() if k in values})
        return PolicyConfig(**values)

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            self._config({p.name: p.value for p in params})
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        if any(p.name in _TUNING for p in params):
            self.policy.reconfigure(self._config())
            self.get_logger().info(f"policy reconfigured: {asdict(self.policy.config)}")

    # ------------------------------------------------------------------ inputs
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_inclination(self, msg: Vector3Stamped) -> None:
        self._received["samples"] += 1
        theta_deg = (math.degrees(msg.vector.x), math.degrees(msg.vector.y))
        self.policy.add_sample(self._now_s(), theta_deg)

    def _on_joints(self, msg: JointState) -> None:
        self._received["joint_states"] += 1
        names = list(msg.name)
        try:
            pos = np.array([msg.position[names.index(j)] for j in JOINTS], dtype=float)
        except (ValueError, IndexError):
            pos = np.full(2, math.nan)
        if not np.all(np.isfinite(pos)):
            self._bad_joint_states += 1
            if self._bad_joint_states == 1:  # once: a bad stream would flood the log
                self.get_logger().warning(
                    f"ignoring joint states without finite {' and '.join(JOINTS)} positions"
                )
            return
        self._joint_pos_m, self._joint_time_s = pos, self._now_s()

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        response.message = self.policy.enable(bool(request.data))
        response.success = True
        self.get_logger().info(f"enable({bool(request.data)}): {response.message}")
        self._tick()  # act (stop the units) and report now, not at the next tick
        return response

    # ------------------------------------------------------------------ control
    def _tick(self) -> None:
        now = self._now_s()
        fresh = now - self._joint_time_s <= float(self.get_parameter("joint_timeout_s").value)
        decision = self.policy.step(now, self._joint_pos_m if fresh else None)
        if decision.target_m is not None:
            self._cmd_pub.publish(Float64MultiArray(data=decision.target_m.tolist()))
            self._last_target_m = decision.target_m
        if decision.u_mm is not None and decision.u_interval_mm is not None:
            lower, upper = decision.u_interval_mm
            u_m = np.array([decision.u_mm[0], decision.u_mm[1], lower[0], upper[0]])
            u_m = np.append(u_m, [lower[1], upper[1]]) * 1e-3
            self._out_pub.publish(Float64MultiArray(data=u_m.tolist()))
        previous = self._last_decision
        self._last_decision = decision
        changed = previous is None or previous.state is not decision.state
        if changed:
            self._log_state(decision)
        if changed or now >= self._next_diag_s:
            self._next_diag_s = now + float(self.get_parameter("diagnostics_period_s").value)
            self._publish_diagnostics(decision)

    def _log_state(self, decision: Decision) -> None:
        # One call site per severity: rclpy refuses a severity change at one call site.
        log, level = self.get_logger(), _LEVELS[decision.state]
        text = f"{decision.state}: {decision.reason}"
        if level == DiagnosticStatus.ERROR:
            log.error(text)
        elif level == DiagnosticStatus.WARN:
            log.warning(text)
        else:
            log.info(text)

    def _publish_diagnostics(self, decision: Decision) -> None:
        level = _LEVELS[decision.state]
        if decision.saturated and level == DiagnosticStatus.OK:
            level = DiagnosticStatus.WARN
        values = {
            "state": str(decision.state),
            "reason": decision.reason,
            "network": str(self.get_parameter("network").value),
            "model": self._model_name,
            "theta_filtered_deg": _fmt(decision.theta_filtered_deg),
            "u_mm": _fmt(decision.u_mm),
            "unit_pos_m": _fmt(self._joint_pos_m),
            "last_target_m": _fmt(self._last_target_m),
            "samples_received": str(self._received["samples"]),
            "joint_states_received": str(self._received["joint_states"]),
            "rejected_samples": str(self.policy.rejected_samples),
            "bad_joint_states": str(self._bad_joint_states),
        }
        status = DiagnosticStatus(
            level=level,
            name=STATUS_NAME,
            message=f"{decision.state}: {decision.reason}",
            hardware_id="leveling_controller",
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)


def _fmt(values: Any) -> str:
    if values is None:
        return "-"
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def main(args: list[str] | None = None) -> None:
    """Entry point of ``leveling-controller``; standard ``--ros-args`` are honoured.

    Exits with code 2 and a one-line reason on stderr when the model or a parameter is bad.
    """
    try:
        rclpy.init(args=args)
    except Exception as error:  # rcl's own error type is private: bad --ros-args
        print(f"leveling_controller: cannot start: {error}".splitlines()[0], file=sys.stderr)
        sys.exit(2)
    node = None
    try:
        try:
            node = LevelingControllerNode()
        except (ModelFileError, ValueError, ParameterException) as error:
            print(f"leveling_controller: {error}", file=sys.stderr)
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
