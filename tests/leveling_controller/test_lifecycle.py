"""The managed controller: every transition through the lifecycle_msgs services, in-process,
and what flows in each state (subscriptions, commands, outputs, diagnostics)."""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from leveling_controller.node import LevelingControllerNode
from tests.ros_harness import Nodes, params

pytestmark = pytest.mark.slow  # wall-time control loops

COMMANDS, OUTPUT, INCLINATION = "/rig/position_commands", "/leveling/output", "/rig/inclination"
UNITS_M = [0.004, -0.003]  # where the fake units are


class Managed(Nodes):
    """A managed controller (autostart false), a probe that feeds it a 3 deg tilt and unit
    positions at 50 Hz, and clients of its lifecycle services."""

    def __init__(self, context: Any, **overrides: Any) -> None:
        super().__init__(context)
        self.ctl = self.add(
            LevelingControllerNode(
                context=context, parameter_overrides=params({"autostart": False, **overrides})
            )
        )
        probe = self.probe
        self.commands: list[list[float]] = []
        self.outputs: list[Float64MultiArray] = []
        self.reports: list[dict[str, str]] = []
        probe.create_subscription(Float64MultiArray, COMMANDS, self._on_command, 100)
        probe.create_subscription(Float64MultiArray, OUTPUT, self.outputs.append, 100)
        probe.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)
        self._angles = probe.create_publisher(Vector3Stamped, INCLINATION, 10)
        self._joints = probe.create_publisher(JointState, "/rig/joint_states", 10)
        node = "/leveling_controller"
        self.change = probe.create_client(ChangeState, f"{node}/change_state")
        self.get = probe.create_client(GetState, f"{node}/get_state")
        self.transitions = probe.create_client(
            GetAvailableTransitions, f"{node}/get_available_transitions"
        )
        self.enable_client = probe.create_client(SetBool, f"{node}/enable")

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.commands.append(list(msg.data))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name == self.ctl.status_name:
                self.reports.append({kv.key: kv.value for kv in s.values} | {"level": s.level})

    def feed(self, seconds: float) -> None:
        """Publish the tilt and the unit positions at 50 Hz and spin, for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            tilt = Vector3Stamped()
            tilt.vector.x, tilt.vector.y = math.radians(3.0), math.radians(-2.0)
            self._angles.publish(tilt)
            self._joints.publish(JointState(name=["unit_x", "unit_y"], position=UNITS_M))
            self.drain(4, timeout_sec=0.005)

    def state(self) -> str:
        label: str = self.call(self.get, GetState.Request()).current_state.label
        return label

    def set(self, transition: int) -> bool:
        ok: bool = self.call(
            self.change, ChangeState.Request(transition=Transition(id=transition))
        ).success
        return ok

    def available(self) -> set[str]:
        answer = self.call(self.transitions, GetAvailableTransitions.Request())
        return {t.transition.label for t in answer.available_transitions}

    def subscribed(self) -> int:
        count: int = self.probe.count_subscribers(INCLINATION)
        return count


@pytest.fixture
def managed(ros_context: Any):
    m = Managed(ros_context)
    try:
        yield m
    finally:
        m.close()


def test_every_transition_and_what_flows_in_each_state(managed: Managed) -> None:
    m = managed
    # Unconfigured: no endpoints, nothing moves; the state is reported; ~/enable is refused.
    assert m.state() == "unconfigured" and {"configure", "shutdown"} <= m.available()
    m.feed(0.3)
    assert m.subscribed() == 0 and m.probe.count_publishers(COMMANDS) == 0 and not m.commands
    assert m.reports and m.reports[-1]["lifecycle"] == "unconfigured"
    assert m.reports[-1]["level"] == b"\x01"  # WARN
    answer = m.call(m.enable_client, SetBool.Request(data=True))
    assert not answer.success and "not active" in answer.message
    # Inactive: subscribed and publishing endpoints exist, but nothing is commanded.
    assert m.set(Transition.TRANSITION_CONFIGURE) and m.state() == "inactive"
    m.spin_until(lambda: m.subscribed() == 1 and m.probe.count_publishers(COMMANDS) == 1)
    m.feed(0.5)
    assert not m.commands and not m.outputs
    assert m.reports[-1]["lifecycle"] == "inactive"
    assert {"activate", "cleanup", "shutdown"} <= m.available()
    # Active: the policy levels: targets go out and the network's output with them.
    assert m.set(Transition.TRANSITION_ACTIVATE) and m.state() == "active"
    m.feed(1.5)
    assert m.commands and m.outputs and all(len(c) == 2 for c in m.commands)
    assert m.reports[-1]["lifecycle"] == "active"
    assert m.reports[-1]["state"] in ("LEVELING", "HOLD")
    # Deactivate: a stop where the units are, then the release, then silence.
    assert m.set(Transition.TRANSITION_DEACTIVATE) and m.state() == "inactive"
    m.feed(0.3)
    assert m.commands[-2] == UNITS_M and m.commands[-1] == []
    sent = len(m.commands)
    m.feed(0.5)
    assert len(m.commands) == sent  # nothing while inactive
    # Active again: a fresh policy fills its filter, then commands again.
    assert m.set(Transition.TRANSITION_ACTIVATE)
    m.feed(1.5)
    assert len(m.commands) > sent
    # Deactivate, clean up: back to unconfigured with no endpoints; then shut down.
    assert m.set(Transition.TRANSITION_DEACTIVATE) and m.set(Transition.TRANSITION_CLEANUP)
    assert m.state() == "unconfigured"
    m.spin_until(lambda: m.subscribed() == 0)
    assert m.set(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN) and m.state() == "finalized"


def test_the_operators_pause_is_kept_across_activation(managed: Managed) -> None:
    m = managed
    assert m.set(Transition.TRANSITION_CONFIGURE)
    answer = m.call(m.enable_client, SetBool.Request(data=False))  # paused while inactive
    assert not answer.success and "disabled when activated" in answer.message
    assert m.set(Transition.TRANSITION_ACTIVATE)
    m.feed(1.0)
    assert not m.outputs and m.reports[-1]["state"] == "DISABLED"
    assert m.call(m.enable_client, SetBool.Request(data=True)).success
    m.feed(1.5)
    assert m.outputs and m.commands


def test_shutting_down_while_active_stops_and_lets_go(managed: Managed) -> None:
    m = managed
    assert m.set(Transition.TRANSITION_CONFIGURE) and m.set(Transition.TRANSITION_ACTIVATE)
    m.feed(1.5)
    assert m.set(Transition.TRANSITION_ACTIVE_SHUTDOWN) and m.state() == "finalized"
    m.feed(0.2)
    assert m.commands[-2] == UNITS_M and m.commands[-1] == []


def test_an_exception_in_a_transition_lets_go_and_returns_to_unconfigured(
    managed: Managed, monkeypatch: pytest.MonkeyPatch
) -> None:
    m = managed
    assert m.set(Transition.TRANSITION_CONFIGURE)

    def broken(*_: Any) -> None:
        raise RuntimeError("a fault inside activate")

    monkeypatch.setattr(m.ctl, "_config", broken)
    assert not m.set(Transition.TRANSITION_ACTIVATE)
    assert m.state() == "unconfigured"  # on_error cleaned up
    m.spin_until(lambda: m.subscribed() == 0)
    monkeypatch.undo()
    assert m.set(Transition.TRANSITION_CONFIGURE) and m.set(Transition.TRANSITION_ACTIVATE)
    m.feed(1.5)
    assert m.commands


def test_a_bad_model_fails_configure_and_says_why(ros_context: Any) -> None:
    m = Managed(ros_context, model_path="/nonexistent/model.json")
    try:
        assert not m.set(Transition.TRANSITION_CONFIGURE) and m.state() == "unconfigured"
        m.spin_until(  # the next tick reports why, after any report from before
            lambda: bool(m.reports) and "configure failed" in m.reports[-1]["reason"],
            timeout_sec=0.02,
        )
        assert "no such model file" in m.reports[-1]["reason"]
        assert m.reports[-1]["lifecycle"] == "unconfigured"
    finally:
        m.close()


def test_with_autostart_a_bad_model_ends_the_start_up(ros_context: Any) -> None:
    from t2fnn_core import ModelFileError

    with pytest.raises(ModelFileError, match="no such model file"):
        LevelingControllerNode(
            context=ros_context, parameter_overrides=params({"model_path": "/nonexistent.json"})
        )
