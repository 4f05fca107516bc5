"""What the three nodes share: one wire contract and one node plumbing.

The rig (``cable_rig_sim``), the sensor (``angle_sensor_sim``) and the controller
(``leveling_controller``) talk through one set of topic names, joint names and message
layouts, and start, declare parameters and stop the same way. None of the three may depend
on another (the controller must run on a real rig without the simulators), so what they
share lives here, below all three:

- ``interface``: names and message layouts of the wire contract (pure, no rclpy).
- ``validation``: the "positive finite number" family of config checks (pure).
- ``params``: ROS parameters declared and read from a config dataclass (rclpy).
- ``node_main``: the entry point of every node executable: signals, exit codes (rclpy).

This package imports nothing else of the project.
"""
