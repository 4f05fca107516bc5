"""Benchmark of the levelling controller: closed-loop settling, latency and CPU.

Run: ``.venv/bin/python -m tests.benchmarks.bench_controller``. Prints one figure a line.

1. Closed loop (lockstep runner, no ROS): settling time of the true tilt (|theta| < 0.2
   deg from then on) from the paper's four starts, both networks, against the physical
   floor (largest unit travel / speed limit); a sweep of untuned payloads; the step
   fraction and a move-then-settle alternative, which justify the design.
2. Between processes: the controller process's CPU share at its rate, and the latency
   from a /rig/inclination message to the command it causes (wall clock), p50 and p99;
   beside it, on the same traffic at the same time, the controller on rclpy's
   single-threaded executor and a node that does nothing but command (the floor).
"""

from __future__ import annotations

import itertools
import math
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from angle_sensor_sim.model import Inclinometer, InclinometerParams
from cable_rig_sim.physics import CableRig, RigParams
from leveling_common.interface import ISOLATED_DOMAIN_IDS
from leveling_controller.policy import (
    DEFAULT_MODEL_PATH,
    Decision,
    LevelingPolicy,
    PolicyConfig,
    State,
    load_inverse_model,
)
from leveling_evaluation.lockstep import (
    EpisodeConfig,
    EpisodeResult,
    run_episode,
    run_loop,
)
from t2fnn_core import paper_model
from tests.benchmarks.processes import cpu_s, on_single_threaded_executor
from tests.ros_harness import host_context

STARTS_DEG = [(5.8, 2.7), (-5.6, -2.6), (5.0, 5.0), (-5.0, -5.0)]
MASSES_KG = (20.0, 50.0, 80.0)
DEPTHS_M = (0.1, 0.3, 0.5)
NOISE_DEG = 0.05
DURATION_S = 25.0


def _episode(model, start, mass=50.0, depth=0.2, noise=0.03, policy=None, seed=0):
    cfg = EpisodeConfig(
        rig=RigParams(payload_mass_kg=mass, cog_offset_m=(0, 0, -depth), initial_tilt_deg=start),
        sensor=InclinometerParams(noise_std_deg=noise),
        policy=policy or PolicyConfig(),
        duration_s=DURATION_S,
        seed=seed,
    )
    return run_episode(model, cfg)


def _summary(results: list[EpisodeResult]) -> str:
    s = np.array([r.settling_time_s() for r in results])
    excess = s - np.array([r.travel_floor_s for r in results])
    worst_final = max(float(np.max(np.abs(r.final_true_deg))) for r in results)
    return (
        f"median {np.median(s):5.2f} s, max {np.max(s):5.2f} s, over 20 s: {np.sum(s > 20)}"
        f"/{len(s)}, above floor median {np.median(excess):4.2f} s max {np.max(excess):4.2f} s,"
        f" worst final |theta| {worst_final:.3f} deg"
    )


class MoveThenSettle:
    """Alternative policy for comparison: move by the full change, wait, average, repeat."""

    def __init__(self, model, settle_s: float = 1.5, average_s: float = 1.0) -> None:
        self.model, self.settle_s, self.average_s = model, settle_s, average_s
        self._samples: list[tuple[float, np.ndarray]] = []
        self._quiet_from = 0.0
        self._last_pos: np.ndarray | None = None
        self._level = False

    def add_sample(self, t_s: float, theta_deg: object) -> bool:
        self._samples.append((t_s, np.asarray(theta_deg, float)))
        return True

    def step(self, t_s: float, unit_pos_m: object) -> Decision:
        pos = np.asarray(unit_pos_m, float)
        if self._last_pos is None or np.max(np.abs(pos - self._last_pos)) > 1e-6:
            self._quiet_from = t_s  # still moving
        self._last_pos = pos
        window = [
            th for t, th in self._samples if t > t_s - self.average_s and t > self._quiet_from
        ]
        if t_s - self._quiet_from < self.settle_s + self.average_s or not window:
            return Decision(None, State.LEVELING, "settling")
        theta = np.mean(window, axis=0)
        if np.max(np.abs(theta)) < 0.05 or self._level:
            self._level = np.max(np.abs(theta)) < 0.2
            return Decision(None, State.LEVEL, "level")
        u_mm = self.model.predict(theta) - self.model.predict(np.zeros(2))
        self._quiet_from = t_s
        return Decision(np.clip(pos + u_mm * 1e-3, -0.15, 0.15), State.LEVELING, "move")


class CrossedGain:
    """An ideal linear inverse model: u = -K theta on the crossed axes, no bias."""

    def __init__(self, k_mm_per_deg: float) -> None:
        self.k = k_mm_per_deg

    def predict_interval(self, theta_deg: object) -> tuple[np.ndarray, np.ndarray]:
        u = -self.k * np.asarray(theta_deg, float)[::-1]
        return u, u

    def predict(self, theta_deg: object) -> np.ndarray:
        return self.predict_interval(theta_deg)[0]


