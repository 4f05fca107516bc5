"""Names: without a namespace every name is as the architecture contract says; with one,
the whole set moves, and two namespaced sets on one graph do not hear each other.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from leveling_common import interface as wire
from tests.integration.harness import Loop

# What every name resolved to before names were relative (architecture.md).
DEFAULT_TOPICS = {
    "/rig/imu": "sensor_msgs/msg/Imu",
    "/rig/inclination": "geometry_msgs/msg/Vector3Stamped",
    "/rig/joint_states": "sensor_msgs/msg/JointState",
    "/rig/position_commands": "std_msgs/msg/Float64MultiArray",
    "/rig/true_inclination": "geometry_msgs/msg/Vector3Stamped",
    "/rig/scene": "visualization_msgs/msg/MarkerArray",  # added with the 3-D scene
    "/rig/transform": "geometry_msgs/msg/TransformStamped",
    "/leveling/output": "std_msgs/msg/Float64MultiArray",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/leveling_controller/transition_event": "lifecycle_msgs/msg/TransitionEvent",  # managed
}
DEFAULT_SERVICES = {
    "/rig/reset": "std_srvs/srv/Trigger",
    "/leveling_controller/enable": "std_srvs/srv/SetBool",
}


def graph(loop: Loop, namespace: str = "") -> tuple[dict[str, str], dict[str, str]]:
    """The project's topics and services (not ROS's own: parameters, rosout)."""
    loop.drain()
    own = ("/rig", "/leveling", "/diagnostics", "/clock", "/cable", "/angle")
    topics = {
        n: t[0]
        for n, t in loop.probe.get_topic_names_and_types()
        if n.removeprefix(namespace).startswith(own) and "parameter" not in n
    }
    services = {
        n: t[0]
        for n, t in loop.probe.get_service_names_and_types()
        if n.removeprefix(namespace).startswith(("/rig", "/leveling_controller/enable"))
    }
    return topics, services


@pytest.fixture
def loop(ros_context: Any) -> Iterator[Loop]:
    harness = Loop(ros_context)
    try:
        yield harness
    finally:
        harness.close()


def test_without_a_namespace_every_name_resolves_as_before(loop: Loop) -> None:
    topics, services = graph(loop)
    assert topics == DEFAULT_TOPICS
    assert services == DEFAULT_SERVICES
    assert loop.rig.status_name == "/cable_rig_sim: rig"
    assert loop.sensor.status_name == "/angle_sensor_sim: inclinometer"
    assert loop.controller.status_name == "/leveling_controller: leveling"


@pytest.mark.slow  # two closed loops for 20 simulated seconds each
def test_two_namespaced_sets_level_side_by_side_without_cross_talk(ros_context: Any) -> None:
    a = Loop(ros_context, initial_tilt_deg=(5.8, 2.7), namespace="/cellA")
    b = Loop(ros_context, initial_tilt_deg=(-3.0, 4.0), namespace="/cellB")
    try:
        topics, services = graph(a, "/cellA")
        expected = {
            (n if n == "/diagnostics" else f"/cellA{n}"): t for n, t in DEFAULT_TOPICS.items()
        }
        assert {n: t for n, t in topics.items() if not n.startswith("/cellB")} == expected
        assert "/cellA/leveling_controller/enable" in services
        assert not any(n.startswith("/rig") or n == "/clock" for n in topics)
        for _ in range(200):  # 20 s each, interleaved: each set runs on its own /clock
            a.advance(0.1)
            b.advance(0.1)
        for loop, ns, start in ((a, "/cellA", (5.8, 2.7)), (b, "/cellB", (-3.0, 4.0))):
            _, true_deg = loop.series("true")
            assert np.max(np.abs(true_deg[0])) == pytest.approx(max(map(abs, start)), abs=0.05)
            assert np.max(np.abs(true_deg[-1])) < 0.2, ns  # levelled
            assert loop.state() == "LEVEL"
            # One commander and one angle source per set, and nothing refused.
            assert loop.rig._commands.get_publisher_count() == 1
            assert loop.rig._counts["foreign"] == 0
            assert loop.controller.count_publishers(f"{ns}/{wire.INCLINATION}") == 1
            assert loop.controller.status_name == f"{ns}/leveling_controller: leveling"
            # The set's clock is its own: sim time of its rig, not the other's.
            assert loop.controller.get_clock().now().nanoseconds * 1e-9 == pytest.approx(
                loop.rig.sim_time_s, abs=0.02
            )
        # Each set's diagnostics carry their namespace, so /diagnostics tells them apart.
        assert {s[1] for s in a.states} <= {"HOLD", "LEVELING", "LEVEL"}
        assert a.states and b.states
    finally:
        b.close()
        a.close()
