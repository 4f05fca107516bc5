"""Rig, sensor and controller nodes in one rclpy context, stepped in lockstep with /clock.

The rig node runs without its wall timer and publishes /clock; the controller runs on sim
time, so its 50 Hz timer fires from /clock. ``advance`` steps the rig by one 10 ms physics
step and spins until the step's messages have gone round the loop: simulated time runs
several times faster than real time and every run sees the same message order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from angle_sensor_sim.node import AngleSensorSimNode
from cable_rig_sim.node import CableRigSimNode
from leveling_controller.node import STATUS_NAME, LevelingControllerNode

STEP_S = 0.01
SPINS_PER_STEP = 10  # callbacks per step: about 4, plus 3 every sample and 4 every tick


class Loop:
    """The three nodes plus a probe that records every topic and can inject messages."""

    def __init__(
        self,
        context: Any,
        initial_tilt_deg: tuple[float, float] = (5.8, 2.7),
        controller_params: dict[str, Any] | None = None,
    ) -> None:
        rig_params = {
            "wall_timer": False,
            "publish_clock": True,
            "initial_tilt_deg": list(initial_tilt_deg),
        }
        ctl_params = {"use_sim_time": True, **(controller_params or {})}
        self.rig = CableRigSimNode(context=context, parameter_overrides=_params(rig_params))
        self.sensor = AngleSensorSimNode(context=context, parameter_overrides=_params({"seed": 1}))
        self.controller = LevelingControllerNode(
            context=context, parameter_overrides=_params(ctl_params)
        )
        self.probe = Node("probe", context=context)
        self.true_deg: list[tuple[float, np.ndarray]] = []
        self.measured_deg: list[tuple[float, np.ndarray]] = []
        self.unit_pos_m: list[np.ndarray] = []
        self.commands: list[list[float]] = []
        self.outputs: list[list[float]] = []
        self.states: list[tuple[float, str, int, str]] = []  # (t, state, level, message)
        sub = self.probe.create_subscription
        sub(Vector3Stamped, "/rig/inclination", self._on_measured, qos_profile_sensor_data)
        sub(Float64MultiArray, "/rig/position_commands", self._on_command, 100)
        sub(Float64MultiArray, "/leveling/output", lambda m: self.outputs.append(list(m.data)), 100)
        sub(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)
        self.inject_pub = self.probe.create_publisher(
            Vector3Stamped, "/rig/inclination", qos_profile_sensor_data
        )
        self.joint_pub = self.probe.create_publisher(JointState, "/rig/joint_states", 10)
        self.enable_client = self.probe.create_client(SetBool, "/leveling_controller/enable")
        self.executor = SingleThreadedExecutor(context=context)
        self._sensor_on = True
        for node in (self.rig, self.sensor, self.controller, self.probe):
            self.executor.add_node(node)
        self.spin_until(lambda: self.rig.count_subscribers("/rig/imu") >= 1)
        self.spin_until(lambda: self.controller.count_publishers("/rig/inclination") >= 2)
        self.spin_until(lambda: self.rig.count_publishers("/rig/position_commands") >= 1)
        self.spin_until(self.enable_client.service_is_ready)

    # ------------------------------------------------------------------ recording
    def _on_measured(self, msg: Vector3Stamped) -> None:
        self.measured_deg.append((self.rig.sim_time_s, np.degrees([msg.vector.x, msg.vector.y])))

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.commands.append(list(msg.data))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name == STATUS_NAME:
                values = {kv.key: kv.value for kv in s.values}
                self.states.append((self.rig.sim_time_s, values["state"], s.level[0], s.message))

    # ------------------------------------------------------------------ driving
    def spin_until(self, done: Callable[[], bool], max_spins: int = 2000) -> None:
        for _ in range(max_spins):
            if done():
                return
            self.executor.spin_once(timeout_sec=0.005)
        raise AssertionError("condition not reached")

    def advance(self, seconds: float, each_step: Callable[[float], None] | None = None) -> None:
        """Run the loop for ``seconds`` of simulated time."""
        for _ in range(round(seconds / STEP_S)):
            self.rig.advance(STEP_S)
            # Ground truth straight from the rig (the topic is the rig's own tests' job).
            now = self.rig.sim_time_s
            self.true_deg.append((now, np.degrees(self.rig.rig.true_tilt_rad)))
            self.unit_pos_m.append(self.rig.rig.unit_pos_m)
            if each_step is not None:
                each_step(now)
            # The round trip: IMU -> sensor -> sample, /clock -> controller tick -> command.
            for _ in range(SPINS_PER_STEP):
                self.executor.spin_once(timeout_sec=0.0)

    def sensor_enabled(self, on: bool) -> None:
        """Take the sensor node out of (or back into) the loop: a sensor that stops."""
        if on and not self._sensor_on:
            self.executor.add_node(self.sensor)
        elif not on and self._sensor_on:
            self.executor.remove_node(self.sensor)
        self._sensor_on = on

    def inject(self, theta_deg: tuple[float, float]) -> None:
        msg = Vector3Stamped()
        msg.vector.x, msg.vector.y = (math.radians(v) for v in theta_deg)
        self.inject_pub.publish(msg)

    def enable(self, on: bool) -> str:
        future = self.enable_client.call_async(SetBool.Request(data=on))
        self.spin_until(future.done)
        return future.result().message

    # ------------------------------------------------------------------ results
    def state(self) -> str:
        return self.controller.policy.state.value

    def series(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        rows = self.true_deg if which == "true" else self.measured_deg
        return np.array([t for t, _ in rows]), np.array([v for _, v in rows])

    def close(self) -> None:
        self.executor.shutdown()
        for node in (self.rig, self.sensor, self.controller, self.probe):
            node.destroy_node()


def _params(values: dict[str, Any]) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]
