"""Soak: the three nodes, the recorder and a plain rclpy node as processes at a high real-time
factor, past 200,000 callbacks in the nodes. No node's memory may grow after warm-up by
more than the plain node's growth plus 2 MB, and the bag must hold every message published.

Before the fix of leveling_common.node_main every node grew by about 0.2 MB per 1,000
callbacks (rclpy's spin_until_future_complete adds a done callback per iteration): over
this run 40 MB or more each. ``make soak`` is the long version of this test.
"""

from __future__ import annotations

import random
import time
from pathlib import Path

import pytest

from leveling_common.interface import ISOLATED_DOMAIN_IDS
from tests.soak.stack import NODES, Stack, callbacks, check_bag, cpu_percent, growth_mb

pytestmark = pytest.mark.slow

CALLBACKS = 200_000
MARGIN_MB = 2.0
WARMUP_S = 20.0
MAX_WALL_S = 600.0
REAL_TIME_FACTOR = 10.0  # about 3,900 callbacks per wall second; 2 cores hold it
# Best effort by contract (sensor-data QoS): what the middleware drops under load is lost
# for every subscriber alike, so its count is reported, not required to match.
BEST_EFFORT = {"/rig/inclination"}


def test_memory_stays_flat_and_the_bag_holds_every_message(tmp_path: Path) -> None:
    stack = Stack(tmp_path, random.choice(ISOLATED_DOMAIN_IDS), real_time_factor=REAL_TIME_FACTOR)
    try:
        stack.start_all()
        rig = stack.processes["rig"]
        # Run until the rig's clock says the callbacks are reached: about 3.9 per IMU step
        # (rig step, sensor sample, controller joint state; inclination and ticks).
        steps_needed = CALLBACKS / 3.9
        deadline = time.monotonic() + MAX_WALL_S
        while time.monotonic() < deadline:
            stack.sample()
            time.sleep(1.0)
            wall_s = time.monotonic() - stack.t0 - rig.started_s
            if rig.samples and wall_s > WARMUP_S and _sim_steps(stack) >= steps_needed:
                break
        codes = stack.stop_all()
    finally:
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
    print(f"{total} callbacks in the nodes, {rig_life['s']:.0f} s simulated")
    checks = check_bag(stack.bag, rig_life, sensor_life, ctrl_life)
    for c in checks:
        print(f"{c.topic}: {c.in_bag} in the bag of {c.published} published")
    assert codes == dict.fromkeys(codes, 0), codes
    assert total >= CALLBACKS
    bound = max(growth["reference"], 0.0) + MARGIN_MB
    grown = {n: round(g, 2) for n, g in growth.items() if n != "reference" and g > bound}
    assert not grown, f"grew more than {bound:.2f} MB: {grown}"
    lost = [c for c in checks if not c.complete and c.topic not in BEST_EFFORT]
    assert not lost, lost


def _sim_steps(stack: Stack) -> int:
    """Rig steps so far: the IMU messages the reference node has heard (its progress line)."""
    lines = [
        ln
        for ln in stack.processes["reference"].log.read_text().splitlines()
        if ln.startswith("progress: ")
    ]
    return int(lines[-1].split()[1]) if lines else 0
