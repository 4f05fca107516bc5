"""``make soak``: the stack and a recorder for 30 minutes, with what an operator does meanwhile.

Payload changes every 3 minutes, a disable/enable cycle every 5, the sensor restarted at a
third and the rig at two thirds of the run. Prints resident memory and CPU of every process
over time, the achieved real-time factor, control latency (the controller's diagnostics
stamp against the /clock tick of the same simulated time, wall ms) in the first and the
last minute, stop times, and the bag's messages per topic against what was published.

    python -m tests.soak [--minutes 30] [--rtf 5] [--folder out/soak]
"""

from __future__ import annotations

import argparse
import random
import statistics
import threading
import time
from pathlib import Path
from typing import Any

from leveling_common.interface import ISOLATED_DOMAIN_IDS
from tests.soak.stack import Stack, cpu_percent, growth_mb

PAYLOADS = [(60.0, [0.01, -0.005, -0.2]), (40.0, [-0.01, 0.008, -0.25]), (50.0, [0.0, 0.0, -0.2])]


class Operator:
    """An in-process rclpy node on the stack's domain: parameters, enable, latency probe."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.srv import SetParameters
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from std_srvs.srv import SetBool

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("soak_operator", context=self.context)
        self.params = self.node.create_client(SetParameters, "/cable_rig_sim/set_parameters")
        self.enable = self.node.create_client(SetBool, "/leveling_controller/enable")
        self.clock_wall: dict[int, float] = {}  # sim ns -> wall s it was heard (while probing)
        self.latencies_ms: list[float] = []
        self.probing = False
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


def main() -> None:
    p = argparse.ArgumentParser(prog="make soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=30.0)
    # 5x: what 2 cores hold with the whole stack (asked for 20, the rig achieved 3.4-3.8x).
    p.add_argument("--rtf", type=float, default=5.0, help="requested real-time factor")
    p.add_argument("--folder", type=Path, default=Path("out/soak"))
    args = p.parse_args()
    folder = args.folder / time.strftime("%Y%m%d-%H%M%S")
    folder.mkdir(parents=True)
    domain_id = random.choice(ISOLATED_DOMAIN_IDS)
    stack = Stack(folder, domain_id, args.rtf)
    total_s = 60.0 * args.minutes
    events = [(t, "payload") for t in range(180, int(total_s) - 60, 180)]
    events += [(t, "enable cycle") for t in range(300, int(total_s) - 60, 300)]
    events += [(total_s / 3, "sensor restart"), (2 * total_s / 3, "rig restart")]
    events.sort()
    print(
        f"soak: {args.minutes:g} min at real_time_factor {args.rtf:g}, domain {domain_id}, "
        f"{len(events)} events, logs and bag in {folder}",
        flush=True,
    )
    operator = None
    try:
        stack.start_all()
        operator = Operator(domain_id)
        time.sleep(20.0)  # warm-up, then the first minute's latency
        latency_start = operator.probe_latency(40.0)
        start = time.monotonic()
        next_print, payload_i = 0.0, 0
        while (elapsed := time.monotonic() - start) < total_s - 60.0:
            stack.sample()
            while events and events[0][0] <= elapsed:
                _, what = events.pop(0)
                if what == "payload":
                    mass, cog = PAYLOADS[payload_i % len(PAYLOADS)]
                    payload_i += 1
                    answer = operator.set_payload(mass, cog)
                    result = "ok" if "successful=True" in answer else f"failed: {answer}"
                    what += f" {mass:g} kg {cog}: {result}"
                elif what == "enable cycle":
                    answers = [operator.set_enabled(False)]
                    time.sleep(2.0)
                    answers.append(operator.set_enabled(True))
                    ok = all("success=True" in a for a in answers)
                    what += ": ok" if ok else f": failed: {answers}"
                else:
                    name = what.split()[0]
                    stack.stop(name)
                    stack.start(name)
                print(f"  {elapsed:6.0f} s: {what}", flush=True)
            if elapsed >= next_print:
                next_print += 300.0
                print(
                    f"  {elapsed:6.0f} s: "
                    + ", ".join(
                        f"{n} {p.samples[-1].rss_mb:.1f} MB"
                        for n, p in stack.processes.items()
                        if p.samples
                    ),
                    flush=True,
                )
            time.sleep(5.0)
        stack.sample()
        latency_end = operator.probe_latency(40.0)
        codes = stack.stop_all()
    finally:
        if operator is not None:
            operator.close()
        stack.kill_all()
    report(stack, codes, latency_start, latency_end, args.rtf)


def _growth(samples: list[Any], warmup_s: float) -> str:
    """Growth after warm-up, or "-" when a late restart left too few samples."""
    try:
        return f"{growth_mb(samples, warmup_s):+.2f}"
    except ValueError:
        return "-"


def report(
    stack: Stack,
    codes: dict[str, int],
    start: tuple[int, float, float],
    end: tuple[int, float, float],
    rtf: float,
) -> None:
    from leveling_bag import BagReader

    with (stack.folder / "samples.csv").open("w") as out:  # every sample, for plots
        out.write("process,wall_s,rss_mb,cpu_s\n")
        for name, proc in stack.processes.items():
            for x in proc.samples:
                out.write(f"{name},{x.wall_s:.1f},{x.rss_mb:.2f},{x.cpu_s:.2f}\n")
    print(
        "\nprocess      RSS first -> last (MB)  growth after 60 s of its last start (MB)  CPU (% of a core)  stops (s)"
    )
    for name, p in stack.processes.items():
        live = [s for s in p.samples if s.wall_s >= p.started_s]
        print(
            f"{name:12s} {live[0].rss_mb:7.1f} -> {live[-1].rss_mb:7.1f}"
            f"  {_growth(live, p.started_s + 60.0):>22s}  {cpu_percent(live):17.0f}"
            f"  {', '.join(f'{s:.2f}' for s in p.stop_s)}  exit {codes.get(name)}"
        )
    rig_lives = stack.processes["rig"].lives
    sim_s = sum(float(life["s"]) for life in rig_lives)
    wall_s = sum(stack.processes["rig"].alive_s)
    print(
        f"real-time factor: asked {rtf:g}, achieved {sim_s / wall_s:.2f} "
        f"({sim_s:.0f} simulated s in {wall_s:.0f} wall s, {len(rig_lives)} rig lives)"
    )
    for label, (n, med, worst) in (("first minute", start), ("last minute", end)):
        print(f"control latency, {label}: N = {n}, median {med:.1f} ms, max {worst:.1f} ms (wall)")
    counts: dict[str, int] = {}
    with BagReader(stack.bag) as reader:
        for m in reader.messages():
            counts[m.topic] = counts.get(m.topic, 0) + 1
    published = {
        "/rig/imu": sum(int(life["steps"]) for life in rig_lives),
        "/rig/inclination": sum(int(x["published"]) for x in stack.processes["sensor"].lives),
        "/rig/position_commands": sum(
            int(x["commands"]) for x in stack.processes["controller"].lives
        ),
    }
    for topic, n in published.items():
        print(
            f"{topic}: {counts.get(topic, 0)} in the bag of {n} published "
            f"({n - counts.get(topic, 0)} missing, restarts included)"
        )


if __name__ == "__main__":
    main()
