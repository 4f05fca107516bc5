"""The stack as processes on one isolated domain, sampled for memory and CPU, its bag checked.

Start order is what makes the bag check exact: the recorder first, then the plain-rclpy
reference, the sensor and the controller (all on simulated time, so silent until a clock
ticks), a wait until the recorder lists their topics, and the rig last. So the
recorder misses nothing of the sensor's and the controller's, and of the rig's only the
first steps before it heard them, which the stamps count (steps are dt apart, the last
is stamped with the simulated time the rig reports when it stops).
Every node logs what it published when it stops ("stopping: ..."); the bag must hold it.
"""

from __future__ import annotations

import os
import re
import signal
import statistics
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

BIN = Path(sys.executable).parent
IMU_RATE_HZ = 100.0
RECORD_REGEX = r"^/(rig|leveling)/|^/clock$|^/diagnostics$"
_STAMP = struct.Struct("<iI")  # header stamp (or Clock) right after the 4-byte CDR header
_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
NODES = ("rig", "sensor", "controller")
# What the sensor and the controller publish before the rig's clock starts them.
READY_TOPICS = ("/rig/inclination", "/rig/position_commands", "/leveling/output", "/diagnostics")
# What a clean run and stop never print: a traceback, or a callback that failed, or never
# ran, after its executor shut down (rclpy's "exception was never retrieved", "never awaited").
UNCLEAN = ("Traceback", "never retrieved", "never awaited")


@dataclass
class Sample:
    wall_s: float  # since the stack started
    rss_mb: float
    cpu_s: float  # user + system since the process started


@dataclass
class Process:
    name: str
    argv: list[str]
    log: Path
    popen: subprocess.Popen[bytes] | None = None
    started_s: float = 0.0
    samples: list[Sample] = field(default_factory=list)
    lives: list[dict[str, int | float]] = field(default_factory=list)  # "stopping:" counts
    stop_s: list[float] = field(default_factory=list)  # signal to exit, per stop
    codes: list[int] = field(default_factory=list)  # exit code, per stop
    alive_s: list[float] = field(default_factory=list)  # wall time of each finished life

    def read(self, t0: float) -> None:
        """One memory and CPU sample (skipped if the process is gone)."""
        if self.popen is None or self.popen.poll() is not None:
            return
        pid = self.popen.pid
        try:
            status = Path(f"/proc/{pid}/status").read_text()
            stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except FileNotFoundError:
            return
        rss_kb = int(re.search(r"VmRSS:\s+(\d+)", status)[1])  # type: ignore[index]
        cpu_s = (int(stat[11]) + int(stat[12])) * _TICK_S  # utime, stime
        self.samples.append(Sample(time.monotonic() - t0, rss_kb / 1024, cpu_s))


class Stack:
    """The recorder, the reference, the sensor, the controller and the rig, as processes."""

    def __init__(
        self, folder: Path, domain_id: int, real_time_factor: float, engine: str = "native"
    ) -> None:
        self.folder = folder
        self.bag = folder / "bag"
        self.env = {
            **os.environ,
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "ROS_DOMAIN_ID": str(domain_id),
        }
        sim = ["--ros-args", "-p", "use_sim_time:=true"]
        rig = ["-p", "publish_clock:=true", "-p", f"real_time_factor:={real_time_factor:.1f}"]
        rig += ["-p", f"engine:={engine}"]
        argv = {
            "recorder": [str(BIN / "bag-record"), "-o", str(self.bag), "--regex", RECORD_REGEX],
            "reference": [sys.executable, "-m", "tests.soak.reference"],
            "sensor": [str(BIN / "angle-sensor-sim"), *sim],
            "controller": [str(BIN / "leveling-controller"), *sim],
            "rig": [str(BIN / "cable-rig-sim"), "--ros-args", *rig],
        }
        self.processes = {
            name: Process(name, args, folder / f"{name}.log") for name, args in argv.items()
        }
        self.t0 = time.monotonic()

    def start(self, name: str) -> None:
        proc = self.processes[name]
        with proc.log.open("a") as out:
            proc.popen = subprocess.Popen(
                proc.argv,
                env=self.env,
                stdout=out,
                stderr=subprocess.STDOUT,
                cwd=Path(__file__).resolve().parents[2],  # tests.soak.reference importable
                start_new_session=True,
            )
        proc.started_s = time.monotonic() - self.t0

    def start_all(self, timeout_s: float = 60.0) -> None:
        for name in ("recorder", "reference", "sensor", "controller"):
            self.start(name)
        # The rig starts once the recorder has subscribed to every topic the others publish:
        # on a loaded 2-core machine that took longer than a fixed pause, and commands sent
        # before it are not in the bag (a soak in the full suite lost the first 5 of 2,887).
        deadline = time.monotonic() + timeout_s
        while not self.recording(READY_TOPICS):
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"the recorder did not subscribe to {READY_TOPICS} in {timeout_s} s"
                )
            time.sleep(0.2)
        time.sleep(1.0)  # its subscriptions match the publishers (milliseconds on one host)
        self.start("rig")

    def recording(self, topics: tuple[str, ...]) -> bool:
        """Whether the recorder's latest progress line lists every one of ``topics``."""
        lines = [
            ln for ln in self.processes["recorder"].log.read_text().splitlines() if " | " in ln
        ]
        return bool(lines) and all(f" {t}:" in lines[-1] for t in topics)

    def stop(self, name: str, timeout_s: float = 10.0) -> int:
        """SIGINT, wait; the exit code (counts of this life are read from the log)."""
        proc = self.processes[name]
        assert proc.popen is not None
        start = time.monotonic()
        proc.popen.send_signal(signal.SIGINT)
        try:
            code = proc.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.popen.kill()
            code = proc.popen.wait()
        proc.stop_s.append(time.monotonic() - start)
        proc.codes.append(code)
        proc.alive_s.append(time.monotonic() - self.t0 - proc.started_s)
        proc.lives = stopping_counts(proc.log.read_text())
        return code

    def stop_all(self) -> dict[str, int]:
        """The rig first (the clock stops, so do the others), the recorder last."""
        codes = {n: self.stop(n) for n in ("rig", "sensor", "controller", "reference")}
        time.sleep(1.5)  # the last messages reach the recorder
        codes["recorder"] = self.stop("recorder")
        return codes

    def sample(self) -> None:
        for proc in self.processes.values():
            proc.read(self.t0)

    def kill_all(self) -> None:
        for proc in self.processes.values():
            if proc.popen is not None and proc.popen.poll() is None:
                proc.popen.kill()
                proc.popen.wait()