def closed_loop() -> None:
    models = {"t2fnn": paper_model(), "t1fnn": paper_model().to_t1()}
    if DEFAULT_MODEL_PATH.exists():
        for network in ("t2fnn", "t1fnn"):
            models[f"trained {network}"] = load_inverse_model(DEFAULT_MODEL_PATH, network)
    print("closed loop, default payload (50 kg, CoG 0.2 m deep, noise 0.03 deg); t2fnn and")
    print(f"t1fnn are the paper preset, 'trained' is {DEFAULT_MODEL_PATH.name}:")
    for name, model in models.items():
        rows = [_episode(model, s) for s in STARTS_DEG]
        for start, r in zip(STARTS_DEG, rows, strict=True):
            print(
                f"  {name} from {start}: settles {r.settling_time_s():5.2f} s (measured "
                f"{r.settling_time_s(measured=True):5.2f} s), floor {r.travel_floor_s:4.2f} s, "
                f"final ({r.final_true_deg[0]:+.3f}, {r.final_true_deg[1]:+.3f}) deg"
            )
        print(f"  {name} four starts: {_summary(rows)}")
    print(
        f"payload sweep (untuned: mass {MASSES_KG} kg x CoG depth {DEPTHS_M} m x 4 starts, "
        f"noise {NOISE_DEG} deg):"
    )
    for name, model in models.items():
        rows = [
            _episode(model, s, m, d, NOISE_DEG, seed=i)
            for i, ((m, d), s) in enumerate(
                itertools.product(itertools.product(MASSES_KG, DEPTHS_M), STARTS_DEG)
            )
        ]
        print(f"  {name}: {_summary(rows)}")
    # The plant's gain is 9.3 to 13.2 mm/deg over these depths; the paper preset's 6 to 8.
    for k in (10.0, 13.5):
        rows = [
            _episode(CrossedGain(k), s, m, d, NOISE_DEG, seed=i)
            for i, ((m, d), s) in enumerate(
                itertools.product(itertools.product(MASSES_KG, DEPTHS_M), STARTS_DEG)
            )
        ]
        print(f"  ideal linear model, crossed gain {k:g} mm/deg: {_summary(rows)}")
    print("design (t2fnn, four starts, 50 kg, depths 0.1 and 0.5 m, noise 0.05 deg):")
    cases = [(s, d) for s in STARTS_DEG for d in (0.1, 0.5)]
    for fraction in (1.0, 0.3, 0.2, 0.1, 0.05):
        policy = PolicyConfig(step_fraction=fraction)
        rows = [_episode(models["t2fnn"], s, 50.0, d, NOISE_DEG, policy) for s, d in cases]
        print(f"  step fraction {fraction:4.2f}: {_summary(rows)}")
    # Fault limit raised so that the raw start-up jolt (6.3 deg) does not trip first.
    raw = PolicyConfig(filter_window_s=0.05, warmup_s=0.05, fault_limit_deg=8.9)
    rows = [_episode(models["t2fnn"], s, 50.0, d, NOISE_DEG, raw) for s, d in cases]
    print(f"  step fraction 0.10 without the 0.5 s average: {_summary(rows)}")
    rows = []
    for s, d in cases:
        cfg = EpisodeConfig(
            rig=RigParams(cog_offset_m=(0, 0, -d), initial_tilt_deg=s),
            sensor=InclinometerParams(noise_std_deg=NOISE_DEG),
            duration_s=DURATION_S,
        )
        rows.append(
            run_loop(
                CableRig(cfg.rig),
                Inclinometer(cfg.sensor),
                MoveThenSettle(models["t2fnn"]),
                DURATION_S,
            )
        )
    print(f"  move-then-settle (full change, 1.5 s settle, 1 s average): {_summary(rows)}")


def policy_step_cost() -> None:
    policy = LevelingPolicy(paper_model())
    for k in range(20):
        policy.add_sample(0.05 * k, (3.0, 2.0))
    n, start = 2000, time.perf_counter()
    for k in range(n):
        t = 1.0 + 0.05 * k
        policy.add_sample(t, (3.0, 2.0))
        policy.step(t, (0.0, 0.0))
    print(
        f"policy add_sample + step (t2fnn, with type reduction): {1e6 * (time.perf_counter() - start) / n:.0f} us"
    )


# The controller as its executable starts it; with rclpy's single-threaded executor (the
# executor it had before the events executor), the same-run baseline; and the floor.
_EXECUTORS = {
    "controller (events executor)": [str(Path(sys.executable).parent / "leveling-controller")],
    "controller on the single-threaded executor (before)": on_single_threaded_executor(
        "leveling_controller", "leveling_controller.node"
    ),
    "a do-nothing node on the events executor (the floor)": [
        sys.executable,
        "-m",
        "tests.benchmarks.plain_node",
    ],
}


