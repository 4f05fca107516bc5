"""Entry script ``cable-rig-sim`` (``ros2 run cable_rig_sim cable_rig_sim``): the node of ``cable_rig_sim.node``.

Light on purpose: it imports neither rclpy nor numpy, so SIGINT and SIGTERM are caught
before the node's imports start (leveling_common.node_main).
"""

from __future__ import annotations

from leveling_common.node_main import run_node


def main(args: list[str] | None = None) -> None:
    """Run the node; standard ``--ros-args`` are honoured.

    Exits 0 on SIGINT or SIGTERM, 2 with a one-line reason on stderr when a parameter is bad.
    """
    run_node("cable_rig_sim", "cable_rig_sim.node", args)


if __name__ == "__main__":
    main()
