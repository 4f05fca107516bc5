"""In-process tests of the rig and sensor nodes, stepped in lockstep through advance()."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from angle_sensor_sim.node import AngleSensorSimNode
from cable_rig_sim.node import STATUS_NAME, CableRigSimNode
from cable_rig_sim.statics import solve_statics
from tests.ros_harness import Nodes, params


class Harness(Nodes):
    """Rig node, sensor node and a probe node on one executor; drives the rig in lockstep."""

    def __init__(self, context: Any) -> None:
        super().__init__(context)
        overrides = {"wall_timer": False, "publish_clock": True, "initial_tilt_deg": [2.0, -1.0]}
        self.rig = self.add(CableRigSimNode(context=context, parameter_overrides=params(overrides)))
        self.sensor = self.add(
            AngleSensorSimNode(context=context, parameter_overrides=params({"noise_std_deg": 0.0}))
        )
        self.got: dict[str, list[Any]] = {k: [] for k in ("imu", "tilt", "joints", "incl", "diag")}
        self.got["clock"] = []
        sub = self.probe.create_subscription
        sub(Imu, "/rig/imu", self.got["imu"].append, 100)
        sub(Vector3Stamped, "/rig/true_inclination", self.got["tilt"].append, 100)
        sub(JointState, "/rig/joint_states", self.got["joints"].append, 100)
        sub(Clock, "/clock", self.got["clock"].append, 100)
        sub(DiagnosticArray, "/diagnostics", self.got["diag"].append, 100)
        sub(Vector3Stamped, "/rig/inclination", self.got["incl"].append, qos_profile_sensor_data)
        self.cmd = self.probe.create_publisher(Float64MultiArray, "/rig/position_commands", 10)
        self.imu_pub = self.probe.create_publisher(Imu, "/rig/imu", 10)
        # Local discovery: the probe must see the rig's subscription before commanding.
        self.spin_until(lambda: self.cmd.get_subscription_count() > 0)
        self.spin_until(lambda: self.rig.count_subscribers("/rig/imu") >= 2)

    def advance(self, steps: int) -> None:
        """Step the rig and deliver everything it published."""
        for _ in range(steps):
            self.rig.advance()
            n = len(self.got["tilt"]) + 1
            self.spin_until(lambda n=n: len(self.got["tilt"]) >= n)
            self.drain()

    def command(self, data: list[float]) -> None:
        count = self.rig_commands()
        self.cmd.publish(Float64MultiArray(data=data))
        self.spin_until(lambda: self.rig_commands() > count)

    def rig_commands(self) -> int:
        return sum(self.rig._counts.values())

    def last_rig_status(self) -> DiagnosticStatus:
        self.drain()
        statuses = [s for m in self.got["diag"] for s in m.status if s.name == STATUS_NAME]
        return statuses[-1]


@pytest.fixture
def h(ros_context: Any) -> Iterator[Harness]:
    harness = Harness(ros_context)
    try:
        yield harness
    finally:
        harness.close()


def test_topics_services_and_types(h: Harness) -> None:
    topics = dict(h.probe.get_topic_names_and_types())
    assert topics["/rig/imu"] == ["sensor_msgs/msg/Imu"]
    assert topics["/rig/true_inclination"] == ["geometry_msgs/msg/Vector3Stamped"]
    assert topics["/rig/inclination"] == ["geometry_msgs/msg/Vector3Stamped"]
    assert topics["/rig/joint_states"] == ["sensor_msgs/msg/JointState"]
    assert topics["/rig/position_commands"] == ["std_msgs/msg/Float64MultiArray"]
    assert topics["/diagnostics"] == ["diagnostic_msgs/msg/DiagnosticArray"]
    assert topics["/clock"] == ["rosgraph_msgs/msg/Clock"]
    services = dict(h.probe.get_service_names_and_types())
    assert services["/rig/reset"] == ["std_srvs/srv/Trigger"]


def test_lockstep_outputs_clock_and_sensor_rate(h: Harness) -> None:
    h.advance(100)  # 1 s of simulated time at 100 Hz
    assert [c.clock.sec + 1e-9 * c.clock.nanosec for c in h.got["clock"]] == pytest.approx(
        [0.01 * (k + 1) for k in range(100)], abs=1e-9
    )
    imu = h.got["imu"][-1]
    assert imu.header.stamp == h.got["clock"][-1].clock
    assert imu.linear_acceleration.z == pytest.approx(9.81, abs=0.05)
    tilt = h.got["tilt"][-1].vector
    assert [tilt.x, tilt.y] == pytest.approx(np.radians([2.0, -1.0]).tolist(), abs=1e-8)
    joints = h.got["joints"][-1]
    assert list(joints.name) == ["unit_x", "unit_y"]
    assert list(joints.position) == [0.0, 0.0] and list(joints.velocity) == [0.0, 0.0]
    incl = h.got["incl"]
    assert len(incl) == 20  # 20 Hz from the IMU stamps
    # Noise-free sensor at rest: the truth to within the 0.01 deg resolution.
    assert math.degrees(incl[-1].vector.x) == pytest.approx(2.0, abs=0.005 + 1e-9)
    assert math.degrees(incl[-1].vector.y) == pytest.approx(-1.0, abs=0.005 + 1e-9)
    assert any(s.name == STATUS_NAME for m in h.got["diag"] for s in m.status)


def test_commands_move_the_units_and_bad_ones_are_rejected_with_a_reason(h: Harness) -> None:
    h.command([0.004, -0.002])
    h.advance(150)
    assert h.rig.rig.unit_pos_m.tolist() == pytest.approx([0.004, -0.002], abs=1e-12)
    assert h.got["joints"][-1].position.tolist() == pytest.approx([0.004, -0.002])
    for bad, reason in (
        ([0.01], "expected 2"),
        ([0.01, 0.0, 0.0], "expected 2"),
        ([math.nan, 0.0], "finite"),
    ):
        h.command(bad)
        status = h.last_rig_status()
        assert status.level == DiagnosticStatus.WARN
        assert "rejected" in status.message and reason in status.message
    assert h.rig.rig.target_pos_m.tolist() == [0.004, -0.002]
    h.command([0.5, -0.01])
    status = h.last_rig_status()
    assert status.level == DiagnosticStatus.WARN and "clamped" in status.message
    assert h.rig.rig.target_pos_m.tolist() == [0.15, -0.01]
    values = {kv.key: kv.value for kv in status.values}
    assert values["commands_rejected"] == "3" and values["commands_clamped"] == "1"


def test_payload_parameters_change_the_rig_at_run_time(h: Harness) -> None:
    rig = h.rig
    before = rig.rig.rest_tilt_rad
    assert rig.set_parameters([Parameter("payload_mass_kg", value=80.0)])[0].successful
    assert rig.rig.params.payload_mass_kg == 80.0
    weights = [10.0, 0.4, 0.0, -0.1]
    assert rig.set_parameters([Parameter("added_weights", value=weights)])[0].successful
    assert rig.rig.params.added_weights == ((10.0, 0.4, 0.0, -0.1),)
    expected = solve_statics(rig.rig.params, np.zeros(2), rig.rig.cog_offset_m).tilt_rad[0]
    assert rig.rig.rest_tilt_rad == pytest.approx(expected, abs=1e-6)
    assert not np.allclose(rig.rig.rest_tilt_rad, before)
    assert "payload changed" in h.last_rig_status().message
    bad = rig.set_parameters([Parameter("added_weights", value=[1.0, 2.0, 3.0])])[0]
    assert not bad.successful and "added_weights" in bad.reason
    assert not rig.set_parameters([Parameter("payload_mass_kg", value=-5.0)])[0].successful
    assert not rig.set_parameters([Parameter("cog_offset_m", value=[0.0, 0.0])])[0].successful
    assert rig.rig.params.payload_mass_kg == 80.0
    # While initial_tilt_deg is set it overrides the x, y of a new cog_offset_m (architecture
    # contract), as /rig/reset would; with the tilt off an explicit CoG replaces it.
    assert rig.set_parameters([Parameter("cog_offset_m", value=[0.0, 0.05, -0.2])])[0].successful
    assert np.degrees(rig.rig.rest_tilt_rad) == pytest.approx([2.0, -1.0], abs=1e-3)
    assert rig.set_parameters([Parameter("initial_tilt_deg", value=[])])[0].successful
    assert rig.rig.cog_offset_m == (0.0, 0.05, -0.2)
    assert rig.set_parameters([Parameter("initial_tilt_deg", value=[1.0, 1.0])])[0].successful
    assert np.degrees(rig.rig.rest_tilt_rad) == pytest.approx([1.0, 1.0], abs=1e-3)


def test_other_parameters_apply_at_reset_and_clock_stays_monotonic(h: Harness) -> None:
    rig = h.rig
    assert rig.set_parameters([Parameter("unit_speed_limit_mps", value=0.02)])[0].successful
    assert rig.set_parameters([Parameter("unit_backlash_mm", value=0.5)])[0].successful
    assert rig.rig.params.unit_speed_limit_mps == 0.01 and rig.rig.unit_backlash_mm == 0.0
    h.advance(50)
    assert "/rig/reset" in h.last_rig_status().message
    client = h.probe.create_client(Trigger, "/rig/reset")
    h.spin_until(client.service_is_ready)
    future = client.call_async(Trigger.Request())
    h.spin_until(future.done)
    assert future.result().success and "unit_speed_limit_mps" in future.result().message
    assert "unit_backlash_mm" in future.result().message and rig.rig.unit_backlash_mm == 0.5
    assert rig.rig.params.unit_speed_limit_mps == 0.02 and rig.rig.time_s == 0.0
    h.advance(10)
    stamps = [c.clock.sec + 1e-9 * c.clock.nanosec for c in h.got["clock"]]
    assert np.all(np.diff(stamps) > 0) and stamps[-1] == pytest.approx(0.6)


def test_sensor_survives_nan_imu_and_validates_parameters(h: Harness) -> None:
    imu = Imu()
    imu.header.stamp.sec = 1000
    imu.linear_acceleration.x = math.nan
    imu.linear_acceleration.z = 9.81
    h.imu_pub.publish(imu)
    h.spin_until(lambda: h.sensor.model.rejected_inputs == 1)
    h.advance(10)  # still working on the rig's stream afterwards
    assert h.got["incl"]
    sensor = h.sensor
    assert not sensor.set_parameters([Parameter("rate_hz", value=0.0)])[0].successful
    bad = sensor.set_parameters([Parameter("bias_deg", value=[0.1])])[0]
    assert not bad.successful and "bias_deg" in bad.reason
    assert sensor.set_parameters([Parameter("bias_deg", value=[0.5, 0.0])])[0].successful
    assert sensor.model.params.bias_deg == (0.5, 0.0)
