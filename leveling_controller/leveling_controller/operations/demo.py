"""``python -m leveling_controller.operations.demo``: level the payload from (5.8, 2.7) deg, live.

A small supervisor (ros2 launch is not on PyPI): starts ``angle-sensor-sim``,
``leveling-controller`` (disabled, on sim time) and ``cable-rig-sim`` (on /clock at
``--rtf`` times real time) as separate processes on a domain id of their own with
localhost discovery; waits until the controller receives angles and joint states; enables
it (t = 0 of the run); shows a progress line; records the run to ``bags/`` with the bag
recorder; stops every process in order with SIGINT (also on Ctrl-C); prints the settling
time and final angles and draws theta(t) and u(t) to a PNG under ``--output-dir``.
Exit code 0 when the true tilt stays below 0.2 deg from at most 20 s on.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import IO, Any

import numpy as np

from leveling_controller.evaluation.lockstep import settling_time_s

BIN = Path(sys.executable).parent
BAND_DEG = 0.2
DEADLINE_S = 20.0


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
        """SIGINT, then SIGTERM, then SIGKILL; returns the exit code."""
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
        if self.log is not None:
            self.log.close()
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
    state: str = "-"
    controller_values: dict[str, str] = field(default_factory=dict)

    @property
    def now_s(self) -> float:
        return self.true[-1][0] if self.true else 0.0


def _observer(context: Any, series: Series) -> Any:
    """The supervisor's own node: records what the progress line and the plot need."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from leveling_controller.node import STATUS_NAME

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

    def on_output(m: Float64MultiArray) -> None:
        if len(m.data) == 6:
            series.output.append((series.now_s, 1e3 * m.data[0], 1e3 * m.data[1]))

    def on_diagnostics(m: DiagnosticArray) -> None:
        for status in m.status:
            if status.name == STATUS_NAME:
                series.controller_values = {kv.key: kv.value for kv in status.values}
                series.state = series.controller_values.get("state", "-")

    node = Node("leveling_demo", context=context, start_parameter_services=False)
    sub = node.create_subscription
    sub(Vector3Stamped, "/rig/true_inclination", on_true, 100)
    sub(Vector3Stamped, "/rig/inclination", on_measured, qos_profile_sensor_data)
    sub(JointState, "/rig/joint_states", on_joints, 100)
    sub(Float64MultiArray, "/rig/position_commands", on_command, 100)
    sub(Float64MultiArray, "/leveling/output", on_output, 100)
    sub(DiagnosticArray, "/diagnostics", on_diagnostics, 100)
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
    p = argparse.ArgumentParser(
        prog="python -m leveling_controller.operations.demo", description=__doc__
    )
    p.add_argument("--duration", type=float, default=20.0, help="simulated s after enable")
    p.add_argument("--rtf", type=float, default=2.0, help="simulated s per wall s")
    p.add_argument("--network", choices=("t2fnn", "t1fnn"), default="t2fnn")
    p.add_argument("--model-path", default="", help="model file (default: shipped/paper)")
    p.add_argument("--tilt", type=float, nargs=2, default=(5.8, 2.7), metavar=("TX", "TY"))
    p.add_argument("--output-dir", type=Path, default=Path("out/demo"), help="PNG and logs")
    p.add_argument("--bag-dir", type=Path, default=Path("bags"), help="where the bag goes")
    p.add_argument("--no-bag", action="store_true", help="do not record a bag")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    logs = args.output_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    domain = random.randint(120, 220)  # unique enough; discovery stays on this host anyway
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    tilt = f"[{args.tilt[0]}, {args.tilt[1]}]"
    ros = "--ros-args"
    children = [
        Child("sensor", [str(BIN / "angle-sensor-sim"), ros], logs / "angle_sensor_sim.log"),
        Child(
            "controller",
            [str(BIN / "leveling-controller"), ros, "-p", "use_sim_time:=true",
             "-p", "enabled:=false", "-p", f"network:={args.network}"]
            + (["-p", f"model_path:={args.model_path}"] if args.model_path else []),
            logs / "leveling_controller.log",
        ),
        Child(
            "rig",
            [str(BIN / "cable-rig-sim"), ros, "-p", f"initial_tilt_deg:={tilt}",
             "-p", "publish_clock:=true", "-p", f"real_time_factor:={args.rtf}"],
            logs / "cable_rig_sim.log",
        ),
    ]  # fmt: skip
    missing = [c.argv[0] for c in children if not Path(c.argv[0]).exists()]
    if missing:
        print(f"demo: missing entry scripts {missing}: run `make venv`", file=sys.stderr)
        return 2
    stop = _Stop()
    print(f"demo: domain {domain}, logs in {logs}; starting sensor, controller, rig")
    for child in children:
        child.start(env)
    try:
        return _supervise(args, children, stop, stamp)
    finally:
        codes = {c.name: c.stop() for c in reversed(children[:2])} | {"rig": children[2].stop()}
        bad = {n: c for n, c in codes.items() if c not in (0, None)}
        print(f"demo: stopped {', '.join(codes)}" + (f"; exit codes {bad}" if bad else " cleanly"))


