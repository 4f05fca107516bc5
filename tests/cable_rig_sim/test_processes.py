"""Done-when check: the entry scripts as processes answer a +20 mm unit-x command.

Both nodes run as child processes (LOCALHOST discovery, a domain id of their own); this
process listens and commands through its own rclpy context on that domain.
"""

from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cable_rig_sim.params import RigParams
from cable_rig_sim.statics import solve_statics
from leveling_common.interface import ISOLATED_DOMAIN_IDS

pytestmark = pytest.mark.slow  # separate processes with discovery

BIN = Path(sys.executable).parent
RTF = 3.0  # simulated seconds per wall second
NOISE_DEG = 0.03


def stamp_s(msg: Any) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


@pytest.fixture
def domain_env(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    domain = str(random.choice(ISOLATED_DOMAIN_IDS))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", domain)
    return {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": domain}


@pytest.fixture
def processes(domain_env: dict[str, str], tmp_path: Path) -> Iterator[list[subprocess.Popen]]:
    params = tmp_path / "sensor.yaml"
    params.write_text(
        f"angle_sensor_sim:\n  ros__parameters:\n    noise_std_deg: {NOISE_DEG}\n    seed: 3\n"
    )
    commands = [
        [str(BIN / "cable-rig-sim"), "--ros-args", "-p", "publish_clock:=true",
         "-p", f"real_time_factor:={RTF}"],
        [str(BIN / "angle-sensor-sim"), "--ros-args", "--params-file", str(params)],
    ]  # fmt: skip
    procs = [
        subprocess.Popen(c, env=domain_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for c in commands
    ]
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.communicate(timeout=10)


def test_processes_answer_a_unit_x_step_as_the_gain_predicts(
    processes: list[subprocess.Popen], domain_env: dict[str, str]
) -> None:
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=int(domain_env["ROS_DOMAIN_ID"]))
    try:
        _run_step_check(context, processes)
    finally:
        context.try_shutdown()
    # Ctrl-C ends both cleanly, without a traceback.
    for p in processes:
        p.send_signal(signal.SIGINT)
    for p in processes:
        _, err = p.communicate(timeout=15)
        assert p.returncode == 0, err.decode()
        assert b"Traceback" not in err


def _run_step_check(context: Any, processes: list[subprocess.Popen]) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    node = Node("step_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    truth: list[tuple[float, float, float]] = []
    sensed: list[tuple[float, float, float]] = []
    joints: list[tuple[float, float, float]] = []
    node.create_subscription(
        Vector3Stamped,
        "/rig/true_inclination",
        lambda m: truth.append((stamp_s(m), m.vector.x, m.vector.y)),
        100,
    )
    node.create_subscription(
        Vector3Stamped,
        "/rig/inclination",
        lambda m: sensed.append((stamp_s(m), m.vector.x, m.vector.y)),
        qos_profile_sensor_data,
    )
    node.create_subscription(
        JointState,
        "/rig/joint_states",
        lambda m: joints.append((stamp_s(m), m.position[0], m.velocity[0])),
        100,
    )
    cmd = node.create_publisher(Float64MultiArray, "/rig/position_commands", 10)

    def spin_until(done: Callable[[], bool], wall_s: float) -> None:
        deadline = time.monotonic() + wall_s
        while not done():
            for p in processes:
                assert p.poll() is None, p.communicate()[1].decode()
            assert time.monotonic() < deadline, "timed out waiting for the nodes"
            executor.spin_once(timeout_sec=0.05)

    def sim_now() -> float:
        return truth[-1][0] if truth else -1.0

    try:
        # Start-up and discovery (the wheels re-exec Python once): generous, bounded.
        spin_until(lambda: bool(sensed and truth) and cmd.get_subscription_count() > 0, 60.0)
        t0 = sim_now()
        spin_until(lambda: sim_now() > t0 + 2.0, 30.0)  # 2 s at rest
        rest = _window(truth, sensed, t0, t0 + 2.0)
        cmd.publish(Float64MultiArray(data=[0.02, 0.0]))
        spin_until(lambda: bool(joints) and joints[-1][1] > 0.0, 10.0)
        t_start = joints[-1][0]
        # Move (~2.1 s), let the rocking decay (tau ~ 3 s), then one full sway period.
        t1 = t_start + 9.0
        sway_period = 1 / 0.2853
        spin_until(lambda: sim_now() > t1 + sway_period, 40.0)
        after = _window(truth, sensed, t1, t1 + sway_period)
    finally:
        executor.shutdown()
        node.destroy_node()

    expected = solve_statics(RigParams(), np.array([[0.0, 0.0], [0.02, 0.0]])).tilt_rad
    expected_dy_deg = math.degrees(expected[1, 1] - expected[0, 1])
    assert expected_dy_deg == pytest.approx(20.0 / 10.3, rel=0.02)  # the crossed gain
    dy_deg = after["truth"][1] - rest["truth"][1]
    dx_deg = after["truth"][0] - rest["truth"][0]
    assert dy_deg == pytest.approx(expected_dy_deg, abs=0.02)
    assert abs(dx_deg) < 0.01
    # Never faster than the speed limit: reported velocity and position increments.
    j = np.array(joints)
    assert np.abs(j[:, 2]).max() <= 0.01 + 1e-12
    assert j[:, 1].max() <= 0.02 + 1e-12
    dt = np.diff(j[:, 0])
    assert np.all(np.abs(np.diff(j[:, 1]))[dt > 0] <= 0.01 * dt[dt > 0] + 1e-12)
    assert j[-1, 1] == pytest.approx(0.02, abs=1e-12)
    # At rest the sensor agrees with the truth within its noise (and 0.01 deg steps).
    for w in (rest, after):
        tol = 4 * NOISE_DEG / math.sqrt(w["n"]) + 0.005
        assert w["sensed"] == pytest.approx(w["truth"], abs=tol)
        assert w["sensed_std"] == pytest.approx([NOISE_DEG, NOISE_DEG], rel=0.5)


def _window(truth: list, sensed: list, t_from: float, t_to: float) -> dict[str, Any]:
    tr = np.array([r[1:] for r in truth if t_from <= r[0] < t_to])
    se = np.array([r[1:] for r in sensed if t_from <= r[0] < t_to])
    assert len(se) >= 0.8 * 20 * (t_to - t_from)  # about 20 Hz of sensor samples
    return {
        "truth": np.degrees(tr.mean(axis=0)),
        "sensed": np.degrees(se.mean(axis=0)),
        "sensed_std": np.degrees(se.std(axis=0)),
        "n": len(se),
    }
