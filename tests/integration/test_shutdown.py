"""Deterministic shutdown: the three-node stack as processes, stopped 20 times by SIGINT and
20 times by SIGTERM, exits 0 without a traceback every time.

With rclpy's own signal handlers a node now and then exited 1 ("publisher's context is
invalid", "failed to initialize wait set", "Unable to convert call argument"): 4 of 15
Ctrl-C runs, 5 of 18 SIGTERMs of the rig. The nodes now stop through
``leveling_common.node_main``. Stacks run four at a time to keep this to a few minutes.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from leveling_common.interface import ISOLATED_DOMAIN_IDS

pytestmark = pytest.mark.slow  # 120 processes

BIN = Path(sys.executable).parent
CYCLES = 20
FIRST_DOMAIN = random.randrange(len(ISOLATED_DOMAIN_IDS))
# A line each node logs once it is spinning or about to: the signal comes after all three.
READY = {
    "cable-rig-sim": "rig ready",
    "angle-sensor-sim": None,  # logs nothing at start-up: started first, ready by the others
    "leveling-controller": "t2fnn from",
}


def run_stack(cycle: int, signum: int, folder: Path) -> list[tuple[str, int, str]]:
    """Start rig, sensor and controller, let them run, signal all three; (exe, rc, stderr)."""
    env = {
        **os.environ,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        # Stacks run concurrently: consecutive cycles never share a domain.
        "ROS_DOMAIN_ID": str(
            ISOLATED_DOMAIN_IDS[(FIRST_DOMAIN + cycle) % len(ISOLATED_DOMAIN_IDS)]
        ),
    }
    started = []
    for exe in ("angle-sensor-sim", "cable-rig-sim", "leveling-controller"):
        log = folder / f"{signum}-{cycle}-{exe}.log"
        with log.open("w") as out:
            proc = subprocess.Popen(
                [str(BIN / exe)],
                env=env,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        started.append((exe, proc, log))
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            ready = all(
                READY[exe] is None or READY[exe] in log.read_text() for exe, _, log in started
            )
            if ready or any(p.poll() is not None for _, p, _ in started):
                break
            time.sleep(0.1)
        time.sleep(random.uniform(0.2, 1.5))  # messages flowing: signal at a random moment
        for _, proc, _ in started:
            proc.send_signal(signum)
        for _, proc, _ in started:
            proc.wait(timeout=60)
    finally:
        for _, proc, _ in started:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return [(exe, proc.returncode, log.read_text()) for exe, proc, log in started]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_the_stack_stops_cleanly_every_time(signum: int, tmp_path: Path) -> None:
    with ThreadPoolExecutor(max_workers=4) as pool:
        runs = list(pool.map(lambda c: run_stack(c, signum, tmp_path), range(CYCLES)))
    results = [r for run in runs for r in run]
    bad = [(exe, rc, out[-400:]) for exe, rc, out in results if rc != 0 or "Traceback" in out]
    clean = len(results) - len(bad)
    print(f"{signal.Signals(signum).name}: {clean} of {len(results)} node exits clean")
    assert not bad, bad
    assert len(results) == 3 * CYCLES
