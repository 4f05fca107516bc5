"""Soak: the three nodes, the recorder and a plain rclpy node as processes at a high real-time
factor, past 200,000 callbacks in the nodes, with the payload changed every 15 s of wall
time (75 s simulated), so that the controller levels again and again. No node's memory may
grow after warm-up by more than the plain node's growth plus 2 MB, the bag must hold every
message published on a reliable topic, also across a 3 s stall of the recorder, every
payload change must be answered, and no log may show a traceback.

Before the fix of leveling_common.node_main every node grew by about 0.2 MB per 1,000
callbacks (rclpy's spin_until_future_complete adds a done callback per iteration): over
this run 40 MB or more each. ``make soak`` is the long version of this test.
"""

from __future__ import annotations

import random
import signal
import time
from pathlib import Path

import pytest

from leveling_common.interface import ISOLATED_DOMAIN_IDS
from tests.soak.operator import PAYLOADS, Operator, applied
from tests.soak.stack import (
    NODES,
    UNCLEAN,
    Process,
    Stack,
    callbacks,
    check_bag,
    cpu_percent,
    growth_mb,
)

pytestmark = pytest.mark.slow

CALLBACKS = 200_000
MARGIN_MB = 2.0
WARMUP_S = 60.0  # the recorder's heap settles within a minute (make soak)
MAX_WALL_S = 900.0
# 5x real time: about 1,950 callbacks per wall second with the machine not saturated.
REAL_TIME_FACTOR = 5.0
# Best effort by contract (sensor-data QoS): what the middleware drops under load is lost
# for every subscriber alike, so its count is reported, not required to match.
BEST_EFFORT = {"/rig/inclination"}
# The recorder is stopped (SIGSTOP) this long once, before warm-up ends, as a busy machine
# would starve it: the publishers' histories (STREAM_DEPTH, 10 s at 5x) must bridge it.
# With 1000 (2 s) each rig topic lost a second of messages.
STALL_S = 3.0
STALL_AT_S = 30.0  # wall, after the rig started
PAYLOAD_PERIOD_S = 15.0  # wall: levelled within about 2 s at 5x, then level for the rest


def test_memory_stays_flat_and_the_bag_holds_every_message(tmp_path: Path) -> None:
    domain_id = random.choice(ISOLATED_DOMAIN_IDS)
    stack = Stack(tmp_path, domain_id, real_time_factor=REAL_TIME_FACTOR)
    operator = None
    answers: list[str] = []
    try:
        stack.start_all()
        operator = Operator(domain_id, probe=False)
        rig = stack.processes["rig"]
        next_change_s, stalled = 0.0, False
        # Run until the callbacks are reached: 3.2 per IMU step measured at 5x (rig step,
        # sensor sample, controller joint state, inclination and ticks, some dropped).
        steps_needed = CALLBACKS / 3.0
        deadline = time.monotonic() + MAX_WALL_S
        while time.monotonic() < deadline:
            stack.sample()
            if not stalled and time.monotonic() - stack.t0 - rig.started_s > STALL_AT_S:
                stalled = True
                stall(stack.processes["recorder"], STALL_S)
            if time.monotonic() >= next_change_s:
                next_change_s = time.monotonic() + PAYLOAD_PERIOD_S
                answers.append(operator.set_payload(*PAYLOADS[len(answers) % len(PAYLOADS)]))
            time.sleep(1.0)
            wall_s = time.monotonic() - stack.t0 - rig.started_s
            if rig.samples and wall_s > WARMUP_S and _sim_steps(stack) >= steps_needed:
                break
        codes = stack.stop_all()
    finally:
        if operator is not None:
            operator.close()
        stack.kill_all()
    lives = {name: stack.processes[name].lives for name in (*NODES, "reference")}
    assert all(len(life) == 1 for life in lives.values()), lives
    rig_life, sensor_life, ctrl_life = (lives[n][0] for n in NODES)
    total = callbacks(rig_life, sensor_life, ctrl_life)
    growth = {
        name: growth_mb(p.samples, p.started_s + WARMUP_S) for name, p in stack.processes.items()
    }
    for name, p in stack.processes.items():
        print(
            f"{name}: RSS {p.samples[0].rss_mb:.1f} -> {p.samples[-1].rss_mb:.1f} MB, growth "
            f"after warm-up {growth[name]:+.2f} MB, CPU {cpu_percent(p.samples):.0f} %, "
            f"stop {p.stop_s[-1]:.2f} s"
        )
    print(
        f"{total} callbacks in the nodes, {rig_life['s']:.0f} s simulated, "
        f"{len(answers)} payload changes"
    )
    checks = check_bag(stack.bag, rig_life, sensor_life, ctrl_life)
    for c in checks:
        print(f"{c.topic}: {c.in_bag} in the bag of {c.published} published")
    assert codes == dict.fromkeys(codes, 0), codes
    assert all(applied(a) for a in answers), answers
    unclean = {
        n: [ln for ln in p.log.read_text().splitlines() if any(m in ln for m in UNCLEAN)]
        for n, p in stack.processes.items()
    }
    assert not any(unclean.values()), unclean
    # The controller levelled after each change: commands flowed, and all are in the bag.
    assert int(ctrl_life["commands"]) >= 50 * len(answers), ctrl_life
    assert total >= CALLBACKS
    bound = max(growth["reference"], 0.0) + MARGIN_MB
    grown = {n: round(g, 2) for n, g in growth.items() if n != "reference" and g > bound}
    assert not grown, f"grew more than {bound:.2f} MB: {grown}"
    lost = [c for c in checks if c.topic not in BEST_EFFORT and not c.complete]
    assert not lost, lost
    assert all(c.in_bag <= c.published for c in checks), checks  # nothing from elsewhere


def stall(process: Process, seconds: float) -> None:
    """Stop a process for ``seconds`` and let it go on (SIGSTOP, SIGCONT)."""
    assert process.popen is not None
    process.popen.send_signal(signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        process.popen.send_signal(signal.SIGCONT)


def _sim_steps(stack: Stack) -> int:
    """Rig steps so far: the IMU messages the reference node has heard (its progress line)."""
    lines = [
        ln
        for ln in stack.processes["reference"].log.read_text().splitlines()
        if ln.startswith("progress: ")
    ]
    return int(lines[-1].split()[1]) if lines else 0
