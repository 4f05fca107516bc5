"""leveling_common's rclpy pieces in-process: parameters from a dataclass, sender GIDs."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from leveling_common import params as ros
from leveling_common.sender import create_sender_subscription
from tests.ros_harness import Nodes, params


@dataclass(frozen=True)
class Demo:
    gain: float = field(default=2.0, metadata=ros.param("a gain", (0.0, 10.0)))
    count: int = field(default=3, metadata=ros.param("a count", (1, 5)))
    names: tuple[str, ...] = field(default=("a", "b"), metadata=ros.param("names", None, True))
    offsets_m: tuple[float, ...] = field(
        default=(), metadata=ros.param("offsets", type=ros.Type.DOUBLE_ARRAY)
    )
    label: str = field(default="x", metadata=ros.param("a label"))

    def __post_init__(self) -> None:
        if self.label == "bad":
            raise ValueError("label must not be bad")


def demo_node(context: Any, overrides: dict[str, Any] | None = None) -> Node:
    node = Node("demo", context=context, parameter_overrides=params(overrides or {}))
    ros.declare(node, Demo)
    return node


def test_descriptors_carry_description_range_read_only_and_array_types(ros_context: Any) -> None:
    node = demo_node(ros_context)
    try:
        gain, count, names, offsets = node.describe_parameters(
            ["gain", "count", "names", "offsets_m"]
        )
        assert gain.description == "a gain" and gain.type == ParameterType.PARAMETER_DOUBLE
        assert gain.floating_point_range[0].to_value == 10.0
        assert count.integer_range[0].from_value == 1 and count.integer_range[0].to_value == 5
        assert names.read_only and names.type == ParameterType.PARAMETER_STRING_ARRAY
        # An empty default is a double array, not the byte array ROS infers for [].
        assert offsets.type == ParameterType.PARAMETER_DOUBLE_ARRAY
        assert ros.read(node, Demo) == Demo()
    finally:
        node.destroy_node()


def test_set_values_ranges_and_an_empty_list_on_an_array(ros_context: Any) -> None:
    node = demo_node(ros_context)
    try:
        assert node.set_parameters([Parameter("offsets_m", value=[0.1, 0.2])])[0].successful
        assert ros.read(node, Demo).offsets_m == (0.1, 0.2)
        assert node.set_parameters([Parameter("offsets_m", value=[])])[0].successful  # "[]"
        assert ros.read(node, Demo).offsets_m == ()
        assert not node.set_parameters([Parameter("gain", value=11.0)])[0].successful
        assert not node.set_parameters([Parameter("names", value=["c", "d"])])[0].successful
        with pytest.raises(ValueError, match="label must not be bad"):
            ros.read(node, Demo, {"label": "bad"})
    finally:
        node.destroy_node()


def test_overrides_fill_empty_arrays_and_read_only_ones(ros_context: Any) -> None:
    node = demo_node(ros_context, {"gain": 4.0, "offsets_m": [1.0], "names": ["p", "q"]})
    try:
        demo = ros.read(node, Demo)
        assert demo.offsets_m == (1.0,) and demo.names == ("p", "q") and demo.gain == 4.0
    finally:
        node.destroy_node()


def test_a_field_without_spec_is_a_programming_error(ros_context: Any) -> None:
    @dataclass
    class Bare:
        x: float = 1.0

    node = Node("bare", context=ros_context)
    try:
        with pytest.raises(TypeError, match=r"Bare\.x: no ROS parameter spec"):
            ros.declare(node, Bare)
    finally:
        node.destroy_node()


def test_each_message_comes_with_the_gid_the_graph_lists_for_its_publisher(
    ros_context: Any,
) -> None:
    nodes = Nodes(ros_context)
    got: list[tuple[float, bytes]] = []
    sub = create_sender_subscription(
        nodes.probe, Float64MultiArray, "cmd", 10, lambda m, gid: got.append((m.data[0], gid))
    )
    try:
        first = nodes.probe.create_publisher(Float64MultiArray, "cmd", 10)
        second = nodes.probe.create_publisher(Float64MultiArray, "cmd", 10)
        nodes.spin_until(lambda: sub.get_publisher_count() == 2)
        for k in range(3):
            first.publish(Float64MultiArray(data=[1.0 + k]))
            second.publish(Float64MultiArray(data=[-1.0 - k]))
        nodes.spin_until(lambda: len(got) == 6)
        gids = {bytes(i.endpoint_gid) for i in nodes.probe.get_publishers_info_by_topic("/cmd")}
        by_sender = {gid: sorted(v for v, g in got if g == gid) for _, gid in got}
        assert set(by_sender) == gids and len(gids) == 2
        assert sorted(by_sender.values()) == [[-3.0, -2.0, -1.0], [1.0, 2.0, 3.0]]
        assert sub.topic_name == "/cmd"
    finally:
        nodes.probe.remove_waitable(sub)
        sub.destroy()
        nodes.close()


def test_a_message_that_does_not_deserialise_is_counted_and_the_rest_delivered(
    ros_context: Any,
) -> None:
    # Anyone can publish any bytes under the type's name: a sequence length beyond the
    # buffer makes rclpy's deserialiser raise; the subscription must drop that one only.
    nodes = Nodes(ros_context)
    got: list[float] = []
    sub = create_sender_subscription(
        nodes.probe, Float64MultiArray, "cmd", 10, lambda m, gid: got.append(m.data[0])
    )
    try:
        pub = nodes.probe.create_publisher(Float64MultiArray, "cmd", 10)
        nodes.spin_until(lambda: sub.get_publisher_count() == 1)
        pub.publish(Float64MultiArray(data=[1.0]))
        pub.publish(b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # raw CDR, length 2**31 - 1
        pub.publish(Float64MultiArray(data=[2.0]))
        nodes.spin_until(lambda: len(got) == 2 and sub.malformed == 1)
        assert got == [1.0, 2.0] and sub.take_errors == 0
    finally:
        nodes.probe.remove_waitable(sub)
        sub.destroy()
        nodes.close()


@pytest.mark.filterwarnings("ignore:MultiThreadedExecutor is used with a single thread")
def test_a_callback_queued_at_shutdown_runs_before_the_node_is_destroyed(
    ros_context: Any, capfd: pytest.CaptureFixture[str]
) -> None:
    """rclpy 7.1.6 starts a callback already handed to the thread pool after shutdown (its
    task holds the ``is_shutdown`` of the moment it was made); on a destroyed node it fails
    and Python prints "exception was never retrieved". node_main's close lets it run
    first."""
    import gc
    import threading
    import time

    from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
    from rclpy.executors import MultiThreadedExecutor

    from leveling_common.node_main import close

    node = Node("slow", context=ros_context)
    runs: list[float] = []
    started = threading.Event()

    def slow() -> None:
        runs.append(time.monotonic())
        started.set()
        time.sleep(0.2)

    # Two timers in groups of their own and one pool thread: the first timer's callback
    # runs, the second one's waits in the pool's queue.
    for _ in range(2):
        node.create_timer(0.001, slow, callback_group=MutuallyExclusiveCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=1, context=ros_context)
    executor.add_node(node)
    executor.spin_once(timeout_sec=1.0)
    assert started.wait(1.0)
    executor.spin_once(timeout_sec=1.0)
    close(executor, node)  # as run_node stops
    done_s = time.monotonic()
    time.sleep(0.3)
    del executor
    gc.collect()
    assert len(runs) == 2 and runs[1] < done_s, runs  # both ran, on the live node
    err = capfd.readouterr().err
    assert "never retrieved" not in err and "never awaited" not in err, err
