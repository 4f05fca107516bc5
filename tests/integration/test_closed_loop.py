"""The three nodes in one process on simulated time: levelling, states, bad input, safety.

One representative levelling run goes through ROS here; the paper's four starts, both
networks and untuned payloads run in the lockstep runner (tests/leveling_controller).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState

from leveling_common.interface import OUTPUT_LABELS, output_labels
from leveling_controller.imu_input import ImuMount, ImuTilt
from leveling_evaluation.lockstep import settling_time_s
from tests.integration.harness import Loop

pytestmark = pytest.mark.slow  # three nodes in closed loop for tens of simulated seconds

STROKE_M = 0.15


@pytest.fixture
def loop(ros_context: Any) -> Iterator[Loop]:
    harness = Loop(ros_context, initial_tilt_deg=(5.8, 2.7))
    try:
        yield harness
    finally:
        harness.close()


def assert_commands_safe(loop: Loop) -> None:
    assert loop.commands, "the controller never commanded"
    for data in loop.commands:
        if not data:  # a release of the rig's commands (when disabled), no target
            continue
        assert len(data) == 2
        assert all(math.isfinite(v) and abs(v) <= STROKE_M for v in data)


def states_seen(loop: Loop, after_s: float = -1.0) -> list[str]:
    """The sequence of distinct states reported in /diagnostics after a time."""
    seq: list[str] = []
    for t, state, _, _ in loop.states:
        if t > after_s and (not seq or seq[-1] != state):
            seq.append(state)
    return seq


def settling_times_s(loop: Loop, engine: str) -> tuple[float, float]:
    """Settling of the true and of the measured tilt, printed (docs/rig.md quotes them)."""
    (t, true_deg), (tm, measured_deg) = loop.series("true"), loop.series("measured")
    true_s, measured_s = settling_time_s(t, true_deg), settling_time_s(tm, measured_deg)
    print(f"{engine} engine: settled in {true_s:.2f} s (true), {measured_s:.2f} s (measured)")
    return true_s, measured_s


def test_levels_from_5_8_2_7_deg_within_20_s_true_and_measured(loop: Loop) -> None:
    loop.advance(20.0)
    _, true_deg = loop.series("true")
    tm, _ = loop.series("measured")
    assert len(tm) == pytest.approx(20.0 * 20, abs=2)  # 20 Hz samples reached the probe
    settle_true_s, settle_measured_s = settling_times_s(loop, "native")
    assert settle_true_s <= 20.0 and settle_measured_s <= 20.0
    assert np.max(np.abs(true_deg[-1])) < 0.2
    assert states_seen(loop) == ["HOLD", "LEVELING", "LEVEL"]
    levels = {state: level for _, state, level, _ in loop.states}
    assert levels["HOLD"] == DiagnosticStatus.WARN[0] and levels["LEVEL"] == 0
    assert_commands_safe(loop)
    # /leveling/output: [u_x, u_y, u_x_lower, u_x_upper, u_y_lower, u_y_upper] in m.
    assert output_labels(loop.outputs[0]) == OUTPUT_LABELS  # layout.dim names the fields
    first = list(loop.outputs[0].data)
    assert len(first) == 6
    assert first[2] <= first[0] <= first[3] and first[4] <= first[1] <= first[5]
    assert first[0] < -0.02 and first[1] < -0.02  # paper preset at (5.8, 2.7): about -31, -34 mm


def test_levels_on_the_mujoco_engine_through_the_same_nodes(ros_context: Any) -> None:
    # The sensor, the controller and the topics are unchanged; only the rig's engine differs.
    loop = Loop(ros_context, initial_tilt_deg=(5.8, 2.7), engine="mujoco")
    try:
        assert loop.rig.rig.engine == "mujoco"
        loop.advance(20.0)
        _, true_deg = loop.series("true")
        settle_true_s, settle_measured_s = settling_times_s(loop, "MuJoCo")
        assert settle_true_s <= 20.0 and settle_measured_s <= 20.0
        assert np.max(np.abs(true_deg[-1])) < 0.2
        assert states_seen(loop) == ["HOLD", "LEVELING", "LEVEL"]
        assert_commands_safe(loop)
    finally:
        loop.close()


def test_a_sensor_that_stops_holds_the_units_and_levelling_resumes(loop: Loop) -> None:
    loop.advance(2.0)
    assert loop.state() == "LEVELING"
    loop.sensor_enabled(False)
    loop.advance(2.0)
    assert loop.state() == "HOLD"
    held = np.array(loop.unit_pos_m[-100:])  # the second second without samples
    assert np.ptp(held, axis=0).max() < 1e-9
    assert any("no fresh angle" in m for _, s, _, m in loop.states if s == "HOLD")
    loop.sensor_enabled(True)
    loop.advance(14.0)
    assert states_seen(loop, after_s=2.0) == ["LEVELING", "HOLD", "LEVELING", "LEVEL"]
    t, true_deg = loop.series("true")
    assert settling_time_s(t, true_deg) <= 20.0
    assert_commands_safe(loop)


def test_nan_is_rejected_out_of_range_faults_and_enable_re_arms(loop: Loop) -> None:
    loop.advance(1.5)
    assert loop.state() == "LEVELING"
    loop.sensor_enabled(False)

    def inject_every_sample(value: tuple[float, float]):
        def hook(now: float) -> None:
            if round(now * 100) % 5 == 0:  # at the sensor's 20 Hz
                loop.inject(value)

        return hook

    loop.advance(1.0, inject_every_sample((math.nan, 1.0)))
    assert loop.controller.policy.rejected_samples >= 15
    assert loop.state() == "HOLD"  # rejected samples are no fresh data
    # Garbage joint states are ignored too (no crash, counted).
    loop.joint_pub.publish(JointState(name=["a"], position=[1.0]))
    loop.advance(0.1)
    assert loop.controller._bad_joint_states == 1

    loop.advance(1.0, inject_every_sample((7.0, 1.0)))
    assert loop.state() == "FAULT"
    fault = [m for _, s, _, m in loop.states if s == "FAULT"]
    assert fault and "outside +-6 deg" in fault[0]
    assert next(lvl for _, s, lvl, _ in loop.states if s == "FAULT") == DiagnosticStatus.ERROR[0]
    n_commands = len(loop.commands)
    loop.sensor_enabled(True)  # real, in-range data again: FAULT stays latched
    loop.advance(2.0)
    assert loop.state() == "FAULT"
    # No new target while latched: only the stop again, every 0.5 s (command keepalive).
    assert loop.commands[n_commands:] == [loop.commands[n_commands - 1]] * 4
    stopped = np.array(loop.unit_pos_m[-150:])
    assert np.ptp(stopped, axis=0).max() < 1e-9

    assert "was FAULT" in loop.enable(True)
    loop.advance(1.0)
    assert loop.state() == "LEVELING"
    n_commands = len(loop.commands)
    assert "disabled" in loop.enable(False)
    loop.advance(1.0)
    assert loop.state() == "DISABLED"
    assert np.ptp(np.array(loop.unit_pos_m[-50:]), axis=0).max() < 1e-9
    # Disabled, it stops the units, then releases the rig's commands ([]) and stays silent,
    # so that another commander may take over.
    assert len(loop.commands[n_commands:]) == 2 and loop.commands[-1] == []
    assert len(loop.commands[-2]) == 2
    assert_commands_safe(loop)


def test_a_spike_while_the_units_move_faults_and_stops_them_where_they_are(loop: Loop) -> None:
    """FAULT from LEVELING (sensor on, units moving): a stop command at the current position
    follows at once, and the units brake to rest instead of running on to the target."""
    loop.advance(2.0)
    assert loop.state() == "LEVELING"
    moving = np.abs(np.diff(np.array(loop.unit_pos_m[-10:]), axis=0)).max()
    assert moving > 1e-5  # about 10 mm/s x 10 ms
    n_before = len(loop.commands)
    loop.inject((12.0, 0.0))  # beyond spike_limit_deg: no real tilt of this rig reads so
    loop.advance(0.1)
    assert loop.state() == "FAULT"
    assert len(loop.commands) == n_before + 1, "FAULT must send one stop command"
    stop = np.array(loop.commands[n_before])
    at_trip = np.array(loop.unit_pos_m[-10])
    assert np.abs(stop - at_trip).max() < 2e-4  # the position then, not the old target
    loop.advance(2.0)
    # Nothing new after it while latched: the stop again every 0.5 s (command keepalive).
    assert loop.commands[n_before + 1 :] == [loop.commands[n_before]] * 4
    rest = np.array(loop.unit_pos_m[-100:])
    assert np.ptp(rest, axis=0).max() < 1e-9
    # braking at 0.1 m/s^2 from 10 mm/s takes 0.5 mm at the most
    assert np.abs(rest[-1] - stop).max() < 1e-3
    assert_commands_safe(loop)


def test_parameters_are_validated_and_tuning_applies_at_run_time(loop: Loop) -> None:
    from rclpy.parameter import Parameter

    ctl = loop.controller
    bad = ctl.set_parameters([Parameter("level_enter_deg", value=0.5)])[0]
    assert not bad.successful and "level_exit_deg" in bad.reason
    assert not ctl.set_parameters([Parameter("step_fraction", value=2.0)])[0].successful
    assert not ctl.set_parameters([Parameter("network", value="t1fnn")])[0].successful
    assert ctl.set_parameters([Parameter("step_fraction", value=0.2)])[0].successful
    assert ctl.policy.config.step_fraction == 0.2


def _level_from_the_imu(ros_context: Any, **loop: Any) -> np.ndarray:
    """Level from (5.8, 2.7) deg with the controller reading an IMU and no sensor node;
    returns the true tilt over the last second."""
    mount = loop.pop("declared_rpy_deg", (0.0, 0.0, 0.0))
    ctl = {"input": "imu", "imu_mount_rpy_deg": list(mount)}
    run = Loop(ros_context, sensor=False, controller_params=ctl, **loop)
    try:
        assert run.controller._angles.topic_name.endswith(
            "imu_mounted" if "imu_mount_rpy_deg" in loop else "/rig/imu"
        )
        run.advance(20.0)
        assert_commands_safe(run)
        values = run.controller_values[-1]
        assert values["input"].startswith("imu on ") and values["rejected_samples"] == "0"
        t, true_deg = run.series("true")
        print(f"IMU input {loop}: settled in {settling_time_s(t, true_deg):.2f} s (true)")
        return true_deg[t >= t[-1] - 1.0]
    finally:
        run.close()


def test_levels_from_the_rigs_own_imu_with_no_sensor_node(ros_context: Any) -> None:
    last = _level_from_the_imu(ros_context)
    assert np.max(np.abs(last)) < 0.2


def test_a_rotated_imu_levels_when_declared_and_misses_level_when_not(ros_context: Any) -> None:
    # Declared: 2 deg of roll, 1.5 of pitch and a quarter turn of yaw between IMU and table.
    mount = (2.0, -1.5, 90.0)
    declared = _level_from_the_imu(ros_context, imu_mount_rpy_deg=mount, declared_rpy_deg=mount)
    assert np.max(np.abs(declared)) < 0.2
    # Declared level, a tilted IMU is levelled instead of the table, as with a misaligned
    # inclinometer: the table ends where the IMU reads 0, at the tilt the mount predicts.
    tilted = (2.0, -1.5, 0.0)
    undeclared = _level_from_the_imu(ros_context, imu_mount_rpy_deg=tilted)
    expected = ImuTilt(ImuMount(rpy_deg=tilted)).angles_deg([0.0, 0.0, 9.81])
    assert expected is not None and np.max(np.abs(expected)) > 1.0
    np.testing.assert_allclose(undeclared.mean(axis=0), expected, atol=0.1)


FORWARD_JOINTS = ("unit_y", "unit_x")  # the ros2_control controller's order, not the node's
ROS2_CONTROL = {
    "command_joints": list(FORWARD_JOINTS),
    "release": "none",
    "command_keepalive_s": 0.0,
}


def test_levels_through_a_ros2_control_forward_controller_and_none_is_rejected(
    ros_context: Any,
) -> None:
    loop = Loop(
        ros_context, controller_params=ROS2_CONTROL, forward_controller_joints=FORWARD_JOINTS
    )
    try:
        loop.advance(12.0)
        t, true_deg = loop.series("true")
        print(f"through the forward controller: settled in {settling_time_s(t, true_deg):.2f} s")
        assert np.max(np.abs(true_deg[-1])) < 0.2
        levelled_units = loop.unit_pos_m[-1]
        assert "disabled" in loop.enable(False)
        loop.advance(1.0)
        loop.enable(True)
        loop.advance(2.0)
        loop.inject((12.0, 0.0))  # beyond spike_limit_deg: FAULT, the stop re-sent
        loop.advance(1.0)
        assert loop.state() == "FAULT"
        loop.enable(False)
        loop.enable(True)
        loop.advance(3.0)
        assert loop.state() in ("LEVEL", "LEVELING")
        assert loop.forward is not None and loop.forward.received > 0
        assert loop.forward.rejected == []
        assert all(len(c) == 2 for c in loop.commands)  # no empty release reached the rig
        # The joint order was honoured: the rig's units went where the tilt needs them.
        np.testing.assert_allclose(loop.unit_pos_m[-1], levelled_units, atol=2e-3)
        assert_commands_safe(loop)
    finally:
        loop.close()


def test_the_simulators_release_is_a_command_a_forward_controller_rejects(ros_context: Any) -> None:
    # The defaults (an empty command to let go) are this project's rig's convention: the
    # forward controller counts the release as a wrong-size command.
    params = {"command_joints": list(FORWARD_JOINTS)}
    loop = Loop(ros_context, controller_params=params, forward_controller_joints=FORWARD_JOINTS)
    try:
        loop.advance(2.0)
        loop.enable(False)
        loop.advance(0.5)
        assert loop.forward is not None and loop.forward.rejected == [[]]
    finally:
        loop.close()
