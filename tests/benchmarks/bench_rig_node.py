"""Benchmark of the rig node: does a payload change at run time silence rig/imu? And what
does its 3-D scene cost?

Run: ``.venv/bin/python -m tests.benchmarks.bench_rig_node``. Starts ``cable-rig-sim`` as a
process (wall timer, 100 Hz), sets ``cog_offset_m`` three times through the parameter
service and prints the longest gap between two rig/imu messages around each change, as a
ratio to the longest gap of the same run without a change. For scale, the same run times
what a rebuild on the stepping path would cost: ``CableRig.set_payload`` in this process.

``scene_cost``: the node's CPU share at real time with rig/scene and rig/transform at 10 Hz
(one subscriber to each, as a recorder or Foxglove) against ``scene_rate_hz:=0``, runs
alternating, on each engine.

``fast_rig``: the real-time factor the node achieves when asked for 25x and 100x
(``publish_clock``, every topic at its rate, one subscriber each to /clock, rig/imu and
rig/joint_states), measured from /clock, against the same node taking one step per timer
tick (the pacing before StepPacer) in the same run: medians of alternating pairs.
"""

from __future__ import annotations

import itertools
import os
import random
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

from leveling_common.interface import ISOLATED_DOMAIN_IDS
from tests.benchmarks.processes import cpu_share_while_spinning

COGS_M = [(0.02, 0.0, -0.2), (0.0, 0.03, -0.2), (0.01, 0.01, -0.25)]


def max_gap_s(stamps: list[float]) -> float:
    return max(b - a for a, b in itertools.pairwise(stamps))


