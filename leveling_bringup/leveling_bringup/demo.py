"""``leveling-demo`` (``make demo``): level payloads live, the stack started from its launch file.

A small supervisor (``ros2 launch`` is not on PyPI): reads ``leveling.launch.xml`` from
``$(find-pkg-share leveling_bringup)/launch`` with the project's own interpreter
(`launch_file`), once per rig with the rig's namespace and start tilt, and starts the
processes it lists (rig, sensor, controller; the controller disabled, on the rig's
simulated clock at ``--rtf`` times real time) on a domain id of their own with localhost
discovery; waits until every controller receives angles and joint states; enables them
(t = 0 of each run); shows a progress line; records each rig's topics to its own bag under
``bags/``; stops every process in order with SIGINT (also on Ctrl-C); prints the settling
time and final angles per rig and draws theta(t) and u(t) to a PNG under ``--output-dir``,
with a rendered picture of the rig (MuJoCo, headless) at its start and levelled beside it.

``--rigs 2`` levels two rigs side by side in one domain, in namespaces ``/cellA`` and
``/cellB`` from different start tilts, each on its own clock (``<ns>/clock``), and checks
that the sets do not talk to each other: every topic of a set's nodes lies in its
namespace, and each bag holds only its own namespace's topics (and /diagnostics).
Exit code 0 when every true tilt stays below 0.2 deg from at most 20 s on (and, with
several rigs, no cross-talk was seen).
"""

from __future__ import annotations

import argparse
import math
import os
import random
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import IO, Any

import numpy as np

from cable_rig_sim.engines import ENGINES
from leveling_bringup import launch_file
from leveling_common import interface as wire
from leveling_common.interface import ISOLATED_DOMAIN_IDS
from leveling_evaluation.lockstep import settling_time_s
from leveling_training.train import PAPER_START_ANGLES_DEG

BAND_DEG = 0.2
DEADLINE_S = 20.0
LAUNCH_FILE = "launch/leveling.launch.xml"
SERVICE_TIMEOUT_S = 10.0  # for the enable service to appear, and then to answer
# Short names for the nodes of leveling.launch.xml in the demo's messages.
ROLES = {
    "cable_rig_sim": "rig",
    "angle_sensor_sim": "sensor",
    "leveling_controller": "controller",
    "bag_recorder": "recorder",
    "leveling_view": "view",
}
VIEW_PORT = 8765  # of the first rig's live view; the next rig's is one more
# Names every node has outside its namespace, by ROS convention.
GLOBAL_TOPICS = frozenset({"/diagnostics", "/rosout", "/parameter_events"})


