"""The entry point of every node executable: one start-up, one orderly stop, two exit codes.

rclpy's own signal handlers shut the context down while callbacks may still be running, so
a node stopped by Ctrl-C or SIGTERM now and then exits 1 with "publisher's context is
invalid" or a failed wait set (ros-environment.md). Here rclpy installs no handlers; ours
(``StopSignals``) record the signal, the executor is woken, and the node is destroyed and
the context shut down in that order, with nothing left running.

Two rclpy traps shape the spin loop (``spin_until_stopped``):

- ``Executor.spin_until_future_complete`` adds a done callback to its future on every
  iteration (rclpy 7.1.6, ros2/rclpy#1371): spun for a node's whole life it grows without
  bound, 0.2 GB per node per hour here. ``spin_once()`` without a timeout keeps nothing
  (and, unlike ``spin_once(timeout)``, builds no timer per call).
- Python runs a signal handler only when the main thread is back in Python, and the
  executor's wait returns only when an entity is ready: on simulated time with no /clock
  nothing ever is. So the C-level wake-up fd (``signal.set_wakeup_fd``) is read by a thread
  that triggers a guard condition, which ends the wait at once, in every state.
  rclpy's C++ ``EventsExecutor`` (``events_executor``) takes no guard conditions, and its
  ``wake()`` does not end ``spin_once`` (both tried on rclpy 7.1.5): it is spun with a
  timeout instead, which costs it nothing (its timeout is no Python timer), and a signal
  is seen within ``EVENTS_POLL_S``.

Exit codes: 0 after SIGINT or SIGTERM (or an external shutdown), 2 with one line on stderr
when the node cannot start (bad ``--ros-args``, a bad parameter, an unusable model file);
anything else is a bug, and Python's own 1 with its traceback says so.
"""

from __future__ import annotations

import gc
import importlib
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    from rclpy.executors import Executor
    from rclpy.guard_condition import GuardCondition
    from rclpy.node import Node

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass(frozen=True)
class NodeSpec:
    """What ``run_node`` needs of a node module (its ``NODE_SPEC``).

    Attributes:
        make_node: builds the node (after rclpy.init, in the global context).
        startup_errors: what ``make_node`` raises for bad parameters or files: one line, 2.
        make_executor: builds the executor (default: rclpy's single-threaded one, which
            serves every kind of entity; ``events_executor`` costs a node a fraction of the
            CPU, but serves no Python waitables or guard conditions).
        prepare: slow start-up work that needs no ROS (loading compiled code), run while
            a stop signal still ends the process at once, before rclpy.init.
    """

    make_node: Callable[[], Node]
    startup_errors: tuple[type[BaseException], ...]
    make_executor: Callable[[], Executor] | None = None
    prepare: Callable[[], None] | None = None


class StopSignals:
    """SIGINT and SIGTERM, caught from ``__enter__`` to ``__exit__``, in three stages.

    1. Until ``defer()``: nothing exists that needs stopping (imports, argument parsing,
       reading a bag), so a signal ends the process at once, exit code 0. Raising inside
       an import instead is not safe: rclpy turns it into an ImportError with a traceback.
    2. From ``defer()`` (call it right before ``rclpy.init``): a signal is recorded in
       ``requested`` and start-up runs on; check ``requested`` before doing more.
    3. In ``with waking(node, executor)``: a signal also triggers a guard condition of
       ``node``, so an executor waiting on that node returns at once, whatever else is or is
       not ready (an events executor, which takes no guard, is spun with a timeout instead).

    Later signals, while stopping, are recorded and otherwise ignored: no traceback.
    """

    def __init__(self) -> None:
        self.requested: list[int] = []
        self._deferred = False
        self._guard: GuardCondition | None = None
        self._lock = threading.Lock()  # the guard is never triggered while it is dropped
        self._reader, self._writer = socket.socketpair()
        self._writer.setblocking(False)  # set_wakeup_fd needs a non-blocking fd
        self._previous: dict[int, object] = {}
        self._previous_fd = -1
        self._thread = threading.Thread(target=self._forward, name="stop-signals", daemon=True)

    def __enter__(self) -> StopSignals:
        self._thread.start()
        self._previous_fd = signal.set_wakeup_fd(self._writer.fileno(), warn_on_full_buffer=False)
        self._previous = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        signal.set_wakeup_fd(self._previous_fd)
        self._writer.close()  # the reader sees end-of-file: the thread ends
        self._thread.join(timeout=1.0)
        self._reader.close()
        for s, handler in self._previous.items():
            # Asked to stop, the program ends right after this block: a later signal must
            # not kill it halfway through its exit (Python's default for SIGINT is a
            # traceback). Otherwise (an error, a normal end, a test) the old handlers return.
            signal.signal(s, signal.SIG_IGN if self.requested else handler)  # type: ignore[arg-type]

    def defer(self) -> None:
        """Stage 2: from now a signal is only recorded (something will need an orderly stop)."""
        self._deferred = True

    @contextmanager
    def waking(self, node: Node, executor: Executor) -> Iterator[None]:
        """Stage 3, for the ``with`` block: a signal also triggers a guard condition of ``node``.

        The guard is dropped at the block's end, before ``node`` may be destroyed: a late
        signal must not trigger a destroyed guard.
        """
        self._deferred = True
        if not _takes_guards(executor):
            yield  # spin_until_stopped polls it
            return
        guard = node.create_guard_condition(lambda: None)
        with self._lock:
            self._guard = guard
        if self.requested:
            guard.trigger()
        try:
            yield
        finally:
            with self._lock:
                self._guard = None
            node.destroy_guard_condition(guard)

    def _on_signal(self, signum: int, _frame: object) -> None:
        if not self._deferred:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)  # stage 1: nothing to stop, nothing to lose
        self.requested.append(signum)

    def _forward(self) -> None:
        """Thread: each byte of the wake-up fd is a signal; wake the executor's wait."""
        while self._reader.recv(64):
            with self._lock:
                if self._guard is not None:
                    self._guard.trigger()  # rcl guard conditions: any thread may trigger


