"""The controller as a process: ros2-run layout (ament index), start-up errors, Ctrl-C."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from leveling_bringup import ament
from leveling_common.interface import ISOLATED_DOMAIN_IDS

pytestmark = pytest.mark.slow  # separate processes with discovery

BIN = Path(sys.executable).parent
ALL_EXECUTABLES = {
    "cable_rig_sim": {"cable_rig_sim", "cable_rig_sim_mjcf"},
    "angle_sensor_sim": {"angle_sensor_sim"},
    "leveling_controller": {"leveling_controller"},
    "leveling_bag": {"bag_record", "bag_play", "bag_info", "bag_recover"},
    "leveling_training": {"t2fnn_train"},
    "leveling_evaluation": {"leveling_experiment", "leveling_replay"},
    "leveling_bringup": {"leveling_demo", "leveling_view"},
}


def isolated_env() -> dict[str, str]:
    return {
        **os.environ,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": str(random.choice(ISOLATED_DOMAIN_IDS)),
    }


@pytest.fixture(scope="module")
def prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("install")
    assert ament.main(["--prefix", str(path)]) == 0
    return path


def test_ament_index_finds_every_package_and_its_executables(
    prefix: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ament_index_python.packages import (
        get_package_prefix,
        get_package_share_directory,
        get_packages_with_prefixes,
    )

    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join([str(prefix), sys.prefix]))
    assert set(ament.PACKAGES) <= set(get_packages_with_prefixes())
    for package in ament.PACKAGES:
        assert Path(get_package_prefix(package)) == prefix
        xml = Path(get_package_share_directory(package)) / "package.xml"
        assert f"<name>{package}</name>" in xml.read_text()
    for package, names in ALL_EXECUTABLES.items():
        lib = Path(get_package_prefix(package)) / "lib" / package
        present = {p.name for p in lib.iterdir() if os.access(p, os.X_OK)}
        assert present == names


def test_ros2_run_target_exits_on_a_bad_model_with_one_line(prefix: Path, tmp_path: Path) -> None:
    # What `ros2 run leveling_controller leveling_controller` executes.
    exe = prefix / "lib" / "leveling_controller" / "leveling_controller"
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    for path, why in ((tmp_path / "missing.json", "no such model file"), (bad, "not JSON")):
        run = subprocess.run(
            [str(exe), "--ros-args", "-p", f"model_path:={path}"],
            env=isolated_env(),
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert run.returncode == 2
        lines = run.stderr.strip().splitlines()
        assert len(lines) == 1 and why in lines[0] and str(path) in lines[0]
        assert "Traceback" not in run.stderr + run.stdout


def test_ctrl_c_stops_the_controller_cleanly() -> None:
    proc = subprocess.Popen(
        [str(BIN / "leveling-controller")],
        env=isolated_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert proc.stdout is not None
        for line in proc.stdout:  # wait until it runs: its first state report
            if "HOLD" in line:
                break
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0
    assert "Traceback" not in out
