"""The floor for the controller's CPU figure: a node that does nothing with the same traffic.

It subscribes to the controller's two inputs, publishes a command at ``rate_hz`` and spins
rclpy's events executor, as the controller does; what the controller costs above this is
its own work. Started by ``bench_controller`` as ``python -m tests.benchmarks.plain_node``.
"""

from __future__ import annotations

import signal
import sys

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.experimental import EventsExecutor
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


def main() -> None:
    stop: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, _frame: stop.append(signum))
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)  # ours: above
    node = rclpy.create_node("leveling_controller")
    node.create_subscription(
        Vector3Stamped, "/rig/inclination", lambda _m: None, qos_profile_sensor_data
    )
    node.create_subscription(JointState, "/rig/joint_states", lambda _m: None, 10)
    commands = node.create_publisher(Float64MultiArray, "/rig/position_commands", 10)
    rate_hz = node.declare_parameter("rate_hz", 50.0).value
    command = Float64MultiArray(data=[0.0, 0.0])  # one message, as the controller does
    node.create_timer(1.0 / rate_hz, lambda: commands.publish(command))
    executor = EventsExecutor()
    executor.add_node(node)
    while not stop:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