def between_processes(rate_hz: float = 50.0, rounds: int = 3, seconds: float = 10.0) -> None:
    """Latency sample -> command and CPU share of each of ``_EXECUTORS``, side by side.

    All three run at once on the same traffic (each commands a topic of its own), so that
    the machine's load, which changes from minute to minute here, weighs on each alike:
    the figures are medians over ``rounds`` windows of ``seconds``.
    """
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    domain = random.choice(ISOLATED_DOMAIN_IDS)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    procs = {}
    for i, (name, command) in enumerate(_EXECUTORS.items()):
        topic = f"/bench_commands_{i}"
        remap = ["-r", f"__node:=bench_controller_{i}", "-r", f"/rig/position_commands:={topic}"]
        remap += ["-r", f"rig/position_commands:={topic}", "-r", f"leveling/output:=/bench_out_{i}"]
        procs[name] = (
            topic,
            subprocess.Popen(
                [*command, "--ros-args", "-p", f"rate_hz:={rate_hz}", *remap],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            ),
        )
    context = host_context(domain)
    node = rclpy.create_node("bench", context=context)
    received: dict[str, list[float]] = {name: [] for name in procs}
    for name, (topic, _) in procs.items():
        node.create_subscription(
            Float64MultiArray,
            topic,
            lambda _m, got=received[name]: got.append(time.perf_counter()),
            100,
        )
    incl = node.create_publisher(Vector3Stamped, "/rig/inclination", qos_profile_sensor_data)
    joints = node.create_publisher(JointState, "/rig/joint_states", 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sent: list[float] = []

    def publish_sample() -> None:
        msg = Vector3Stamped()
        msg.vector.x, msg.vector.y = math.radians(3.0), math.radians(2.0)
        sent.append(time.perf_counter())
        incl.publish(msg)

    def publish_joints() -> None:
        joints.publish(JointState(name=["unit_x", "unit_y"], position=[0.0, 0.0]))

    # Samples every 50 ms plus up to 10 ms of jitter, so their phase against the
    # controller's timer drifts as a real sensor's would (no lucky phase lock).
    rng = random.Random(0)
    due = [time.perf_counter()]

    def maybe_sample() -> None:
        if time.perf_counter() >= due[0]:
            due[0] += 0.05 + rng.uniform(0.0, 0.01)
            publish_sample()

    node.create_timer(0.001, maybe_sample)
    node.create_timer(0.01, publish_joints)
    shares: dict[str, list[float]] = {name: [] for name in procs}
    lat_ms: dict[str, list[float]] = {name: [] for name in procs}
    try:
        deadline = time.monotonic() + 30.0
        while min(map(len, received.values())) < 20 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)  # discovery, filter warm-up
        if min(map(len, received.values())) < 20:
            print("between processes: a node never commanded (discovery failed)")
            return
        for _ in range(rounds):
            sent.clear()
            for got in received.values():
                got.clear()
            cpu0 = {name: cpu_s(proc.pid) for name, (_, proc) in procs.items()}
            wall0 = time.monotonic()
            while time.monotonic() - wall0 < seconds:
                executor.spin_once(timeout_sec=0.01)
            wall = time.monotonic() - wall0
            for name, (_, proc) in procs.items():
                shares[name].append((cpu_s(proc.pid) - cpu0[name]) / wall)
                lat_ms[name] += _latencies_ms(sent, received[name])
        floor = np.array(shares[list(procs)[-1]])
        print(
            f"rate_hz {rate_hz:g}, 20 Hz samples, 100 Hz joint states, {rounds} x {seconds:g} s"
            " side by side; latency /rig/inclination -> its command (the controllers decide"
            " on a sample as it arrives; the floor commands on its timer, so it waits up to"
            f" one period, {1e3 / rate_hz:g} ms; target: controller p99 below one period):"
        )
        for name in procs:
            cpu = 100 * np.array(shares[name])
            above = (
                f" ({np.median(cpu - 100 * floor):+.2f} % above the floor)"
                if name != list(procs)[-1]
                else ""
            )
            print(
                f"  {name}: CPU {np.median(cpu):.1f} % of one core{above}, latency p50 "
                f"{np.percentile(lat_ms[name], 50):.1f} ms, p99 "
                f"{np.percentile(lat_ms[name], 99):.1f} ms ({len(lat_ms[name])} samples)"
            )
    finally:
        for _, proc in procs.values():
            proc.send_signal(2)
        for _, proc in procs.values():
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


def _latencies_ms(sent: list[float], received: list[float]) -> list[float]:
    """For each sample, the time to the first command after it (before the next sample)."""
    lat = []
    for i, t in enumerate(sent[:-1]):
        after = [r for r in received if t <= r < sent[i + 1]]
        if after:
            lat.append(1e3 * (after[0] - t))
    return lat


def main() -> None:
    closed_loop()
    policy_step_cost()
    for rate_hz in (50.0, 200.0):
        between_processes(rate_hz=rate_hz)


if __name__ == "__main__":
    main()
