"""The rig node never falls over and obeys one commander: in-process, stepped by hand."""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

import cable_rig_sim.node as rig_node
from cable_rig_sim.node import STATUS_NAME, CableRigSimNode
from cable_rig_sim.params import StaticsError
from tests.ros_harness import Nodes, params


class Rig(Nodes):
    """The rig node and two commanders (probe publishers) on one executor."""

    def __init__(self, context: Any, **overrides: Any) -> None:
        super().__init__(context)
        values = {"wall_timer": False, "initial_tilt_deg": [2.0, -1.0], **overrides}
        self.node = self.add(CableRigSimNode(context=context, parameter_overrides=params(values)))
        self.diag: list[DiagnosticStatus] = []
        self.imu: list[Imu] = []
        self.joints: list[JointState] = []
        sub = self.probe.create_subscription
        sub(DiagnosticArray, "/diagnostics", lambda m: self.diag.extend(m.status), 100)
        sub(Imu, "/rig/imu", self.imu.append, 100)
        sub(JointState, "/rig/joint_states", self.joints.append, 100)
        pub = self.probe.create_publisher
        self.first = pub(Float64MultiArray, "/rig/position_commands", 10)
        self.second = pub(Float64MultiArray, "/rig/position_commands", 10)
        self.reset_client = self.probe.create_client(Trigger, "/rig/reset")
        self.spin_until(lambda: self.node._commands.get_publisher_count() == 2)

    def send(self, publisher: Any, data: list[float]) -> None:
        before = sum(self.node._counts.values())
        publisher.publish(Float64MultiArray(data=data))
        if data:
            self.spin_until(lambda: sum(self.node._counts.values()) > before)
        else:
            self.drain()

    def status(self) -> DiagnosticStatus:
        self.drain()
        return [s for s in self.diag if s.name == STATUS_NAME][-1]


@pytest.fixture
def rig(ros_context: Any) -> Iterator[Rig]:
    r = Rig(ros_context)
    try:
        yield r
    finally:
        r.close()


def test_a_clamped_command_then_a_reset_keeps_the_rig_running(rig: Rig) -> None:
    # Regression: WARN (clamp) then INFO (reset) from one logging call site raised
    # "Logger severity cannot be changed between calls" and killed the node.
    rig.send(rig.first, [0.5, 0.0])
    assert rig.node._counts["clamped"] == 1
    assert rig.status().level == DiagnosticStatus.WARN
    response = rig.call(rig.reset_client, Trigger.Request())
    assert response.success, response.message
    assert rig.status().level == DiagnosticStatus.OK and "rig reset" in rig.status().message
    rig.send(rig.first, [0.5, 0.0])  # and once more, in the other order of severities
    rig.call(rig.reset_client, Trigger.Request())
    rig.node.advance()
    assert rig.node._counts["clamped"] == 2


def test_commands_of_a_second_publisher_are_refused_counted_and_reported(rig: Rig) -> None:
    rig.send(rig.first, [0.01, 0.0])
    owner = rig.node.command_owner
    rig.send(rig.second, [-0.05, 0.0])
    rig.send(rig.second, [-0.05, 0.0])
    assert rig.node.command_owner == owner
    assert rig.node._counts["foreign"] == 2 and rig.node._counts["accepted"] == 1
    assert rig.node.rig.target_pos_m.tolist() == [0.01, 0.0]
    status = rig.status()  # the first refusal is reported at once, not at the next period
    assert status.level == DiagnosticStatus.WARN
    assert status.message == "1 other publisher(s) on /rig/position_commands: 1 commands refused"
    for _ in range(100):  # the next periodic report (1 s) still warns, with the count
        rig.node.advance()
    status = rig.status()
    assert status.level == DiagnosticStatus.WARN and "2 commands refused" in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values["competing_publishers"] == "1" and values["commands_foreign"] == "2"
    assert values["command_publishers"] == "2" and values["command_owner"] == owner.hex()


def test_ownership_passes_on_after_the_owner_is_silent_or_releases(rig: Rig) -> None:
    rig.send(rig.first, [0.01, 0.0])
    owner = rig.node.command_owner
    for _ in range(101):  # 1.01 s of simulated time: longer than the 1 s owner timeout
        rig.node.advance()
    rig.send(rig.second, [0.02, 0.0])
    assert rig.node.command_owner not in (None, owner)
    assert rig.node.rig.target_pos_m.tolist() == [0.02, 0.0]
    rig.send(rig.first, [0.03, 0.0])  # now the first one is refused
    assert rig.node._counts["foreign"] == 1
    rig.send(rig.first, [])  # a release by a non-owner changes nothing
    assert rig.node.command_owner not in (None, owner)
    rig.send(rig.second, [])  # the owner's release
    assert rig.node.command_owner is None
    rig.send(rig.first, [0.03, 0.0])
    assert rig.node.command_owner == owner
    assert rig.node.rig.target_pos_m.tolist() == [0.03, 0.0]


def test_the_owner_timeout_is_a_parameter(rig: Rig) -> None:
    assert rig.node.set_parameters([Parameter("command_owner_timeout_s", value=0.05)])[0].successful
    rig.send(rig.first, [0.01, 0.0])
    for _ in range(6):
        rig.node.advance()
    rig.send(rig.second, [0.02, 0.0])
    assert rig.node._counts["foreign"] == 0 and rig.node._counts["accepted"] == 2