def _supervise(args: argparse.Namespace, children: list[Child], stop: _Stop, stamp: str) -> int:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import SetBool

    from leveling_controller.bag.record import Recorder
    from leveling_controller.bag.writer import BagWriter

    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    series = Series()
    node = _observer(context, series)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    writer = recorder = None
    bag_path = args.bag_dir / f"demo_{stamp}"
    if not args.no_bag:
        writer = BagWriter(bag_path, compression="zstd")
        writer.open()
        rec_node = rclpy.create_node("bag_recorder", context=context)
        recorder = Recorder(rec_node, writer, regex="^/(rig|leveling)/|^/(diagnostics|clock)$")
        executor.add_node(rec_node)
    tty = sys.stdout.isatty()

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    def dead() -> Child | None:
        return next((c for c in children if c.proc and c.proc.poll() is not None), None)

    try:
        # 1. Wait until the controller hears the sensor and the rig (its diagnostics say so).
        deadline = time.monotonic() + 30.0
        while not _connected(series):
            if stop.requested or dead() or time.monotonic() > deadline:
                return _abort(stop, dead(), "the nodes did not connect within 30 s")
            spin_for(0.1)
            if recorder is not None:
                recorder.poll_topics()
        # 2. Enable: t = 0 of the run.
        client = node.create_client(SetBool, "/leveling_controller/enable")
        if not client.wait_for_service(timeout_sec=10.0):
            return _abort(stop, dead(), "no /leveling_controller/enable service")
        future = client.call_async(SetBool.Request(data=True))
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        t0_s = series.now_s
        print(f"demo: controller enabled at sim time {t0_s:.2f} s ({future.result().message})")
        # 3. Run, with a progress line and the recorder's housekeeping.
        next_show = next_poll = time.monotonic()
        while series.now_s - t0_s < args.duration:
            if stop.requested or dead():
                return _abort(stop, dead(), "")
            spin_for(0.05)
            now = time.monotonic()
            if recorder is not None and writer is not None and now >= next_poll:
                recorder.poll_topics()
                writer.flush()
                next_poll = now + 1.0
            if now >= next_show:
                line = progress_line(series, t0_s)
                print(("\r" + line + "  ") if tty else line, end="" if tty else "\n", flush=True)
                next_show = now + (0.2 if tty else 2.0)
        if tty:
            print()
        png = args.output_dir / f"leveling_{stamp}.png"
        title = f"{args.network} inverse control from ({args.tilt[0]:g}, {args.tilt[1]:g}) deg"
        return _report(series, t0_s, png, title, bag_path, writer)
    finally:
        if recorder is not None and writer is not None:
            recorder.destroy()
            writer.close()
        executor.shutdown()
        context.try_shutdown()


def _connected(series: Series) -> bool:
    v = series.controller_values
    return int(v.get("samples_received", 0)) > 0 and int(v.get("joint_states_received", 0)) > 0


def _abort(stop: _Stop, dead: Child | None, why: str) -> int:
    print()
    if stop.requested:
        print("demo: interrupted")
        return 130
    if dead is not None:
        print(f"demo: {dead.name} exited with code {dead.proc.returncode}; its log ends:")
        print(dead.tail())
        return 1
    print(f"demo: {why}")
    return 1


def _report(series: Series, t0_s: float, png: Path, title: str, bag: Path, writer: Any) -> int:
    true = np.array(series.true, dtype=float).reshape(-1, 3)
    meas = np.array(series.measured, dtype=float).reshape(-1, 3)
    after = true[:, 0] >= t0_s
    settle = settling_time_s(true[after, 0] - t0_s, true[after, 1:], BAND_DEG)
    m_after = meas[:, 0] >= t0_s
    settle_m = settling_time_s(meas[m_after, 0] - t0_s, meas[m_after, 1:], BAND_DEG)
    units = series.units[-1][1:] if series.units else (math.nan, math.nan)
    print(
        f"settling time (|theta| < {BAND_DEG} deg from then on): true {settle:.2f} s, "
        f"measured {settle_m:.2f} s (paper: about 12 s; floor: travel / speed limit)"
    )
    print(
        f"final angles: true ({true[-1, 1]:+.3f}, {true[-1, 2]:+.3f}) deg, measured "
        f"({meas[-1, 1]:+.2f}, {meas[-1, 2]:+.2f}) deg; units ({units[0]:+.1f}, "
        f"{units[1]:+.1f}) mm; state {series.state}"
    )
    plot(series, t0_s, settle, png, title)
    print(f"plot: {png}" + (f"  bag: {bag} ({sum(writer.counts.values())} msgs)" if writer else ""))
    return 0 if settle <= DEADLINE_S else 1


if __name__ == "__main__":
    sys.exit(main())
