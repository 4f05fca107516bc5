"""The demo supervisor end to end: three processes, a levelled payload, a plot, clean stops."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # the demo supervisor and its processes


def demo(tmp_path: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "leveling_controller.operations.demo", "--output-dir", str(tmp_path),
         "--bag-dir", str(tmp_path / "bags"), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip


def test_demo_levels_records_plots_and_stops_every_process(tmp_path: Path) -> None:
    proc = demo(tmp_path, "--duration", "10", "--rtf", "2")
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, out
    assert "settling time" in out and "stopped controller, sensor, rig cleanly" in out
    report = next(line for line in out.splitlines() if line.startswith("settling time"))
    settle = float(report.split("true ")[1].split(" s")[0])
    assert settle < 10.0
    assert [p.suffix for p in tmp_path.glob("leveling_*")] == [".png"]
    assert (next(tmp_path.glob("leveling_*.png")).stat().st_size) > 10_000
    bags = list((tmp_path / "bags").glob("demo_*/metadata.yaml"))
    assert len(bags) == 1
    assert "Traceback" not in out
    # the bag opens in the independent reader with every topic of the run, /clock included
    from rosbags.highlevel import AnyReader

    with AnyReader([bags[0].parent]) as reader:
        counts: dict[str, int] = {}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    expected = {"/rig/imu", "/rig/inclination", "/rig/true_inclination", "/rig/joint_states",
                "/rig/position_commands", "/leveling/output", "/diagnostics", "/clock"}  # fmt: skip
    assert expected <= set(counts) and min(counts[t] for t in expected) > 0, counts


def test_ctrl_c_stops_the_demo_and_its_children_cleanly(tmp_path: Path) -> None:
    proc = demo(tmp_path, "--no-bag")
    assert proc.stdout is not None
    for line in proc.stdout:
        if "controller enabled" in line:
            break
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted" in out and "stopped controller, sensor, rig cleanly" in out
