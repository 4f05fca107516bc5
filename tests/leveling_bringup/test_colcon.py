"""colcon builds the package folders as a workspace, plain and --symlink-install, and a node
starts from the install/ overlay.

The workspace is made in a tmp dir: src/ holds copies of the package folders (plain) or
symlinks to them (symlink mode, as a developer works). The overlay's environment is what
sourcing install/setup.sh gives (colcon writes it without any ROS installation); the node
runs from ``install/<pkg>/lib/<pkg>/<exe>`` with LOCALHOST discovery on a random domain,
publishes, and stops cleanly on SIGINT.
"""

from __future__ import annotations

import configparser
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from leveling_bringup import ament, launch_file
from leveling_common.interface import ISOLATED_DOMAIN_IDS
from tests.leveling_bringup.launch_lookup import ros2launch_lookup, shipped_files

pytestmark = pytest.mark.slow  # a colcon build per mode and a node process

REPO = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / "colcon"


def executables(package: str) -> list[str]:
    cfg = configparser.ConfigParser()
    cfg.read(REPO / package / "setup.cfg")
    lines = cfg.get("options.entry_points", "console_scripts", fallback="").strip().splitlines()
    return [line.split("=")[0].strip() for line in lines]


def overlay_env(ws: Path) -> dict[str, str]:
    """The environment after ``. install/setup.sh`` (from a clean one, so nothing leaks in)."""
    clean = {k: os.environ[k] for k in ("HOME", "PATH") if k in os.environ}
    out = subprocess.run(
        ["sh", "-c", ". install/setup.sh && env -0"],
        cwd=ws, env=clean, capture_output=True, check=True, timeout=60,
    ).stdout  # fmt: skip
    return dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)


@pytest.fixture(scope="module", params=["plain", "symlink"])
def workspace(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Any:
    mode = request.param
    ws = tmp_path_factory.mktemp(f"ws_{mode}")
    (ws / "src").mkdir()
    for package in ament.PACKAGES:
        if mode == "plain":
            shutil.copytree(
                REPO / package, ws / "src" / package, ignore=shutil.ignore_patterns("__pycache__")
            )
        else:
            (ws / "src" / package).symlink_to(REPO / package, target_is_directory=True)
    command = [str(COLCON), "build", "--event-handlers", "console_direct-"]
    command += ["--symlink-install"] if mode == "symlink" else []
    env = {**os.environ, "PATH": f"{COLCON.parent}{os.pathsep}{os.environ['PATH']}"}
    start = time.monotonic()
    result = subprocess.run(command, cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    elapsed = time.monotonic() - start
    assert result.returncode == 0, result.stdout + result.stderr
    print(f"\ncolcon build ({mode}): {len(ament.PACKAGES)} packages in {elapsed:.1f} s")
    return mode, ws


def test_the_overlay_holds_markers_manifests_launch_config_and_executables(workspace: Any) -> None:
    mode, ws = workspace
    for package in ament.PACKAGES:
        prefix = ws / "install" / package
        assert (prefix / launch_file.MARKERS / package).is_file()
        manifest = prefix / "share" / package / "package.xml"
        assert manifest.read_bytes() == (REPO / package / "package.xml").read_bytes()
        assert manifest.is_symlink() == (mode == "symlink")
        for folder in ("launch", "config"):
            for source in sorted((REPO / package / folder).glob("*")):
                installed = prefix / "share" / package / folder / source.name
                assert installed.read_bytes() == source.read_bytes(), installed
        for exe in executables(package):
            assert os.access(prefix / "lib" / package / exe, os.X_OK), f"{package}/{exe}"
    shipped = ("leveling_controller", "leveling_controller/models/t2fnn_trained.json")
    site = (
        ws / "install" / shipped[0] / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
    )
    if mode == "plain":  # the package and its models are copied into site-packages
        assert (site / "site-packages" / shipped[1]).read_bytes() == (
            REPO / shipped[0] / shipped[1]
        ).read_bytes()
        for package in ament.PACKAGES:  # and each says it is typed (PEP 561)
            lib = ws / "install" / package / "lib" / site.name / "site-packages"
            assert (lib / package / "py.typed").is_file(), package
    assert (ws / "install" / "leveling_bringup" / "share" / "leveling_bringup" / "launch"
            / "leveling.launch.xml").is_file()  # fmt: skip


def test_ros2launch_finds_each_shipped_file_once_in_the_overlay(workspace: Any) -> None:
    _, ws = workspace
    for package in ament.PACKAGES:
        share = ws / "install" / package / "share" / package
        for relative in shipped_files(REPO / package):
            found = ros2launch_lookup(share, relative.name)
            assert found == [share / relative], (package, relative, found)


def test_the_overlay_environment_finds_packages_launch_files_and_code(
    workspace: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    mode, ws = workspace
    env = overlay_env(ws)
    prefixes = env["AMENT_PREFIX_PATH"].split(os.pathsep)
    assert sorted(Path(p).name for p in prefixes) == sorted(ament.PACKAGES)
    # The project's interpreter reads the installed launch file with the installed configs.
    monkeypatch.setenv("AMENT_PREFIX_PATH", env["AMENT_PREFIX_PATH"])
    share = launch_file.find_package_share("leveling_bringup")
    assert share == ws / "install" / "leveling_bringup" / "share" / "leveling_bringup"
    plan = launch_file.load(share / "launch" / "leveling.launch.xml")
    configs = [a for p in plan.processes for a in p.arguments if a.endswith(".yaml")]
    assert len(configs) == 3 and all(c.startswith(str(ws / "install")) for c in configs)
    assert launch_file.find_executable("cable_rig_sim", "cable_rig_sim").is_relative_to(ws)
    # Python code comes from the overlay: copied (plain) or linked to the sources (symlink).
    where = subprocess.run(
        [sys.executable, "-c", "import cable_rig_sim; print(cable_rig_sim.__file__)"],
        env={**os.environ, **env}, capture_output=True, text=True, check=True, timeout=60,
    ).stdout.strip()  # fmt: skip
    if mode == "plain":
        assert where.startswith(str(ws / "install" / "cable_rig_sim")), where
    else:
        assert Path(where).resolve() == (REPO / "cable_rig_sim/cable_rig_sim/__init__.py"), where


def test_a_node_from_the_overlay_publishes_and_stops_cleanly(
    workspace: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import JointState

    _, ws = workspace
    domain = random.choice(ISOLATED_DOMAIN_IDS)
    isolation = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(domain)}
    for key, value in isolation.items():
        monkeypatch.setenv(key, value)
    exe = ws / "install" / "cable_rig_sim" / "lib" / "cable_rig_sim" / "cable_rig_sim"
    proc = subprocess.Popen(
        [str(exe), "--ros-args", "-p", "publish_clock:=true", "-p", "real_time_factor:=3.0"],
        env={**os.environ, **overlay_env(ws), **isolation},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    received: list[JointState] = []
    try:
        node = rclpy.create_node("overlay_listener", context=context)
        node.create_subscription(JointState, "/rig/joint_states", received.append, 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 30.0
        while len(received) < 20 and time.monotonic() < deadline and proc.poll() is None:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
    finally:
        context.try_shutdown()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
    assert len(received) >= 20, err
    assert list(received[-1].name) == ["unit_x", "unit_y"]
    assert proc.returncode == 0 and "Traceback" not in err, err
