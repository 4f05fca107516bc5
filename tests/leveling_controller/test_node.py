"""The controller node in-process without the simulators: joint names, release, labels."""

from __future__ import annotations

from typing import Any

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
        assert ctl._joint_pos_m.tolist() == [0.01, 0.02]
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
