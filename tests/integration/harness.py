"""Rig, sensor and controller nodes in one rclpy context, stepped in lockstep with /clock.

The rig node runs without its wall timer and publishes /clock; the controller runs on sim
time, so its 50 Hz timer fires from /clock. ``advance`` steps the rig by one 10 ms physics
step and spins until the step's messages have gone round the loop: simulated time runs
several times faster than real time and every run sees the same message order.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from angle_sensor_sim.node import AngleSensorSimNode
from cable_rig_sim.node import CableRigSimNode
from leveling_common import interface as wire
from leveling_controller.imu_input import rotation_rpy
from leveling_controller.node import LevelingControllerNode
from tests.ros_harness import Nodes, namespaced, params

STEP_S = 0.01
MOUNTED_IMU = "imu_mounted"
FORWARD_COMMANDS = "forward_position_controller/commands"
SPINS_PER_STEP = 10  # callbacks per step: about 4, plus 3 every sample and 4 every tick
LATE_SPINS = 200  # then up to 0.2 s more for what a busy machine delivers late


class ForwardCommandController:
    """A stand-in for ros2_control's forward command controller, as it behaves: it takes
    std_msgs/Float64MultiArray on ``<name>/commands``, one value per configured joint in its
    configured order, rejects (and here counts) a command of any other size, and passes a
    good one on to its hardware, the simulated rig, in the rig's joint order [x, y]."""

    def __init__(self, node: Any, joints: tuple[str, ...]) -> None:
        self.joints = joints
        self.received = 0
        self.rejected: list[list[float]] = []
        self._rig_order = [joints.index(n) for n in wire.JOINT_NAMES]
        self._pub = node.create_publisher(Float64MultiArray, wire.POSITION_COMMANDS, 10)
        node.create_subscription(Float64MultiArray, FORWARD_COMMANDS, self._on_command, 10)

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.received += 1
        if len(msg.data) != len(self.joints):
            self.rejected.append(list(msg.data))
            return
        self._pub.publish(Float64MultiArray(data=[msg.data[i] for i in self._rig_order]))


