"""Entry script ``leveling-view`` (``ros2 run leveling_bringup leveling_view``): the node of
``leveling_bringup.view``.

Light on purpose: it imports neither rclpy nor foxglove, so SIGINT and SIGTERM are caught
before the node's imports start (leveling_common.node_main).
"""

from __future__ import annotations

from leveling_common.node_main import run_node


def main(args: list[str] | None = None) -> None:
    """Run the view; exits 0 on SIGINT or SIGTERM, 2 with one line when it cannot start."""
    run_node("leveling_view", "leveling_bringup.view", args)


if __name__ == "__main__":
    main()
