"""What every bag command line shares: one-line errors and a clean Ctrl-C."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from .errors import BagError

if TYPE_CHECKING:
    from rclpy.node import Node

    from leveling_common.node_main import StopSignals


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


@contextmanager
def ros_node(
    prog: str, argv: Sequence[str], stop: StopSignals, name: str, **node_args: Any
) -> Iterator[Node]:
    """rclpy started with the command's ``--ros-args`` and the node ``name``, both ended on
    leaving.

    From here a stop signal is only recorded (``stop.defer``): what follows must finish
    cleanly (a bag closed, a player between two messages).
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop.defer()
    rclpy.init(args=[prog, *argv], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(name, **node_args)
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