class Loop(Nodes):
    """The three nodes plus a probe that records every topic and can inject messages.

    With ``namespace`` the whole set runs under it, on its own clock ``<namespace>/clock``.
    Without ``sensor`` there is no sensor node (a controller reading the IMU, ``input:=imu``).
    ``imu_mount_rpy_deg``: an IMU mounted rotated on the table; the probe relays the rig's
    IMU as that IMU measures it on ``imu_mounted``, and the controller reads it there.
    ``forward_controller_joints``: a stand-in ros2_control forward command controller with
    these joints sits between the controller and the rig (`ForwardCommandController`).
    """

    def __init__(
        self,
        context: Any,
        initial_tilt_deg: tuple[float, float] = (5.8, 2.7),
        controller_params: dict[str, Any] | None = None,
        namespace: str = "",
        engine: str = "native",
        sensor: bool = True,
        imu_mount_rpy_deg: tuple[float, float, float] | None = None,
        forward_controller_joints: tuple[str, ...] | None = None,
    ) -> None:
        super().__init__(context, namespace)
        rig_params = {
            "wall_timer": False,
            "publish_clock": True,
            "initial_tilt_deg": list(initial_tilt_deg),
            "engine": engine,
        }
        ctl_params = {"use_sim_time": True, **(controller_params or {})}
        args = namespaced(namespace, f"{namespace}/clock" if namespace else "")
        common = {"context": context, "cli_args": args}
        self.rig = self.add(CableRigSimNode(parameter_overrides=params(rig_params), **common))
        if sensor:
            self.sensor = self.add(
                AngleSensorSimNode(parameter_overrides=params({"seed": 1}), **common)
            )
        remaps = []
        self.forward: ForwardCommandController | None = None
        if forward_controller_joints is not None:
            self.forward = ForwardCommandController(self.probe, forward_controller_joints)
            remaps += ["-r", f"{wire.POSITION_COMMANDS}:={FORWARD_COMMANDS}"]
        if imu_mount_rpy_deg is not None:
            self._relay_imu(rotation_rpy(np.radians(imu_mount_rpy_deg)).T)
            remaps += ["-r", f"{wire.IMU}:={MOUNTED_IMU}"]
        self.controller = self.add(
            LevelingControllerNode(
                parameter_overrides=params(ctl_params),
                context=context,
                cli_args=[*args, *remaps],
            )
        )
        self.true_deg: list[tuple[float, np.ndarray]] = []
        self.measured_deg: list[tuple[float, np.ndarray]] = []
        self.unit_pos_m: list[np.ndarray] = []
        self.commands: list[list[float]] = []
        self.outputs: list[Float64MultiArray] = []
        self.states: list[tuple[float, str, int, str]] = []  # (t, state, level, message)
        self.controller_values: list[dict[str, str]] = []  # the key-values of each report
        sub = self.probe.create_subscription
        sub(Vector3Stamped, wire.INCLINATION, self._on_measured, qos_profile_sensor_data)
        sub(Float64MultiArray, wire.POSITION_COMMANDS, self._on_command, 100)
        sub(Float64MultiArray, wire.OUTPUT, self.outputs.append, 100)
        sub(DiagnosticArray, wire.DIAGNOSTICS, self._on_diagnostics, 100)
        self._inject_pub: Any = None  # made on first use: a second angle source is reported
        self.joint_pub = self.probe.create_publisher(JointState, wire.JOINT_STATES, 10)
        self.enable_client = self.probe.create_client(
            SetBool, wire.resolve(wire.ENABLE, namespace or "/", wire.CONTROLLER_NODE)
        )
        self._sensor_on = self._has_sensor = sensor
        self._injected = 0
        self._releases = 0
        incl = self.controller._angles.topic_name
        self.spin_until(lambda: self.rig.count_subscribers(self.rig._imu_pub.topic_name) >= 1)
        self.spin_until(lambda: self.controller.count_publishers(incl) >= 1)
        self.spin_until(lambda: self.rig._commands.get_publisher_count() >= 1)
        self.spin_until(self.enable_client.service_is_ready)

    def _relay_imu(self, table_to_imu: np.ndarray) -> None:
        pub = self.probe.create_publisher(Imu, MOUNTED_IMU, qos_profile_sensor_data)

        def relay(msg: Imu) -> None:
            a = msg.linear_acceleration
            a.x, a.y, a.z = (table_to_imu @ np.array([a.x, a.y, a.z])).tolist()
            pub.publish(msg)

        self.probe.create_subscription(Imu, wire.IMU, relay, qos_profile_sensor_data)

    # ------------------------------------------------------------------ recording
    def _on_measured(self, msg: Vector3Stamped) -> None:
        self.measured_deg.append((self.rig.sim_time_s, np.degrees([msg.vector.x, msg.vector.y])))

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.commands.append(list(msg.data))
        self._releases += not msg.data  # the rig does not count a release

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name == self.controller.status_name:
                values = {kv.key: kv.value for kv in s.values}
                self.controller_values.append(values)
                self.states.append((self.rig.sim_time_s, values["state"], s.level[0], s.message))

    # ------------------------------------------------------------------ driving
    def spin_until(self, done: Callable[[], bool], max_spins: int = 2000) -> None:
        super().spin_until(done, max_spins, timeout_sec=0.005)

    def advance(
        self,
        seconds: float,
        each_step: Callable[[float], None] | None = None,
        delivered: Callable[[], Sequence[tuple[int, int]]] | None = None,
    ) -> None:
        """Run the loop for ``seconds`` of simulated time.

        Each step ends once its messages have reached the loop's nodes, and a test's own
        receivers (``delivered``: (sent, taken) counters; each taken grows by its sent):
        the controller decides on a sample when it takes it, so a sample delivered a step
        late on a busy machine would be decided at another sim time than in a quiet run.
        """
        extra = delivered or (lambda: ())
        for _ in range(round(seconds / STEP_S)):
            before, before_extra = self._sent(), extra()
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
            for _ in range(LATE_SPINS):  # a message lost (best effort) must not hang the loop
                if self._delivered(before) and all(
                    taken - taken0 >= sent - sent0
                    for (sent, taken), (sent0, taken0) in zip(extra(), before_extra, strict=True)
                ):
                    break
                self.executor.spin_once(timeout_sec=0.001)

    def _sent(self) -> tuple[int, ...]:
        """Counters of the loop's messages: IMU at the sensor, samples sent and taken,
        commands sent and taken."""
        ctl, rig = self.controller, self.rig
        sensor = (self.sensor._received, self.sensor._published) if self._sensor_on else (0, 0)
        return (
            *sensor,
            self._injected,
            ctl._received["samples"],
            ctl._published["commands"],
            sum(rig._counts.values()) + self._releases,
        )

    def _delivered(self, before: tuple[int, ...]) -> bool:
        """This step's messages have been taken: the rig's IMU by the sensor, the samples
        (the sensor's, injected, or the IMU itself without a sensor) and the commands."""
        imu, published, injected, taken, commanded, obeyed = (
            now - then for now, then in zip(self._sent(), before, strict=True)
        )
        reads_imu = not self._has_sensor and self.controller._imu is not None
        samples = 1 if reads_imu else published
        if self._sensor_on and imu < 1:
            return False
        if taken < samples + injected:
            return False
        return self.forward is not None or obeyed >= commanded

    def sensor_enabled(self, on: bool) -> None:
        """Take the sensor node out of (or back into) the loop: a sensor that stops."""
        if on and not self._sensor_on:
            self.executor.add_node(self.sensor)
        elif not on and self._sensor_on:
            self.executor.remove_node(self.sensor)
        self._sensor_on = on

    def inject(self, theta_deg: tuple[float, float]) -> None:
        if self._inject_pub is None:
            self._inject_pub = self.probe.create_publisher(
                Vector3Stamped, wire.INCLINATION, qos_profile_sensor_data
            )
            incl = self.controller._angles.topic_name
            self.spin_until(lambda: self.controller.count_publishers(incl) >= 2)
        msg = Vector3Stamped()
        msg.vector.x, msg.vector.y = (math.radians(v) for v in theta_deg)
        self._inject_pub.publish(msg)
        self._injected += 1

    def enable(self, on: bool) -> str:
        return self.call(self.enable_client, SetBool.Request(data=on)).message

    # ------------------------------------------------------------------ results
    def state(self) -> str:
        return self.controller.policy.state.value

    def series(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        rows = self.true_deg if which == "true" else self.measured_deg
        return np.array([t for t, _ in rows]), np.array([v for _, v in rows])