@pytest.mark.parametrize("publish_clock", [False, True])
def test_clock_is_advertised_only_when_published(ros_context: Any, publish_clock: bool) -> None:
    rig = Rig(ros_context, publish_clock=publish_clock)
    try:
        rig.drain()
        assert rig.node.count_publishers("/clock") == int(publish_clock)
    finally:
        rig.close()


def test_joint_names_are_a_read_only_parameter(ros_context: Any) -> None:
    rig = Rig(ros_context, joint_names=["slider_a", "slider_b"])
    try:
        rig.node.advance()
        rig.spin_until(lambda: bool(rig.joints))
        assert list(rig.joints[-1].name) == ["slider_a", "slider_b"]
        assert not rig.node.set_parameters([Parameter("joint_names", value=["a", "b"])])[
            0
        ].successful
        assert rig.node.describe_parameter("initial_tilt_deg").type == 8  # double array
    finally:
        rig.close()


def test_a_payload_change_is_built_beside_the_steps_and_takes_effect_when_set(
    rig: Rig, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The steps taken while the new payload is built are published and then caught up."""
    node = rig.node
    rig.send(rig.first, [0.05, -0.02])
    for _ in range(10):
        node.advance()
    reference = copy.deepcopy(node.rig)  # what the rig is when the change is set
    steps_beside = 7
    real_deepcopy = copy.deepcopy

    def copy_that_steps_the_node_while_building(obj: Any) -> Any:
        candidate = real_deepcopy(obj)
        real_set_payload = candidate.set_payload

        def set_payload(**changes: Any) -> None:
            for _ in range(steps_beside):  # the wall timer keeps stepping meanwhile
                node.advance()
            real_set_payload(**changes)

        candidate.set_payload = set_payload
        return candidate

    monkeypatch.setattr(rig_node.copy, "deepcopy", copy_that_steps_the_node_while_building)
    rig.spin_until(lambda: len(rig.imu) == 10)
    assert node.set_parameters([Parameter("payload_mass_kg", value=60.0)])[0].successful
    rig.spin_until(lambda: len(rig.imu) >= 10 + steps_beside)
    rig.drain()
    assert len(rig.imu) == 10 + steps_beside  # nothing silenced while it was built
    reference.set_payload(payload_mass_kg=60.0)
    for _ in range(steps_beside):
        reference.step(0.01)
    assert node.rig.params.payload_mass_kg == 60.0
    assert node.rig.time_s == pytest.approx(reference.time_s)
    np.testing.assert_allclose(node.rig.true_tilt_rad, reference.true_tilt_rad, atol=1e-12)
    np.testing.assert_allclose(node.rig.unit_pos_m, reference.unit_pos_m, atol=1e-12)
    assert "built beside 7 steps" in rig.status().message


def test_the_new_payloads_rest_tilt_is_found_before_the_steps_reach_it(
    rig: Rig, monkeypatch: pytest.MonkeyPatch
) -> None:
    """MuJoCo's statics run on the rig's own MjData. Found on the live rig, while the wall
    timer stepped it from another thread, they did not converge and the exception ended
    the node (make soak, engine:=mujoco). The change's rest tilt is found on the candidate."""
    node = rig.node
    on_live_rig: list[bool] = []
    cls = type(node.rig)
    real = cls.rest_tilt_rad

    def spy(self: Any) -> np.ndarray:
        on_live_rig.append(self is node.rig)
        return real.fget(self)  # type: ignore[no-any-return, attr-defined]

    monkeypatch.setattr(cls, "rest_tilt_rad", property(spy))
    assert node.set_parameters([Parameter("payload_mass_kg", value=60.0)])[0].successful
    assert node.rig.params.payload_mass_kg == 60.0
    assert on_live_rig and not any(on_live_rig), on_live_rig


def test_a_payload_whose_rest_is_not_found_keeps_the_old_one_and_the_node(
    rig: Rig, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A statics failure while a change is applied is an ERROR report, never an exception
    out of the parameter callback (which would end the node)."""
    node = rig.node
    cls = type(node.rig)
    built = cls.set_payload

    def set_payload_then_no_rest(self: Any, **changes: Any) -> None:
        built(self, **changes)
        monkeypatch.setattr(cls, "rest_tilt_rad", property(_no_rest))

    monkeypatch.setattr(cls, "set_payload", set_payload_then_no_rest)
    assert node.set_parameters([Parameter("payload_mass_kg", value=60.0)])[0].successful
    assert node.rig.params.payload_mass_kg != 60.0  # the old payload, still stepping
    node.advance()  # still stepping
    rig.drain()
    reported = [
        s for s in rig.diag if s.name == STATUS_NAME and "payload change failed" in s.message
    ]
    assert reported and reported[0].level == DiagnosticStatus.ERROR, rig.diag
    assert "kept the old: no equilibrium (test)" in reported[0].message


def _no_rest(self: Any) -> np.ndarray:
    raise StaticsError("no equilibrium (test)")