@dataclass
class Child:
    """One supervised process; its output goes to a log file."""

    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    log: IO[bytes] | None = None

    def start(self, env: dict[str, str]) -> None:
        self.log = self.log_path.open("wb")
        # Own process group: a Ctrl-C reaches the supervisor only, which stops us in order.
        self.proc = subprocess.Popen(
            self.argv, env=env, stdout=self.log, stderr=subprocess.STDOUT, process_group=0
        )

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL; returns the exit code (None: never started)."""
        if self.log is not None:  # also when start() opened it and then failed
            self.log.close()
        if self.proc is None:
            return None
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                continue
        return self.proc.wait()

    def tail(self, lines: int = 5) -> str:
        text = self.log_path.read_text(errors="replace").strip().splitlines()
        return "\n".join(f"    {line}" for line in text[-lines:])


@dataclass
class Series:
    """What the observer saw, in simulated seconds."""

    true: list[tuple[float, float, float]] = field(default_factory=list)
    measured: list[tuple[float, float, float]] = field(default_factory=list)
    units: list[tuple[float, float, float]] = field(default_factory=list)
    commands: list[tuple[float, float, float]] = field(default_factory=list)
    output: list[tuple[float, float, float]] = field(default_factory=list)
    scenes: list[tuple[float, Any]] = field(default_factory=list)  # rig/scene, 1 per SCENE_KEEP_S
    state: str = "-"
    controller_values: dict[str, str] = field(default_factory=dict)

    @property
    def now_s(self) -> float:
        return self.true[-1][0] if self.true else 0.0


@dataclass
class Rig:
    """One node set (rig, sensor, controller) in its namespace, and what it is observed doing."""

    namespace: str  # "" or e.g. "/cellA"
    tilt_deg: tuple[float, float]
    plan: launch_file.LaunchPlan
    children: list[Child]
    series: Series = field(default_factory=Series)
    t0_s: float = math.nan
    writer: Any = None
    recorder: Any = None

    @property
    def label(self) -> str:
        return self.namespace.strip("/")

    def prefix(self) -> str:
        """Message prefix: none for a single rig in the root namespace."""
        return f"{self.namespace}: " if self.namespace else ""

    def controller_fqn(self) -> str:
        return next(p.fqn for p in self.plan.processes if ROLES.get(p.name) == "controller")


def is_controller_status(name: str, fqn: str) -> bool:
    """Whether a /diagnostics status is the controller's at fqn.

    Status names that carry the node's fully qualified name are matched on it; the fixed
    name of an unnamespaced controller is accepted for that controller only.
    """
    from leveling_controller.node import STATUS_NAME

    if re.search(rf"(?<![\w/]){re.escape(fqn)}(?![\w/])", name):
        return True
    return name == STATUS_NAME and fqn == "/leveling_controller"


def _observer(context: Any, rig: Rig) -> Any:
    """The supervisor's node in the rig's namespace: what the progress line and plot need.

    Topic names are relative, as the nodes' own are: they resolve in the rig's namespace.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import MarkerArray

    series = rig.series
    fqn = rig.controller_fqn()

    def stamp(msg: Any) -> float:
        return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

    def on_true(m: Vector3Stamped) -> None:
        series.true.append((stamp(m), math.degrees(m.vector.x), math.degrees(m.vector.y)))

    def on_measured(m: Vector3Stamped) -> None:
        series.measured.append((stamp(m), math.degrees(m.vector.x), math.degrees(m.vector.y)))

    def on_joints(m: JointState) -> None:
        if len(m.position) >= 2:
            series.units.append((stamp(m), 1e3 * m.position[0], 1e3 * m.position[1]))

    def on_command(m: Float64MultiArray) -> None:
        if len(m.data) == 2:
            series.commands.append((series.now_s, 1e3 * m.data[0], 1e3 * m.data[1]))

    def on_scene(m: MarkerArray) -> None:
        if m.markers:
            t_s = stamp(m.markers[0])
            if not series.scenes or t_s >= series.scenes[-1][0] + SCENE_KEEP_S:
                series.scenes.append((t_s, m))

    def on_output(m: Float64MultiArray) -> None:
        if len(m.data) == 6:
            series.output.append((series.now_s, 1e3 * m.data[0], 1e3 * m.data[1]))

    def on_diagnostics(m: DiagnosticArray) -> None:
        for status in m.status:
            if is_controller_status(status.name, fqn):
                series.controller_values = {kv.key: kv.value for kv in status.values}
                series.state = series.controller_values.get("state", "-")

    node = Node(
        "leveling_demo",
        namespace=rig.namespace or None,
        context=context,
        start_parameter_services=False,
    )
    sub = node.create_subscription
    sub(Vector3Stamped, "rig/true_inclination", on_true, 100)
    sub(Vector3Stamped, "rig/inclination", on_measured, qos_profile_sensor_data)
    sub(JointState, "rig/joint_states", on_joints, 100)
    sub(Float64MultiArray, "rig/position_commands", on_command, 100)
    sub(Float64MultiArray, "leveling/output", on_output, 100)
    sub(DiagnosticArray, "/diagnostics", on_diagnostics, 100)
    sub(MarkerArray, "rig/scene", on_scene, 10)
    return node


