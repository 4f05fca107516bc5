"""Bad start-up parameters: one line on stderr naming the reason, exit code 2, no traceback."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from leveling_common.interface import ISOLATED_DOMAIN_IDS

pytestmark = pytest.mark.slow  # one process start per bad parameter

BIN = Path(sys.executable).parent


@pytest.mark.parametrize(
    ("script", "args", "reason"),
    [
        ("cable-rig-sim", ["-p", "leg_stiffness_n_per_m:=1e-6"], "leg_stiffness_n_per_m"),
        ("cable-rig-sim", ["-p", "unit_stroke_m:=0.6"], "unit_stroke_m"),
        ("cable-rig-sim", ["-p", "initial_tilt_deg:=[19.0, 19.0]"], "initial_tilt_deg"),
        ("angle-sensor-sim", ["-p", "bias_deg:=[1e307, 0.0]"], "bias_deg"),
        ("angle-sensor-sim", ["-p", "rate_hz:=0.0"], "rate_hz"),
    ],
)
def test_bad_start_up_parameter_exits_2_with_one_line(
    script: str, args: list[str], reason: str
) -> None:
    env = {
        **os.environ,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": str(random.choice(ISOLATED_DOMAIN_IDS)),
    }
    done = subprocess.run(
        [str(BIN / script), "--ros-args", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    node = script.replace("-", "_")
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{node}: ") and reason in lines[0], lines