EVENTS_POLL_S = 0.1  # how soon an events executor sees a stop signal


def events_executor() -> Executor:
    """rclpy's C++ events executor: waits and dispatches without rebuilding a wait set."""
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def _takes_guards(executor: Executor) -> bool:
    """Whether ``executor`` is one of rclpy's Python executors (the events executor is not)."""
    from rclpy.executors import Executor

    return isinstance(executor, Executor)


def spin_until_stopped(executor: Executor, stop: StopSignals) -> None:
    """Spin ``executor`` until a stop signal (inside ``stop.waking``) or an external shutdown."""
    from rclpy.executors import ExternalShutdownException

    timeout_s = None if _takes_guards(executor) else EVENTS_POLL_S
    try:
        while not stop.requested:
            executor.spin_once(timeout_sec=timeout_s)
    except ExternalShutdownException:
        pass


def run_node(prog: str, node_module: str, args: list[str] | None = None) -> None:
    """Start the node ``node_module.NODE_SPEC`` builds, spin it until a stop signal; exits.

    The node's module is imported here, after the stop signals are caught: the entry script
    stays light (no rclpy, no numpy), so a signal during the imports ends the process too.

    Args:
        prog: the executable's name, first word of every error line.
        node_module: dotted name of the module holding ``NODE_SPEC`` (a ``NodeSpec``).
        args: command line (default ``sys.argv``); ``--ros-args`` are honoured.
    """
    with StopSignals() as stop:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        spec = importlib.import_module(node_module).NODE_SPEC
        if not isinstance(spec, NodeSpec):
            raise TypeError(f"{node_module}.NODE_SPEC is not a NodeSpec")
        if spec.prepare is not None:
            spec.prepare()
        stop.defer()
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as error:  # rcl's own error type is private: bad --ros-args
            _fail(prog, f"cannot start: {error}")
        node = None
        make_executor = spec.make_executor or SingleThreadedExecutor
        spinner = make_executor()
        try:
            if stop.requested:  # asked to stop while rclpy started: build no node
                sys.exit(0)
            try:
                node = spec.make_node()
            except spec.startup_errors as error:
                _fail(prog, str(error) or type(error).__name__)
            spinner.add_node(node)
            # What start-up made (modules, compiled code, the node) lives to the end: out of
            # the collector's sight, neither the periodic collections nor the one at exit
            # walk it (with numba loaded that one took 0.5 s, 1.4 s on a loaded machine).
            gc.freeze()
            with stop.waking(node, spinner):
                spin_until_stopped(spinner, stop)
        finally:
            close(spinner, node)
            rclpy.try_shutdown()
    sys.exit(0)


CALLBACK_WAIT_S = 0.5  # of the 2 s a stop may take (0.2-0.3 s typically)


def close(executor: Executor, node: Node | None) -> None:
    """The executor's worker callbacks finish, the executor shuts down, the node goes."""
    _wait_for_callbacks(executor, CALLBACK_WAIT_S)
    executor.shutdown()
    if node is not None:
        node.destroy_node()


def _wait_for_callbacks(executor: Executor, timeout_s: float) -> None:
    """Let the callbacks of a worker thread finish, the queued ones too, at most timeout_s.

    Called before ``Executor.shutdown``: rclpy 7.1.6's means to wait for running callbacks
    but never does (it tests ``_is_shutdown`` right after setting it), destroys the guard
    condition every callback triggers when it ends, and a callback already handed to the
    thread pool still starts after it (its task holds the ``is_shutdown`` of the moment it
    was made). Such a callback fails, and Python prints "The following exception was never
    retrieved: cannot use Destroyable" (the rig stopped mid-step, one soak run in two);
    cancelled, its coroutine is "never awaited". So the pool runs what it holds and its
    threads end first. The pool is private: without one (another executor, or another
    rclpy) callbacks ran in the thread that spun, which has returned.
    """
    from concurrent.futures import ThreadPoolExecutor  # not before the signals are caught

    pool = getattr(executor, "_executor", None)
    if not isinstance(pool, ThreadPoolExecutor):
        return
    pool.shutdown(wait=False)  # its threads end once their queue is empty
    end = time.monotonic() + timeout_s
    for thread in list(getattr(pool, "_threads", ())):
        thread.join(max(0.0, end - time.monotonic()))


def _fail(prog: str, text: str) -> NoReturn:
    """One line on stderr and exit code 2 (the context is shut down by the caller's finally)."""
    print(f"{prog}: {text}".splitlines()[0], file=sys.stderr)
    sys.exit(2)
