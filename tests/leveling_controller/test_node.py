"""The controller node in-process without the simulators: joint names and their age,
release, labels."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from leveling_controller.node import LevelingControllerNode
from tests.ros_harness import Nodes, params


def test_joint_names_are_a_read_only_parameter_used_to_read_joint_states(
    ros_context: Any,
) -> None:
    nodes = Nodes(ros_context)
    ctl = nodes.add(
        LevelingControllerNode(
            context=ros_context, parameter_overrides=params({"joint_names": ["a", "b"]})
        )
    )
    try:
        joints = nodes.probe.create_publisher(JointState, "/rig/joint_states", 10)
        nodes.spin_until(lambda: joints.get_subscription_count() == 1)
        joints.publish(JointState(name=["b", "a"], position=[0.02, 0.01]))
        nodes.spin_until(lambda: ctl._joint_pos_m is not None)
        assert ctl._joint_pos_m == (0.01, 0.02)
        joints.publish(JointState(name=["unit_x", "unit_y"], position=[0.0, 0.0]))
        nodes.spin_until(lambda: ctl._bad_joint_states == 1)  # the default names are not ours
        assert not ctl.set_parameters([Parameter("joint_names", value=["x", "y"])])[0].successful
    finally:
        nodes.close()


def test_the_controller_releases_the_command_topic_when_destroyed(ros_context: Any) -> None:
    nodes = Nodes(ros_context)
    got: list[Float64MultiArray] = []
    nodes.probe.create_subscription(Float64MultiArray, "/rig/position_commands", got.append, 10)
    ctl = LevelingControllerNode(context=ros_context)
    nodes.spin_until(lambda: nodes.probe.count_publishers("/rig/position_commands") == 1)
    ctl.destroy_node()
    nodes.spin_until(lambda: bool(got))
    assert list(got[-1].data) == []  # the rig's release message
    nodes.close()


def test_with_release_none_nothing_is_sent_when_destroyed(ros_context: Any) -> None:
    nodes = Nodes(ros_context)
    got: list[Float64MultiArray] = []
    nodes.probe.create_subscription(Float64MultiArray, "/rig/position_commands", got.append, 10)
    ctl = LevelingControllerNode(
        context=ros_context, parameter_overrides=params({"release": "none"})
    )
    nodes.spin_until(lambda: nodes.probe.count_publishers("/rig/position_commands") == 1)
    ctl.destroy_node()
    nodes.drain(50, timeout_sec=0.01)
    assert got == []
    nodes.close()


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"input": "gps"}, "parameter input must be one of angles, imu"),
        ({"release": "zero"}, "parameter release must be one of empty_command, none"),
        ({"command_joints": ["unit_x", "unit_z"]}, "command_joints must order the joint_names"),
        ({"command_keepalive_s": -1.0}, "command_keepalive_s"),
        ({"imu_mount_rpy_deg": [0.0, 0.0]}, "imu_mount_rpy_deg must be"),
        ({"table_half_size_m": [0.5, -0.3]}, "table_half_size_m must be"),
    ],
)
def test_bad_interface_parameters_are_refused_at_start_up(
    ros_context: Any, overrides: dict[str, Any], message: str
) -> None:
    with pytest.raises((ValueError, TypeError, ParameterException), match=message):
        LevelingControllerNode(context=ros_context, parameter_overrides=params(overrides))


def test_a_command_goes_out_in_the_forward_controllers_joint_order(ros_context: Any) -> None:
    nodes = Nodes(ros_context)
    ctl = nodes.add(
        LevelingControllerNode(
            context=ros_context,
            parameter_overrides=params({"command_joints": ["unit_y", "unit_x"]}),
        )
    )
    got: list[Float64MultiArray] = []
    try:
        nodes.probe.create_subscription(Float64MultiArray, "/rig/position_commands", got.append, 10)
        nodes.spin_until(lambda: nodes.probe.count_publishers("/rig/position_commands") == 1)
        assert ctl._command_index == [1, 0]
        ctl._keepalive.last_target_m = None
        ctl._command_target(np.array([0.01, -0.02]))
        nodes.spin_until(lambda: bool(got))
        assert list(got[-1].data) == [-0.02, 0.01]  # [unit_y, unit_x]
        assert ctl.set_parameters([Parameter("command_joints", value=["unit_x", "unit_y"])])[
            0
        ].successful
        assert ctl._command_index == [0, 1]
    finally:
        nodes.close()


def test_unit_positions_age_from_the_first_tick_after_them_in_every_state(
    ros_context: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Positions heard while inactive are not fresh at activation; fresh ones last
    joint_timeout_s (0.5 s) from the tick that first saw them, and not a tick longer."""
    ctl = LevelingControllerNode(
        context=ros_context, parameter_overrides=params({"autostart": False})
    )
    now = [0.0]
    monkeypatch.setattr(ctl, "_now_s", lambda: now[0])
    sample = Vector3Stamped()
    sample.vector.x = 0.01  # rad

    def tick_at(t_s: float) -> str:
        now[0] = t_s
        ctl._on_inclination(sample)  # a timely sample: only the positions can hold it
        ctl._tick()
        assert ctl._last_decision is not None
        return ctl._last_decision.reason

    try:
        assert ctl.trigger_configure() is TransitionCallbackReturn.SUCCESS  # inactive
        ctl._on_joints(JointState(name=["unit_x", "unit_y"], position=[0.0, 0.0]))
        now[0] = 0.1
        ctl._tick()  # inactive: dates them at 0.1 s
        now[0] = 0.7
        assert ctl.trigger_activate() is TransitionCallbackReturn.SUCCESS
        assert tick_at(0.7).startswith("no valid unit positions")  # 0.6 s old
        ctl._on_joints(JointState(name=["unit_x", "unit_y"], position=[0.0, 0.0]))
        assert tick_at(0.72) == "filling the angle filter"  # fresh from 0.72 s
        assert tick_at(1.22).startswith("tilt")  # 0.50 s old: levelling
        assert tick_at(1.24).startswith("no valid unit positions")  # 0.52 s old
    finally:
        ctl.destroy_node()
