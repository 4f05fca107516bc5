"""A rogue commander on the graph: the rig obeys its first commander only, and says so.

A second publisher sends +-50 mm position commands at 5 Hz from t = 2 s (after the
controller has started commanding). Before command ownership this made the controller
enter and leave LEVEL 7 times in 20 s with an RMS tilt of 0.28 deg, unnoticed.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Float64MultiArray

from leveling_common import interface as wire
from leveling_evaluation.lockstep import settling_time_s
from tests.integration.harness import Loop

pytestmark = pytest.mark.slow  # a closed loop for 20 simulated seconds

ROGUE_FROM_S = 2.0
ROGUE_PERIOD_S = 0.2  # 5 Hz


def test_the_controller_levels_despite_a_rogue_commander_and_the_conflict_is_reported(
    ros_context: Any,
) -> None:
    loop = Loop(ros_context, initial_tilt_deg=(5.8, 2.7))
    rig_status: list[tuple[float, DiagnosticStatus]] = []
    rogue = loop.probe.create_publisher(Float64MultiArray, wire.POSITION_COMMANDS, 10)
    loop.probe.create_subscription(
        DiagnosticArray,
        wire.DIAGNOSTICS,
        lambda m: rig_status.extend(
            (loop.rig.sim_time_s, s) for s in m.status if s.name == loop.rig.status_name
        ),
        100,
    )
    sent = [0]

    def rogue_step(t_s: float) -> None:
        if t_s >= ROGUE_FROM_S + sent[0] * ROGUE_PERIOD_S - 1e-9:
            sign = 1.0 if sent[0] % 2 == 0 else -1.0
            rogue.publish(Float64MultiArray(data=[0.05 * sign, -0.05 * sign]))
            sent[0] += 1

    try:
        loop.spin_until(lambda: loop.rig._commands.get_publisher_count() == 2)
        loop.advance(20.0, each_step=rogue_step)
        t, true_deg = loop.series("true")
        settle_s = settling_time_s(t, true_deg)
        late = t >= 10.0
        rms_deg = float(np.sqrt(np.mean(true_deg[late] ** 2)))
        level_exits = sum(
            1
            for (_, s0, _, _), (_, s1, _, _) in zip(loop.states, loop.states[1:], strict=False)
            if s0 == "LEVEL" and s1 != "LEVEL"
        )
        refused = loop.rig._counts["foreign"]
        first_warn_s = next(
            t_s
            for t_s, s in rig_status
            if s.level == DiagnosticStatus.WARN and "other publisher" in s.message
        )
        print(
            f"rogue: {sent[0]} commands sent, {refused} refused; settled at {settle_s:.2f} s, "
            f"RMS tilt after 10 s {rms_deg:.3f} deg, LEVEL left {level_exits} times, "
            f"conflict reported {first_warn_s - ROGUE_FROM_S:.2f} s after the first"
        )
        assert settle_s <= 20.0 and np.max(np.abs(true_deg[-1])) < 0.2
        assert loop.state() == "LEVEL" and level_exits == 0
        assert refused == sent[0] > 90  # every rogue command refused, none obeyed
        assert all(abs(v) <= 0.15 for c in loop.commands for v in c)
        assert first_warn_s - ROGUE_FROM_S <= 1.0  # reported within 1 s
        assert "1 other publisher(s)" in rig_status[-1][1].message
    finally:
        loop.close()


def test_the_controller_reports_a_second_inclination_publisher(ros_context: Any) -> None:
    loop = Loop(ros_context, initial_tilt_deg=(1.0, 0.5))
    try:
        fake = loop.probe.create_publisher(
            Vector3Stamped, wire.INCLINATION, qos_profile_sensor_data
        )
        topic = loop.controller._angles.topic_name
        loop.spin_until(lambda: loop.controller.count_publishers(topic) == 2)
        loop.advance(2.0)
        _, _, level, message = loop.states[-1]
        assert level == DiagnosticStatus.WARN[0]
        assert "2 publishers on /rig/inclination" in message
        values = loop.controller_values[-1]
        assert values["inclination_publishers"] == "2" and fake.get_subscription_count() >= 1
    finally:
        loop.close()
