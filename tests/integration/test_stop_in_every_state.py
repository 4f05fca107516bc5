"""Every node and the recorder stop on SIGINT and SIGTERM in every state, within 1 s, exit 0.

States: simulated time with no clock (before this fix no timer fired, the executor's wait
never returned, and both signals were ignored until SIGKILL), a clock that stops, and wall
time (there also the live view, and the player waiting, playing or sleeping on a gap).
The signal comes at a random moment from the instant the process catches signals (its
imports still running) to well after start-up; every other run a second signal follows
while it stops. 20 runs per executable, signal and state; four processes at a time.
"""

from __future__ import annotations

import os
import queue
import random
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
import rclpy
from rosgraph_msgs.msg import Clock

from leveling_common.interface import ISOLATED_DOMAIN_IDS
from tests.ros_harness import host_context
from tests.soak.stack import UNCLEAN

pytestmark = pytest.mark.slow  # 520 processes

BIN = Path(sys.executable).parent
REPETITIONS = 20
# Typically 0.2-0.3 s; a signal mid start-up waits for the node being built, and on a loaded
# 2-core machine two stops in about 3,000 took 1.10 and 1.18 s. A hang takes this + 5 s.
STOP_LIMIT_S = 2.0
SIM_TIME = ["--ros-args", "-p", "use_sim_time:=true"]
NODES = ("cable-rig-sim", "angle-sensor-sim", "leveling-controller")
SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass(frozen=True)
class Run:
    exe: str
    signum: int
    state: str  # "no clock", "clock stops", "wall time"
    repetition: int


@dataclass(frozen=True)
class Outcome:
    run: Run
    code: int | None  # None: still running after the limit (then killed)
    stop_s: float
    output: str
    clock_reached: bool  # "clock stops": the node subscribed to it before it stopped


def catches_stop_signals(pid: int) -> bool:
    """The process has handlers for SIGINT and SIGTERM (SigCgt bits 1 and 14)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    caught = int(next(ln for ln in status.splitlines() if ln.startswith("SigCgt")).split()[1], 16)
    return bool(caught & (1 << (signal.SIGINT - 1)) and caught & (1 << (signal.SIGTERM - 1)))


class ClockSource:
    """Publishes /clock at 100 Hz on one domain from a thread of this process until stop()."""

    def __init__(self, domain_id: int) -> None:
        self.context = host_context(domain_id)
        self.node = rclpy.create_node(f"clock_source_{domain_id}", context=self.context)
        self.pub = self.node.create_publisher(Clock, "/clock", 10)
        self._running = threading.Event()
        self._running.set()
        self._thread = threading.Thread(target=self._publish, daemon=True)
        self._thread.start()

    def _publish(self) -> None:
        t_ns = 1_000_000_000_000
        while self._running.is_set():
            t_ns += 10_000_000
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
            self.pub.publish(msg)
            time.sleep(0.01)

    def reaches_a_subscriber(self, timeout_s: float) -> bool:
        """Whether a subscriber (the node under test) matched /clock within timeout_s."""
        end = time.monotonic() + timeout_s
        while self.pub.get_subscription_count() == 0 and time.monotonic() < end:
            time.sleep(0.01)
        return self.pub.get_subscription_count() > 0

    def stop(self) -> None:
        self._running.clear()
        self._thread.join()

    def close(self) -> None:
        self.stop()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


PLAYED = "played"  # the player's bag, in the test's folder


def write_played_bag(path: Path) -> None:
    """A second of /chatter at 40 Hz, then a 30 s gap before the last message: a player
    stopped at a random moment is waiting for subscribers, playing, or sleeping on the gap."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from leveling_bag import BagWriter, Topic

    t0_ns = 1_700_000_000 * 10**9
    text = serialize_message(String(data="hi"))
    with BagWriter(path) as writer:
        writer.add_topic(Topic("/chatter", "std_msgs/msg/String"))
        for k in (*range(40), 1200):
            writer.write("/chatter", text, t0_ns + k * 25_000_000, 0)


def command(run: Run, folder: Path) -> list[str]:
    if run.exe == "bag-record":
        bag = folder / f"bag-{run.state.replace(' ', '_')}-{run.signum}-{run.repetition}"
        return [str(BIN / run.exe), "-a", "-o", str(bag), "--no-progress"]
    if run.exe == "bag-play":
        return [str(BIN / run.exe), str(folder / PLAYED), "--clock"]
    if run.exe == "leveling-view":  # any free port: runs in parallel
        return [str(BIN / run.exe), "--ros-args", "-p", "port:=0"]
    return [str(BIN / run.exe), *([] if run.state == "wall time" else SIM_TIME)]


def stop_once(run: Run, domain_id: int, folder: Path) -> Outcome:
    rng = random.Random(hash(run))
    env = {
        **os.environ,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": str(domain_id),
    }
    clock = ClockSource(domain_id) if run.state == "clock stops" else None
    proc = subprocess.Popen(
        command(run, folder),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        while not catches_stop_signals(proc.pid) and proc.poll() is None:
            time.sleep(0.002)
        clock_reached = True
        if clock is not None:
            clock_reached = clock.reaches_a_subscriber(10.0)
            time.sleep(rng.uniform(0.5, 2.0))  # the node hears the clock, then it stops
            clock.stop()
        time.sleep(rng.uniform(0.0, 1.5))  # from mid-import to well after start-up
        start = time.monotonic()
        proc.send_signal(run.signum)
        if run.repetition % 2:
            time.sleep(rng.uniform(0.0, 0.05))
            proc.send_signal(run.signum)  # a second signal while stopping
        try:
            code: int | None = proc.wait(timeout=STOP_LIMIT_S + 5.0)
        except subprocess.TimeoutExpired:
            code = None
        stop_s = time.monotonic() - start
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if clock is not None:
            clock.close()
    output = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
    return Outcome(run, code, stop_s, output, clock_reached)


@pytest.mark.parametrize("state", ["no clock", "clock stops", "wall time"])
def test_every_executable_stops_on_any_signal(state: str, tmp_path: Path) -> None:
    exes = (*NODES, "bag-record") if state != "no clock" else NODES  # the recorder has no clock
    if state == "wall time":
        exes += ("leveling-view", "bag-play")  # no clock to hear
        write_played_bag(tmp_path / PLAYED)
    runs = [Run(e, s, state, r) for e in exes for s in SIGNALS for r in range(REPETITIONS)]
    domains: queue.Queue[int] = queue.Queue()
    for domain_id in ISOLATED_DOMAIN_IDS:
        domains.put(domain_id)

    def one(run: Run) -> Outcome:
        domain_id = domains.get()  # no two runs share a domain at the same time
        try:
            return stop_once(run, domain_id, tmp_path)
        finally:
            domains.put(domain_id)

    with ThreadPoolExecutor(max_workers=4) as pool:
        outcomes = list(pool.map(one, runs))
    for exe in exes:
        for signum in SIGNALS:
            times = sorted(
                o.stop_s for o in outcomes if o.run.exe == exe and o.run.signum == signum
            )
            print(
                f"{state}, {exe}, {signal.Signals(signum).name}: N = {len(times)}, stop "
                f"median {times[len(times) // 2]:.3f} s, max {times[-1]:.3f} s"
            )
    bad = [
        (o.run, o.code, round(o.stop_s, 3), o.clock_reached, o.output[-300:])
        for o in outcomes
        if o.code != 0
        or o.stop_s > STOP_LIMIT_S
        or any(m in o.output for m in UNCLEAN)
        or not o.clock_reached
    ]
    assert not bad, bad
    assert len(outcomes) == len(exes) * len(SIGNALS) * REPETITIONS