def progress_line(series: Series, t0_s: float) -> str:
    """One line: time since enable, measured and true angles, unit positions, state."""
    m = series.measured[-1][1:] if series.measured else (math.nan, math.nan)
    t = series.true[-1][1:] if series.true else (math.nan, math.nan)
    u = series.units[-1][1:] if series.units else (math.nan, math.nan)
    return (
        f"t={series.now_s - t0_s:5.1f} s  measured ({m[0]:+.2f}, {m[1]:+.2f}) deg  "
        f"true ({t[0]:+.2f}, {t[1]:+.2f}) deg  units ({u[0]:+6.1f}, {u[1]:+6.1f}) mm  "
        f"{series.state}"
    )


def plot(series: Series, t0_s: float, settle_s: float, path: Path, title: str) -> None:
    """theta(t) and u(t) (unit positions and targets), time since enable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def cols(rows: list[tuple[float, float, float]]) -> tuple[np.ndarray, ...]:
        a = np.array(rows, dtype=float).reshape(-1, 3)
        return a[:, 0] - t0_s, a[:, 1], a[:, 2]

    fig, (ax_t, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(9, 6.5))
    tm, mx, my = cols(series.measured)
    tt, tx, ty = cols(series.true)
    ax_t.plot(tm, mx, color="tab:blue", alpha=0.35, lw=0.8, label="theta_x measured")
    ax_t.plot(tm, my, color="tab:orange", alpha=0.35, lw=0.8, label="theta_y measured")
    ax_t.plot(tt, tx, color="tab:blue", lw=1.6, label="theta_x true")
    ax_t.plot(tt, ty, color="tab:orange", lw=1.6, label="theta_y true")
    for y in (-BAND_DEG, BAND_DEG):
        ax_t.axhline(y, color="grey", ls="--", lw=0.8)
    if math.isfinite(settle_s):
        ax_t.axvline(settle_s, color="green", ls=":", label=f"settled {settle_s:.1f} s")
    ax_t.set_ylabel("theta (deg)")
    ax_t.legend(loc="upper right", fontsize=8)
    ax_t.set_title(title)
    tu, ux, uy = cols(series.units)
    ax_u.plot(tu, ux, color="tab:green", lw=1.6, label="u_x position")
    ax_u.plot(tu, uy, color="tab:red", lw=1.6, label="u_y position")
    if series.commands:
        tc, cx, cy = cols(series.commands)
        ax_u.step(tc, cx, where="post", color="tab:green", ls=":", lw=1, label="u_x target")
        ax_u.step(tc, cy, where="post", color="tab:red", ls=":", lw=1, label="u_y target")
    ax_u.set_ylabel("unit position (mm)")
    ax_u.set_xlabel("time since enable (s)")
    ax_u.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


class _Stop:
    """SIGINT / SIGTERM set a flag the loops check: no exception lands mid-write."""

    def __init__(self) -> None:
        self.requested = False
        signal.signal(signal.SIGINT, self._set)
        signal.signal(signal.SIGTERM, self._set)

    def _set(self, _signum: int, _frame: object) -> None:
        self.requested = True


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="leveling-demo", description=__doc__.split("\n\n")[0])
    p.add_argument("--rigs", type=int, choices=range(1, 5), default=1, help="rigs side by side")
    p.add_argument("--duration", type=float, default=20.0, help="simulated s after enable")
    p.add_argument("--rtf", type=float, default=2.0, help="simulated s per wall s")
    p.add_argument("--network", choices=("t2fnn", "t1fnn"), default="t2fnn")
    p.add_argument("--engine", choices=ENGINES, default="native", help="rig physics")
    p.add_argument("--model-path", default="", help="model file (default: shipped/paper)")
    p.add_argument(
        "--tilt",
        type=float,
        nargs=2,
        action="append",
        metavar=("TX", "TY"),
        help="start tilt of the next rig, deg (repeat per rig; default: the paper's starts)",
    )
    p.add_argument(
        "--launch-arg",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="another argument of leveling.launch.xml for every rig, e.g. payload_mass_kg:=60.0",
    )
    p.add_argument("--output-dir", type=Path, default=Path("out/demo"), help="PNG and logs")
    p.add_argument("--bag-dir", type=Path, default=Path("bags"), help="where the bags go")
    p.add_argument("--no-bag", action="store_true", help="do not record bags")
    p.add_argument(
        "--view",
        action="store_true",
        help=f"serve each rig live to Foxglove (leveling-view on ws://127.0.0.1:{VIEW_PORT}, +1 per rig)",
    )
    return p


def launch_arguments(
    args: argparse.Namespace, namespace: str, tilt: tuple[float, float]
) -> dict[str, str]:
    """The arguments of leveling.launch.xml for one rig of the demo.

    Raises:
        ValueError: a ``--launch-arg`` that is not NAME:=VALUE or that the demo sets itself.
    """
    own = {
        "namespace": namespace,
        "network": args.network,
        "engine": args.engine,
        "model_path": args.model_path,
        "enabled": "false",  # the supervisor enables once everything is connected
        "tilt_x_deg": repr(tilt[0]),
        "tilt_y_deg": repr(tilt[1]),
        "real_time_factor": repr(args.rtf),
        "use_sim_time": "true",
        "clock": "clock" if namespace else "/clock",  # one simulated clock per rig
        "record": "false",  # the supervisor records in-process (below)
        "view": "true" if args.view else "false",
        "view_port": str(VIEW_PORT + (ord(namespace[-1]) - ord("A") if namespace else 0)),
    }
    extra = {}
    for item in args.launch_arg:
        name, sep, value = item.partition(":=")
        if not sep or name in own:
            why = "expected NAME:=VALUE" if not sep else "set by the demo (see its options)"
            raise ValueError(f"--launch-arg {item!r}: {why}")
        extra[name] = value
    return {**extra, **own}


def make_rigs(args: argparse.Namespace, logs: Path) -> list[Rig]:
    """One node set per rig from the launch file, namespaced when there are several.

    Raises:
        ValueError: a bad ``--launch-arg`` or launch file (LaunchFileError).
        LookupError: the launch file or an executable is not installed.
    """
    tilts = [tuple(t) for t in args.tilt or []]
    tilts += [t for t in PAPER_START_ANGLES_DEG if t not in tilts][: max(args.rigs - len(tilts), 0)]
    path = launch_file.find_package_share("leveling_bringup") / LAUNCH_FILE
    rigs = []
    for i, tilt in enumerate(tilts[: args.rigs]):
        namespace = f"/cell{chr(ord('A') + i)}" if args.rigs > 1 else ""
        plan = launch_file.load(path, launch_arguments(args, namespace, tilt))
        log_prefix = f"{namespace.strip('/')}_" if namespace else ""
        children = [
            Child(
                ROLES.get(p.name, p.name),
                [str(launch_file.find_executable(p.package, p.executable)), *p.arguments],
                logs / f"{log_prefix}{p.name}.log",
            )
            for p in plan.processes
        ]
        rigs.append(Rig(namespace, tilt, plan, children))
    return rigs


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    logs = args.output_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    try:
        rigs = make_rigs(args, logs)
    except (ValueError, LookupError) as error:  # LaunchFileError is a ValueError
        print(f"demo: {error}", file=sys.stderr)
        return 2
    domain = random.choice(ISOLATED_DOMAIN_IDS)  # discovery stays on this host
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    stop = _Stop()
    names = ", ".join(c.name for c in rigs[0].children)
    where = ", ".join(r.namespace for r in rigs if r.namespace)
    print(
        f"demo: domain {domain}, logs in {logs}; starting {names}"
        + (f" in {where}" if where else "")
    )
    try:  # inside: a child that cannot start still gets the ones started before it stopped
        for rig in rigs:
            for child in rig.children:
                try:
                    child.start(env)
                except OSError as error:
                    who = f"{rig.prefix()}{child.name}"
                    print(f"demo: cannot start {who}: {error}", file=sys.stderr)
                    return 1
            if args.view:
                port = launch_arguments(args, rig.namespace, rig.tilt_deg)["view_port"]
                print(
                    f"demo: {rig.prefix()}live in Foxglove: open ws://127.0.0.1:{port} (layout: "
                    "leveling_bringup/config/foxglove_layout.json)"
                )
        return _supervise(args, rigs, stop, stamp)
    finally:
        for rig in rigs:  # each set in reverse launch order: the rig, the clock, stops last
            codes = {c.name: c.stop() for c in reversed(rig.children)}
            bad = {n: c for n, c in codes.items() if c not in (0, None)}
            print(
                f"demo: {rig.prefix()}stopped {', '.join(codes)}"
                + (f"; exit codes {bad}" if bad else " cleanly")
            )


def _supervise(args: argparse.Namespace, rigs: list[Rig], stop: _Stop, stamp: str) -> int:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import SetBool

    from leveling_bag.record import Recorder
    from leveling_bag.writer import BagWriter

    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=context)
    observers = [_observer(context, rig) for rig in rigs]
    for node in observers:
        executor.add_node(node)
    processes = [c for rig in rigs for c in rig.children]
    tty = sys.stdout.isatty() and len(rigs) == 1

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    def dead() -> Child | None:
        return next((c for c in processes if c.proc and c.proc.poll() is not None), None)

    def housekeeping() -> None:
        for rig in rigs:
            if rig.recorder is not None:
                rig.recorder.poll_topics()
                rig.writer.flush()

    try:  # the finally closes every bag opened, also when a later one fails to start
        for rig in rigs if not args.no_bag else []:
            rig.writer = BagWriter(_bag_path(args, rig, stamp), compression="zstd")
            rig.writer.open()
            rec_node = rclpy.create_node(
                "bag_recorder", namespace=rig.namespace or None, context=context
            )
            regex = rig.plan.variables["record_regex"]
            rig.recorder = Recorder(rec_node, rig.writer, regex=regex)
            executor.add_node(rec_node)
        # 1. Wait until every controller hears its sensor and its rig (its diagnostics say so)
        # and every recorder has the rig's streams (a later subscription misses the start).
        deadline = time.monotonic() + 30.0
        while not all(_connected(rig.series) and _recording(rig) for rig in rigs):
            if stop.requested or dead() or time.monotonic() > deadline:
                talk = cross_talk(observers[0], rigs) if len(rigs) > 1 and not dead() else []
                why = "".join(f"\ncross-talk: {line}" for line in talk)
                return _abort(stop, dead(), "the nodes did not connect within 30 s" + why)
            spin_for(0.1)
            housekeeping()
        # 2. Enable: t = 0 of each run.
        for rig, node in zip(rigs, observers, strict=True):
            client = node.create_client(SetBool, "leveling_controller/enable")
            if not client.wait_for_service(timeout_sec=SERVICE_TIMEOUT_S):
                return _abort(stop, dead(), f"no {client.srv_name} service")
            future = client.call_async(SetBool.Request(data=True))
            executor.spin_until_future_complete(future, timeout_sec=SERVICE_TIMEOUT_S)
            response = future.result() if future.done() else None
            if response is None:
                client.remove_pending_request(future)
                why = f"{client.srv_name} did not answer within {SERVICE_TIMEOUT_S:g} s"
                return _abort(stop, dead(), why)
            rig.t0_s = rig.series.now_s
            print(
                f"demo: {rig.prefix()}controller enabled at sim time {rig.t0_s:.2f} s "
                f"({response.message})"
            )
        # 3. Run, with a progress line and the recorders' housekeeping.
        next_show = next_poll = time.monotonic()
        while min(rig.series.now_s - rig.t0_s for rig in rigs) < args.duration:
            if stop.requested or dead():
                return _abort(stop, dead(), "")
            spin_for(0.05)
            now = time.monotonic()
            if now >= next_poll:
                housekeeping()
                next_poll = now + 1.0
            if now >= next_show:
                for rig in rigs:
                    line = rig.prefix() + progress_line(rig.series, rig.t0_s)
                    print(
                        ("\r" + line + "  ") if tty else line, end="" if tty else "\n", flush=True
                    )
                next_show = now + (0.2 if tty else 2.0)
        if tty:
            print()
        talk = cross_talk(observers[0], rigs) if len(rigs) > 1 else []
        codes = [_report(args, rig, stamp) for rig in rigs]
        for line in talk:
            print(f"cross-talk: {line}")
        if len(rigs) > 1 and not talk:
            print(f"no cross-talk: every topic of each set's nodes and bag lies in its namespace "
                  f"(besides {', '.join(sorted(GLOBAL_TOPICS))})")  # fmt: skip
        return max(codes) if not talk else 1
    finally:
        for rig in rigs:
            if rig.recorder is not None:
                rig.recorder.destroy()
            if rig.writer is not None:  # also when its recorder failed to start
                rig.writer.close()
        executor.shutdown()
        context.try_shutdown()


def _bag_path(args: argparse.Namespace, rig: Rig, stamp: str) -> Path:
    return args.bag_dir / (f"demo_{stamp}_{rig.label}" if rig.label else f"demo_{stamp}")


def cross_talk(node: Any, rigs: list[Rig]) -> list[str]:
    """Every topic a set's node uses, or its bag holds, outside the set's namespace."""
    found = []
    for rig in rigs:
        inside = rig.namespace + "/"
        for p in rig.plan.processes:
            ns = p.namespace or "/"
            topics = {t for t, _ in node.get_publisher_names_and_types_by_node(p.name, ns)}
            topics |= {t for t, _ in node.get_subscriber_names_and_types_by_node(p.name, ns)}
            stray = sorted(t for t in topics - GLOBAL_TOPICS if not t.startswith(inside))
            if stray:
                found.append(f"{p.fqn} uses {', '.join(stray)}")
        if rig.writer is not None:
            stray = sorted(
                t for t in rig.writer.counts if t not in GLOBAL_TOPICS and not t.startswith(inside)
            )
            if stray:
                found.append(f"the bag of {rig.namespace} holds {', '.join(stray)}")
    return found


def _connected(series: Series) -> bool:
    """The controller hears its sensor and rig, and the observer hears the rig's clock.

    Without the last, t = 0 of the run would be taken as sim time 0 however long the rig
    had run before the controller connected (a slow start on a loaded machine).
    """
    v = series.controller_values
    heard = int(v.get("samples_received", 0)) > 0 and int(v.get("joint_states_received", 0)) > 0
    return heard and bool(series.true)


def _recording(rig: Rig) -> bool:
    """Whether the set's recorder (if any) has subscribed to the rig's own streams."""
    if rig.recorder is None:
        return True
    streams = (wire.TRUE_INCLINATION, wire.JOINT_STATES, wire.INCLINATION)
    wanted = {wire.resolve(name, rig.namespace or "/") for name in streams}
    return wanted <= set(rig.recorder.recorded_topics)


def _abort(stop: _Stop, dead: Child | None, why: str) -> int:
    print()
    if stop.requested:
        print("demo: interrupted")
        return 130
    if dead is not None and dead.proc is not None:  # dead(): a started child that exited
        print(f"demo: {dead.name} exited with code {dead.proc.returncode}; its log ends:")
        print(dead.tail())
        return 1
    print(f"demo: {why}")
    return 1


def _report(args: argparse.Namespace, rig: Rig, stamp: str) -> int:
    """Settling time, final angles, the plot and the bag of one rig; 0 if it settled in time."""
    series, t0_s, p = rig.series, rig.t0_s, rig.prefix()
    true = np.array(series.true, dtype=float).reshape(-1, 3)
    meas = np.array(series.measured, dtype=float).reshape(-1, 3)
    after = true[:, 0] >= t0_s
    settle = settling_time_s(true[after, 0] - t0_s, true[after, 1:], BAND_DEG)
    m_after = meas[:, 0] >= t0_s
    settle_m = settling_time_s(meas[m_after, 0] - t0_s, meas[m_after, 1:], BAND_DEG)
    units = series.units[-1][1:] if series.units else (math.nan, math.nan)
    print(
        f"{p}settling time (|theta| < {BAND_DEG} deg from then on): true {settle:.2f} s, "
        f"measured {settle_m:.2f} s (paper: about 12 s; floor: travel / speed limit)"
    )
    print(
        f"{p}final angles: true ({true[-1, 1]:+.3f}, {true[-1, 2]:+.3f}) deg, measured "
        f"({meas[-1, 1]:+.2f}, {meas[-1, 2]:+.2f}) deg; units ({units[0]:+.1f}, "
        f"{units[1]:+.1f}) mm; state {series.state}"
    )
    name = f"leveling_{stamp}_{rig.label}.png" if rig.label else f"leveling_{stamp}.png"
    png = args.output_dir / name
    tx, ty = rig.tilt_deg
    title = f"{rig.namespace} {args.network} inverse control from ({tx:g}, {ty:g}) deg".strip()
    plot(series, t0_s, settle, png, title)
    bag = _bag_path(args, rig, stamp)
    w = rig.writer
    print(f"{p}plot: {png}" + (f"  bag: {bag} ({sum(w.counts.values())} msgs)" if w else ""))
    if all(math.isfinite(v) for v in units):
        print(f"{p}{picture(args, rig.tilt_deg, units, png.with_name(png.stem + '_rig.png'))}")
    print(f"{p}{scene_snapshot(series, t0_s, settle, png.with_name(png.stem + '_scene.png'))}")
    return 0 if settle <= DEADLINE_S else 1


SCENE_KEEP_S = 1.0  # simulated s between the rig/scene messages the observer keeps


def scene_snapshot(series: Series, t0_s: float, settle_s: float, path: Path) -> str:
    """rig/scene at the start and once levelled (or at the end), drawn side by side from the
    MarkerArray messages themselves; one line saying where, or why not."""
    from leveling_bringup.scene_picture import write_snapshot

    if not series.scenes:
        return "scene: none (no rig/scene received; scene_rate_hz 0?)"
    start = series.scenes[0]
    levelled = [s for s in series.scenes if math.isfinite(settle_s) and s[0] >= t0_s + settle_s]
    end, caption = (levelled[0], "levelled") if levelled else (series.scenes[-1], "at the end")
    views = [
        (f"start, t = {start[0] - t0_s:.1f} s", start[1]),
        (f"{caption}, t = {end[0] - t0_s:.1f} s", end[1]),
    ]
    write_snapshot(path, views, "rig/scene, world frame (the hoist rope cut 0.5 m above the hook)")
    return f"scene: {path}"


PICTURE_TIMEOUT_S = 120.0


def picture(
    args: argparse.Namespace, tilt_deg: tuple[float, float], units_mm: Any, path: Path
) -> str:
    """The MuJoCo scene at the start tilt and at the run's final unit positions, rendered
    headless in a child process (`rig_picture`); one line saying where, or why not."""
    given = launch_arguments(args, "", tilt_deg)  # the payload the run's rig was given
    overrides = [f"initial_tilt_deg:=[{tilt_deg[0]!r},{tilt_deg[1]!r}]"]
    if "payload_mass_kg" in given:
        overrides.append(f"payload_mass_kg:={given['payload_mass_kg']}")
    if "cog_depth_m" in given:
        overrides.append(f"cog_offset_m:=[0.0,0.0,-{given['cog_depth_m']}]")
    cmd = [sys.executable, "-m", "leveling_bringup.rig_picture", "-o", str(path)]
    cmd += [a for o in overrides for a in ("-p", o)]
    cmd += ["--units-mm", *(repr(float(u)) for u in units_mm)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=PICTURE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return f"picture: none (the renderer took over {PICTURE_TIMEOUT_S:g} s)"
    if done.returncode == 0:
        return f"picture: {path}"
    why = (done.stderr.strip().splitlines() or [f"exit code {done.returncode}"])[-1]
    return f"picture: none ({why.removeprefix('rig_picture: ')})"


if __name__ == "__main__":
    sys.exit(main())
