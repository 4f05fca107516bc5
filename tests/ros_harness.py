"""In-process ROS tests: nodes and a probe on one executor, driven by the test (one copy).

Every in-process node test builds its nodes in the ``ros_context`` fixture's context
(discovery off, random domain), adds them to a ``Nodes`` and spins it until what it waits
for has happened; ``close`` stops the executor and destroys the nodes.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

_ENVIRONMENT = threading.Lock()


def host_context(domain_id: int) -> Any:
    """An initialised rclpy context that discovers this host's processes on ``domain_id``.

    The test session's contexts see only this process (conftest sets discovery OFF), and
    rcl reads the range from the environment when a context starts: so it is LOCALHOST,
    as the tests' own processes have it, for that moment only.
    """
    import rclpy
    from rclpy.context import Context

    context = Context()
    with _ENVIRONMENT:
        saved = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        try:
            rclpy.init(context=context, domain_id=domain_id)
        finally:
            if saved is None:
                del os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]
            else:
                os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = saved
    return context


def params(values: dict[str, Any]) -> list[Parameter]:
    """Parameter overrides from a dict."""
    return [Parameter(k, value=v) for k, v in values.items()]


def namespaced(namespace: str = "", clock: str = "") -> list[str]:
    """Node command-line arguments: ``-r __ns:=namespace`` and ``-r /clock:=clock``."""
    args = ["--ros-args"]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    if clock:
        args += ["-r", f"/clock:={clock}"]
    return args


class Nodes:
    """Nodes on one single-threaded executor, plus a probe node for the test's own traffic."""

    def __init__(self, context: Any, namespace: str = "") -> None:
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        self.nodes: list[Node] = []
        self.probe = self.add(Node("probe", namespace=namespace or None, context=context))

    def add(self, node: Any) -> Any:
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(
        self, done: Callable[[], bool], max_spins: int = 500, timeout_sec: float = 0.01
    ) -> None:
        for _ in range(max_spins):
            if done():
                return
            self.executor.spin_once(timeout_sec=timeout_sec)
        raise AssertionError("condition not reached")

    def drain(self, spins: int = 20, timeout_sec: float = 0.001) -> None:
        for _ in range(spins):
            self.executor.spin_once(timeout_sec=timeout_sec)

    def call(self, client: Any, request: Any) -> Any:
        """Call a service through a probe client and wait for the answer."""
        self.spin_until(client.service_is_ready)
        future = client.call_async(request)
        self.spin_until(future.done)
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        for node in reversed(self.nodes):
            node.destroy_node()
