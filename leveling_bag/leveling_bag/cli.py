"""What every bag command line shares: one-line errors and a clean Ctrl-C."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from .errors import BagError


def run_cli(prog: str, body: Callable[[], int]) -> int:
    """Run a command's body; a BagError becomes one line on stderr and exit code 1.

    Ctrl-C outside the command's own handling exits 130 without a traceback.
    """
    try:
        return body()
    except BagError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


def without_ros_args(prog: str, argv: Sequence[str]) -> list[str]:
    """The command's own arguments: ``argv`` without ``--ros-args ...``.

    Raises:
        BagError: The ROS arguments do not parse (rcl's message, without its source lines).
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.utilities import remove_ros_args

    try:
        return remove_ros_args([prog, *argv])[1:]
    except _rclpy.RCLInvalidROSArgsError as exc:
        text = str(exc).removeprefix("Failed to parse ROS arguments: ")
        message = " ".join(text.split(", at ")[0].split())
        raise BagError(f"invalid ROS arguments: {message}") from None
