"""The soak's operator: an in-process rclpy node that changes the payload, cycles enable,
and measures control latency, on the stack's domain (``make soak`` and the soak test)."""

from __future__ import annotations

import statistics
import threading
import time
from typing import Any

from tests.ros_harness import host_context

# Eccentric payloads the rig tilts under, so the controller levels again after each change.
PAYLOADS = [(60.0, [0.01, -0.005, -0.2]), (40.0, [-0.01, 0.008, -0.25]), (50.0, [0.0, 0.0, -0.2])]


def applied(answer: str) -> bool:
    """Whether a SetParameters answer (its text) accepted every parameter it set."""
    return "successful=True" in answer and "successful=False" not in answer


class Operator:
    """An in-process rclpy node on the stack's domain: parameters, enable, latency probe.

    Without ``probe`` it hears neither /clock nor /diagnostics, which at a high real-time
    factor would cost the harness as much as a node.
    """

    def __init__(self, domain_id: int, probe: bool = True) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.srv import SetParameters
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from std_srvs.srv import SetBool

        self.context = host_context(domain_id)
        self.node = rclpy.create_node("soak_operator", context=self.context)
        self.params = self.node.create_client(SetParameters, "/cable_rig_sim/set_parameters")
        self.enable = self.node.create_client(SetBool, "/leveling_controller/enable")
        self.clock_wall: dict[int, float] = {}  # sim ns -> wall s it was heard (while probing)
        self.latencies_ms: list[float] = []
        self.probing = False
        if probe:
            self.node.create_subscription(Clock, "/clock", self._on_clock, 1000)
            self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 100)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spinning = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._spinning:
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception as error:  # keep the operator alive, and say what happened
                print(f"  operator: {error!r}", flush=True)

    def _on_clock(self, msg: Any) -> None:
        if self.probing:
            self.clock_wall[msg.clock.sec * 1_000_000_000 + msg.clock.nanosec] = time.monotonic()

    def _on_diag(self, msg: Any) -> None:
        if not self.probing or not any(s.name.endswith("leveling") for s in msg.status):
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        heard = self.clock_wall.get(stamp)
        if heard is not None:
            self.latencies_ms.append(1e3 * (time.monotonic() - heard))

    def probe_latency(self, seconds: float) -> tuple[int, float, float]:
        """(N, median, max) control latency in wall ms over the next ``seconds``."""
        self.latencies_ms, self.clock_wall, self.probing = [], {}, True
        time.sleep(seconds)
        self.probing = False
        got = sorted(self.latencies_ms)
        if not got:
            return 0, float("nan"), float("nan")
        return len(got), statistics.median(got), got[-1]

    def set_payload(self, mass_kg: float, cog_m: list[float]) -> str:
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        request = SetParameters.Request(
            parameters=[
                Parameter(
                    name="payload_mass_kg",
                    value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=mass_kg),
                ),
                Parameter(
                    name="cog_offset_m",
                    value=ParameterValue(
                        type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=cog_m
                    ),
                ),
            ]
        )
        return self._call(self.params, request)

    def set_enabled(self, on: bool) -> str:
        from std_srvs.srv import SetBool

        return self._call(self.enable, SetBool.Request(data=on))

    def _call(self, client: Any, request: Any) -> str:
        if not client.wait_for_service(timeout_sec=10.0):
            return f"no {client.srv_name}"
        future = client.call_async(request)
        end = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        return str(future.result()) if future.done() else "no answer in 10 s"

    def close(self) -> None:
        import rclpy

        self._spinning = False
        self._thread.join()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