def _rig_cpu_share(engine: str, scene_rate_hz: float, seconds: float = 8.0) -> float:
    """CPU share of one cable-rig-sim process at real time, measured after a warm-up."""
    import rclpy
    from geometry_msgs.msg import TransformStamped
    from rclpy.executors import SingleThreadedExecutor
    from visualization_msgs.msg import MarkerArray

    exe = Path(sys.executable).parent / "cable-rig-sim"
    args = ["-p", f"engine:={engine}", "-p", f"scene_rate_hz:={scene_rate_hz}"]
    proc = subprocess.Popen(
        [str(exe), "--ros-args", *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    rclpy.init()
    node = rclpy.create_node("bench_scene")
    scenes: list[float] = []
    node.create_subscription(MarkerArray, "/rig/scene", lambda _m: scenes.append(1.0), 10)
    node.create_subscription(TransformStamped, "/rig/transform", lambda _m: None, 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        warm = time.monotonic() + 6.0  # start-up (MuJoCo's statics) and discovery
        while time.monotonic() < warm:
            executor.spin_once(timeout_sec=0.05)
        seen0 = len(scenes)
        share = cpu_share_while_spinning(proc.pid, executor, seconds, timeout_s=0.05)
        if scene_rate_hz > 0 and len(scenes) - seen0 < 0.5 * scene_rate_hz * seconds:
            print(f"  (only {len(scenes) - seen0} scenes received in {seconds:g} s)")
        return share
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        node.destroy_node()
        rclpy.shutdown()


def scene_cost(repeats: int = 3) -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(random.choice(ISOLATED_DOMAIN_IDS))
    for engine in ("native", "mujoco"):
        shares: dict[float, list[float]] = {0.0: [], 10.0: []}
        for _ in range(repeats):
            for rate in shares:
                shares[rate].append(_rig_cpu_share(engine, rate))
        off, on = (sum(v) / len(v) for v in shares.values())
        print(
            f"rig node CPU at real time, {engine} engine: scene off {100 * off:.1f} %, "
            f"scene at 10 Hz {100 * on:.1f} % of one core = {on / off:.2f} x "
            f"(means of {repeats} alternating runs; off "
            f"{', '.join(f'{100 * v:.1f}' for v in shares[0.0])} %, on "
            f"{', '.join(f'{100 * v:.1f}' for v in shares[10.0])} %)"
        )


def main() -> None:
    fast_rig()
    payload_change_gaps()
    scene_cost()


def _achieved(rtf: float, one_step_per_tick: bool, seconds: float = 6.0) -> tuple[float, float]:
    """(achieved factor from /clock, CPU share of the rig) over ``seconds`` after a warm-up."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState

    # The pacing before StepPacer: a tick every dt / rtf, one step each.
    before = "import cable_rig_sim.pacing as p; p.MIN_TICK_S = 0.0; p.MAX_TICK_STEPS = 1; "
    start = "from cable_rig_sim.main import main; main()"
    code = (before if one_step_per_tick else "") + start
    args = ["-p", "publish_clock:=true", "-p", f"real_time_factor:={rtf}"]
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "--ros-args", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rclpy.init()
    node = rclpy.create_node("bench_fast_rig")
    clock: list[float] = []
    node.create_subscription(
        Clock, "/clock", lambda m: clock.append(m.clock.sec + m.clock.nanosec * 1e-9), 100
    )
    node.create_subscription(Imu, "/rig/imu", lambda _m: None, 100)
    node.create_subscription(JointState, "/rig/joint_states", lambda _m: None, 100)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        warm = time.monotonic() + 5.0
        while time.monotonic() < warm or not clock:
            executor.spin_once(timeout_sec=0.01)
        sim0, wall0 = clock[-1], time.monotonic()
        share = cpu_share_while_spinning(proc.pid, executor, seconds)
        return (clock[-1] - sim0) / (time.monotonic() - wall0), share
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        node.destroy_node()
        rclpy.shutdown()


def fast_rig(rounds: int = 3) -> None:
    """Alternating runs, medians: the factor one run achieves here varies by a third from
    minute to minute with the machine's other load; the ratio to the run beside it less."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(random.choice(ISOLATED_DOMAIN_IDS))
    for rtf in (25.0, 100.0):
        runs = [
            (*_achieved(rtf, one_step_per_tick=False), *_achieved(rtf, one_step_per_tick=True))
            for _ in range(rounds)
        ]
        paced, paced_cpu, single, single_cpu = (
            statistics.median(r[i] for r in runs) for i in range(4)
        )
        print(
            f"asked for {rtf:g}x real time: {paced:.1f}x achieved ({paced_cpu:.0%} of a core); "
            f"one step per tick {single:.1f}x ({single_cpu:.0%}): "
            f"{statistics.median(r[0] / r[2] for r in runs):.1f}x faster (medians of {rounds} "
            f"alternating pairs; achieved {', '.join(f'{r[0]:.1f}' for r in runs)}x)"
        )


def payload_change_gaps() -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(random.choice(ISOLATED_DOMAIN_IDS))
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from sensor_msgs.msg import Imu

    from cable_rig_sim.physics import CableRig, RigParams

    rig = CableRig(RigParams())
    start = time.perf_counter()
    for cog in COGS_M:
        rig.set_payload(cog_offset_m=cog)
    inline_s = (time.perf_counter() - start) / len(COGS_M)

    exe = Path(sys.executable).parent / "cable-rig-sim"
    proc = subprocess.Popen([str(exe)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node("bench_rig_node")
    stamps: list[float] = []
    node.create_subscription(Imu, "/rig/imu", lambda _: stamps.append(time.monotonic()), 100)
    client = AsyncParameterClient(node, "/cable_rig_sim")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 60
        while len(stamps) < 300 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        steady_s = max_gap_s(stamps[-200:])
        gaps_s = []
        for cog in COGS_M:
            t0 = time.monotonic()
            future = client.set_parameters([Parameter("cog_offset_m", value=list(cog))])
            executor.spin_until_future_complete(future, timeout_sec=30)
            settled = time.monotonic() + 1.0
            while time.monotonic() < settled:
                executor.spin_once(timeout_sec=0.01)
            gaps_s.append(max_gap_s([t for t in stamps if t >= t0 - 0.05]))
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        node.destroy_node()
        rclpy.shutdown()
    print(f"longest rig/imu gap without a change: {steady_s * 1e3:.0f} ms (period 10 ms)")
    for cog, gap_s in zip(COGS_M, gaps_s, strict=True):
        print(
            f"cog_offset_m -> {list(cog)}: longest gap {gap_s * 1e3:.0f} ms = "
            f"{gap_s / steady_s:.2f} x the steady one"
        )
    print(
        f"a rebuild on the stepping path (set_payload here): {inline_s * 1e3:.0f} ms = "
        f"{inline_s / steady_s:.1f} x the steady gap"
    )


if __name__ == "__main__":
    main()
