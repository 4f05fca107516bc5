"""The yardstick of the soak: a plain rclpy node, nothing of this project.

It receives what the controller and the sensor receive (rig/imu, rig/joint_states,
rig/inclination) on the rig's simulated clock with a 50 Hz timer, spinning with
``spin_once()`` as rclpy's own examples do. Whatever its memory does over a soak is
rclpy's and the middleware's; a node of ours may grow by that and little more.

    python -m tests.soak.reference    # stops on SIGINT/SIGTERM
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable


def main() -> None:
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.clock import Clock
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import Imu, JointState

    stop: list[int] = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(
        "soak_reference", parameter_overrides=[Parameter("use_sim_time", value=True)]
    )
    counts = {"imu": 0, "joint_states": 0, "inclination": 0, "ticks": 0}

    def count(key: str) -> Callable[..., None]:
        def on_message(_msg: object = None) -> None:
            counts[key] += 1

        return on_message

    node.create_subscription(Imu, "rig/imu", count("imu"), qos_profile_sensor_data)
    node.create_subscription(JointState, "rig/joint_states", count("joint_states"), 10)
    node.create_subscription(
        Vector3Stamped, "rig/inclination", count("inclination"), qos_profile_sensor_data
    )
    node.create_timer(0.02, count("ticks"))
    # The plainest stop: Python handlers, run when a wait returns (a 10 Hz wall timer).
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, _frame: stop.append(signum))
    wall = Clock()
    node.create_timer(0.1, lambda: None, clock=wall)
    # Progress for the soak harness: messages so far, every 2 s of wall time.
    node.create_timer(2.0, lambda: print(f"progress: {counts['imu']} imu", flush=True), clock=wall)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stop:
        executor.spin_once()
    node.get_logger().info("stopping: " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    node.destroy_node()
    rclpy.try_shutdown()
    sys.exit(0)


if __name__ == "__main__":
    main()
