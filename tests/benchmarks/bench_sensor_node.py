"""Benchmark of the inclinometer node's CPU: its executable (the events executor) against
rclpy's single-threaded executor, the one it had before, in the same run.

Run: ``.venv/bin/python -m tests.benchmarks.bench_sensor_node``. The sensor runs as its own
process, fed rig/imu at 100 Hz by this one, and publishes rig/inclination at its 20 Hz.
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time
from pathlib import Path

from leveling_common.interface import ISOLATED_DOMAIN_IDS
from tests.benchmarks.processes import cpu_share_while_spinning, on_single_threaded_executor

STARTS = {
    "events executor": [str(Path(sys.executable).parent / "angle-sensor-sim")],
    "single-threaded executor (before)": on_single_threaded_executor(
        "angle_sensor_sim", "angle_sensor_sim.node"
    ),
}


def sensor_cpu_share(start: list[str], seconds: float = 8.0) -> tuple[float, int]:
    """CPU share of the sensor process and the samples it sent while measured."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    proc = subprocess.Popen(
        [*start, "--ros-args", "--log-level", "warn"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rclpy.init()
    node = rclpy.create_node("bench_sensor")
    imu = node.create_publisher(Imu, "/rig/imu", qos_profile_sensor_data)
    samples: list[float] = []
    node.create_subscription(
        Vector3Stamped, "/rig/inclination", lambda _m: samples.append(1.0), qos_profile_sensor_data
    )

    def publish_imu() -> None:
        msg = Imu()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.linear_acceleration.z = 9.81
        msg.orientation.w = 1.0
        imu.publish(msg)

    node.create_timer(0.01, publish_imu)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        warm = time.monotonic() + 4.0
        while time.monotonic() < warm:
            executor.spin_once(timeout_sec=0.01)
        seen0 = len(samples)
        share = cpu_share_while_spinning(proc.pid, executor, seconds)
        return share, len(samples) - seen0
    finally:
        proc.send_signal(2)
        proc.wait(timeout=10)
        node.destroy_node()
        rclpy.shutdown()


def main(repeats: int = 2) -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(random.choice(ISOLATED_DOMAIN_IDS))
    shares: dict[str, list[float]] = {name: [] for name in STARTS}
    for _ in range(repeats):  # alternating: the machine's drift falls on both
        for name, start in STARTS.items():
            share, sent = sensor_cpu_share(start)
            shares[name].append(share)
            if sent == 0:
                print(f"  ({name}: no samples received)")
    for name, values in shares.items():
        print(
            f"inclinometer node CPU, {name}, fed 100 Hz rig/imu: "
            f"{100 * sum(values) / len(values):.1f} % of one core "
            f"(runs: {', '.join(f'{100 * v:.1f}' for v in values)} %)"
        )


if __name__ == "__main__":
    main()
