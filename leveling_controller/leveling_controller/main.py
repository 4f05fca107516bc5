"""Entry script ``leveling-controller`` (``ros2 run leveling_controller leveling_controller``): the node of ``leveling_controller.node``.

Light on purpose: it imports neither rclpy nor numpy, so SIGINT and SIGTERM are caught
before the node's imports start (leveling_common.node_main).
"""

from __future__ import annotations

from leveling_common.node_main import run_node


def main(args: list[str] | None = None) -> None:
    """Run the node; standard ``--ros-args`` are honoured.

    Exits 0 on SIGINT or SIGTERM, 2 with a one-line reason on stderr when the model or a parameter is bad.
    """
    run_node("leveling_controller", "leveling_controller.node", args)


if __name__ == "__main__":
    main()
