"""The rig's achieved real-time factor: the pure meter and the node's diagnostics."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from cable_rig_sim.node import STATUS_NAME, CableRigSimNode
from cable_rig_sim.pacing import MAX_TICK_STEPS, MIN_TICK_S, TOLERANCE, PaceMeter, StepPacer
from tests.ros_harness import Nodes, params


def feed(meter: PaceMeter, factor: float, wall_s: float, step_s: float = 0.01) -> None:
    """Steps at a constant achieved factor for wall_s seconds of wall time."""
    for i in range(round(wall_s / step_s) + 1):
        meter.record(i * step_s, i * step_s * factor)


def test_the_factor_is_simulated_over_wall_time_of_the_last_window() -> None:
    meter = PaceMeter(10.0, window_s=2.0)
    meter.record(0.0, 0.0)
    meter.record(1.0, 4.0)
    assert meter.achieved is None  # no window complete yet
    meter.record(2.5, 12.5)
    assert meter.achieved == pytest.approx(5.0)
    meter.record(4.0, 13.0)
    assert meter.achieved == pytest.approx(5.0)  # the next window is not complete
    meter.record(5.0, 32.5)
    assert meter.achieved == pytest.approx(8.0)


@pytest.mark.parametrize(
    ("achieved", "behind"),
    [(10.0, False), (10.0 * (1 - TOLERANCE) + 0.01, False), (10.0 * (1 - TOLERANCE) - 0.01, True)],
)
def test_behind_means_more_than_the_tolerance_below_the_request(
    achieved: float, behind: bool
) -> None:
    meter = PaceMeter(10.0)
    feed(meter, achieved, 2.5)
    assert meter.achieved == pytest.approx(achieved)
    assert meter.behind is behind


def test_a_new_request_forgets_the_old_estimate() -> None:
    meter = PaceMeter(10.0)
    feed(meter, 2.0, 2.5)
    assert meter.behind
    meter.restart(2.0)
    assert meter.achieved is None and not meter.behind
    with pytest.raises(ValueError, match="> 0"):
        meter.restart(float("nan"))
    with pytest.raises(ValueError, match="> 0"):
        PaceMeter(1.0, window_s=0.0)


def test_a_tick_owes_the_steps_the_wall_clock_has_run() -> None:
    pacer = StepPacer(1.0, 0.01)
    assert pacer.period_s == 0.01 and pacer.due(100.0) == 1  # the first tick: one step
    assert [pacer.due(100.0 + 0.01 * k) for k in range(1, 6)] == [1] * 5
    assert pacer.due(100.085) == 3  # a tick 25 ms late catches up
    assert pacer.due(100.09) == 1 and pacer.due(100.095) == 0  # an early one waits
    assert pacer.due(101.0) == pacer.max_steps == 10  # 0.9 s late: 0.1 s caught up
    # Fast: ticks no shorter than MIN_TICK_S, several steps each, the wall clock's total.
    fast = StepPacer(25.0, 0.01)
    assert fast.period_s == MIN_TICK_S
    steps = [fast.due(k * MIN_TICK_S) for k in range(201)]  # one wall second
    assert sum(steps) == 2501 and set(steps[1:]) == {12, 13}


def test_a_pacer_far_behind_forgets_the_older_debt() -> None:
    pacer = StepPacer(25.0, 0.01)
    pacer.due(0.0)
    assert pacer.due(1.0) == pacer.max_steps == MAX_TICK_STEPS  # 2500 owed, 100 taken
    # Back on time, the ticks take their own share again: no race to make up the rest.
    assert pacer.due(1.005) == 12 or pacer.due(1.005) == 13
    slow_physics = StepPacer(100.0, 0.0005)  # 2 kHz at 100x: 1000 steps per tick
    slow_physics.due(0.0)
    assert slow_physics.due(1.0) == MAX_TICK_STEPS
    pacer.restart(2.0)
    assert pacer.due(50.0) == 1 and pacer.due(50.01) == 2
    with pytest.raises(ValueError, match="> 0"):
        pacer.restart(0.0)
    with pytest.raises(ValueError, match="> 0"):
        StepPacer(1.0, float("inf"))


def test_a_rig_asked_for_more_than_it_can_do_says_so(ros_context: Any) -> None:
    # 2 kHz physics at 100x real time is a 5 us timer: no machine holds it.
    overrides = {"imu_rate_hz": 2000.0, "real_time_factor": 100.0, "diagnostics_period_s": 0.5}
    nodes = Nodes(ros_context)
    try:
        rig = nodes.add(CableRigSimNode(context=ros_context, parameter_overrides=params(overrides)))
        got: list[DiagnosticArray] = []
        nodes.probe.create_subscription(DiagnosticArray, "/diagnostics", got.append, 100)
        end = time.monotonic() + 30.0
        warned = None
        while warned is None and time.monotonic() < end:
            nodes.executor.spin_once(timeout_sec=0.01)
            statuses = [s for m in got for s in m.status if s.name == STATUS_NAME]
            warned = next((s for s in statuses if s.level == s.WARN), None)
        assert warned is not None, "no WARN within 30 s"
        values = {kv.key: kv.value for kv in warned.values}
        achieved = float(values["real_time_factor_achieved"])
        assert values["real_time_factor_requested"] == "100"
        assert 0 < achieved < 90.0
        assert "real-time factor" in warned.message and "asked for 100" in warned.message
        assert rig.sim_time_s > 0
    finally:
        nodes.close()


def test_a_fast_rig_takes_several_steps_a_tick_and_publishes_each(ros_context: Any) -> None:
    """At 10x real time a 5 ms tick takes about 5 steps: every one is on rig/joint_states,
    stamped with its own simulated time, none skipped."""
    overrides = {"real_time_factor": 10.0, "publish_clock": True, "scene_rate_hz": 0.0}
    nodes = Nodes(ros_context)
    try:
        nodes.add(CableRigSimNode(context=ros_context, parameter_overrides=params(overrides)))
        stamps: list[float] = []

        def on_joints(m: JointState) -> None:
            stamps.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)

        nodes.probe.create_subscription(JointState, "/rig/joint_states", on_joints, 1000)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            nodes.executor.spin_once(timeout_sec=0.01)
        assert len(stamps) > 100
        assert set(np.round(np.diff(stamps) / 0.01).tolist()) == {1.0}
    finally:
        nodes.close()
