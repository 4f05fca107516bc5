"""The rig's achieved real-time factor: the pure meter and the node's diagnostics."""

from __future__ import annotations

import time
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from cable_rig_sim.node import STATUS_NAME, CableRigSimNode
from cable_rig_sim.pacing import TOLERANCE, PaceMeter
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
