"""The entry point of every node executable: one start-up, one orderly stop, two exit codes.

rclpy's own signal handlers shut the context down while callbacks may still be running, so
a node stopped by Ctrl-C or SIGTERM now and then exits 1 with "publisher's context is
invalid" or a failed wait set (ros-environment.md). Here rclpy installs no handlers; ours
only trigger a guard condition, the executor returns from its wait, and the node is
destroyed and the context shut down in that order, with nothing left running.

Exit codes: 0 after SIGINT or SIGTERM (or an external shutdown), 2 with one line on stderr
when the node cannot start (bad ``--ros-args``, a bad parameter, an unusable model file);
anything else is a bug, and Python's own 1 with its traceback says so.

The bag tools (``leveling_controller.bag``) keep their own handling of the same kind: the
bag library imports nothing of the project, so it cannot use this module.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    from rclpy.executors import Executor
    from rclpy.node import Node

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def run_node(
    prog: str,
    make_node: Callable[[], Node],
    startup_errors: tuple[type[BaseException], ...],
    args: list[str] | None = None,
    executor: Callable[[], Executor] | None = None,
) -> None:
    """Start the node ``make_node`` builds, spin it until a stop signal, stop it; exits.

    Args:
        prog: the executable's name, first word of every error line.
        make_node: builds the node (after rclpy.init, in the global context).
        startup_errors: what ``make_node`` raises for bad parameters or files: one line, 2.
        args: command line (default ``sys.argv``); ``--ros-args`` are honoured.
        executor: builds the executor (default: single-threaded).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future

    requested: list[int] = []
    wake: list[Callable[[], None]] = []

    def on_signal(signum: int, _frame: object) -> None:
        requested.append(signum)
        for trigger in wake:
            trigger()

    previous = {s: signal.signal(s, on_signal) for s in STOP_SIGNALS}
    try:
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as error:  # rcl's own error type is private: bad --ros-args
            _fail(prog, f"cannot start: {error}")
        node = None
        spinner = executor() if executor is not None else SingleThreadedExecutor()
        try:
            try:
                node = make_node()
            except startup_errors as error:
                _fail(prog, str(error) or type(error).__name__)
            stop: Future = Future()
            guard = node.create_guard_condition(lambda: stop.set_result(True))
            wake.append(guard.trigger)
            spinner.add_node(node)
            if not requested:  # a signal during construction: stop without spinning
                spinner.spin_until_future_complete(stop)
        except ExternalShutdownException:
            pass
        finally:
            spinner.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    sys.exit(0)


def _fail(prog: str, text: str) -> NoReturn:
    """One line on stderr and exit code 2 (the context is shut down by the caller's finally)."""
    print(f"{prog}: {text}".splitlines()[0], file=sys.stderr)
    sys.exit(2)