def stopping_counts(log: str) -> list[dict[str, int | float]]:
    """Each "stopping: 12 steps published, 3.5 s simulated, ..." line as {key: number}."""
    lives = []
    for line in log.splitlines():
        if "stopping: " in line:
            text = line.split("stopping: ", 1)[1]
            pairs = re.findall(r"([\d.]+) ([a-z_]+)", text)
            lives.append({k: float(v) if "." in v else int(v) for v, k in pairs})
    return lives


def growth_mb(samples: list[Sample], warmup_s: float) -> float:
    """RSS of the last quarter after warm-up minus that of the first quarter (medians)."""
    after = [s.rss_mb for s in samples if s.wall_s >= warmup_s]
    if len(after) < 8:
        raise ValueError(f"too few samples after warm-up: {len(after)}")
    quarter = len(after) // 4
    return statistics.median(after[-quarter:]) - statistics.median(after[:quarter])


def cpu_percent(samples: list[Sample]) -> float:
    """Average share of one core between the first and the last sample."""
    first, last = samples[0], samples[-1]
    return 100.0 * (last.cpu_s - first.cpu_s) / max(last.wall_s - first.wall_s, 1e-9)


@dataclass(frozen=True)
class BagCheck:
    topic: str
    in_bag: int
    published: int  # while the recorder heard the topic

    @property
    def complete(self) -> bool:
        return self.in_bag == self.published


def check_bag(
    bag: Path,
    rig: dict[str, int | float],
    sensor: dict[str, int | float],
    controller: dict[str, int | float],
) -> list[BagCheck]:
    """Messages per topic in the bag against what the one life of each node published."""
    from leveling_bag import BagReader

    counts: dict[str, int] = {}
    first_s: dict[str, float] = {}
    with BagReader(bag) as reader:
        for m in reader.messages():
            counts[m.topic] = counts.get(m.topic, 0) + 1
            if m.topic not in first_s and len(m.data) >= 12:
                sec, nanosec = _STAMP.unpack_from(m.data, 4)
                first_s[m.topic] = sec + 1e-9 * nanosec
    steps = int(rig["steps"])
    first_step = round(float(rig["s"]) * IMU_RATE_HZ) - steps + 1  # of this life, k * dt
    checks = []
    for topic in ("/rig/imu", "/rig/true_inclination", "/rig/joint_states", "/clock"):
        missed = round(first_s.get(topic, 0.0) * IMU_RATE_HZ) - first_step  # before heard
        checks.append(BagCheck(topic, counts.get(topic, 0), steps - max(missed, 0)))
    checks.append(
        BagCheck("/rig/inclination", counts.get("/rig/inclination", 0), int(sensor["published"]))
    )
    checks.append(
        BagCheck(
            "/rig/position_commands",
            counts.get("/rig/position_commands", 0),
            int(controller["commands"]),
        )
    )
    checks.append(
        BagCheck("/leveling/output", counts.get("/leveling/output", 0), int(controller["outputs"]))
    )
    return checks


def callbacks(
    rig: dict[str, int | float], sensor: dict[str, int | float], controller: dict[str, int | float]
) -> int:
    """Callbacks run in the three nodes: rig steps, sensor IMU samples, and the controller's
    joint states and control steps (the diagnostics and parameter callbacks not counted).

    An active controller steps in every sample's callback and on its timer, so its ``ticks``
    count the sample callbacks and the timer's together; the samples it heard while not
    active (at start-up) are left out rather than counted twice.
    """
    return int(rig["steps"] + sensor["received"] + controller["joint_states"] + controller["ticks"])
