"""The ament_python packaging stays consistent without building it (tests/leveling_bringup/test_colcon.py
builds it): a setup.py per package, entry points as in pyproject.toml, complete package.xml
dependencies, and config files and launch parameters that the nodes really declare.
"""

from __future__ import annotations

import configparser
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
import yaml

from leveling_bringup import ament
from leveling_bringup.launch_file import load
from tests.leveling_bringup.test_launch_file import SHIPPED, share
from tests.test_import_direction import NOT_ON_A_ROBOT, imported_modules

REPO = Path(__file__).resolve().parents[2]
# Third-party modules by the rosdep key that installs them.
ROSDEP_KEYS = {"numpy": "python3-numpy", "numba": "python3-numba", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "mpl_toolkits": "python3-matplotlib",
               "mcap_ros2": "mcap-ros2-support"}  # fmt: skip
# Imported modules that have no rosdep key: package.xml names them in a comment.
NO_ROSDEP_KEY = ("zstandard", "lz4", "mcap", "dask", "distributed", "mujoco", "foxglove")


def manifest(package: str) -> ET.Element:
    return ET.parse(REPO / package / "package.xml").getroot()


def test_the_ros_packages_are_the_folders_with_a_package_xml() -> None:
    found = {xml.parent.name for xml in REPO.glob("*/package.xml")}
    assert {"t2fnn_core", "cable_rig_sim", "angle_sensor_sim", "leveling_controller"} <= found
    assert set(ament.PACKAGES) == found
    # The venv's editable install covers the same packages.
    where = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert sorted(where["packages"]["find"]["where"]) == list(ament.PACKAGES)


@pytest.mark.parametrize("package", ament.PACKAGES)
def test_each_package_has_a_setup_py_a_marker_and_its_script_dir(package: str) -> None:
    folder = REPO / package
    # What colcon's build asks of setup.py, from the package folder, as package.xml says.
    asked = subprocess.run(
        [sys.executable, "setup.py", "--name", "--version"],
        cwd=folder,
        capture_output=True,
        text=True,
        check=True,
    )
    assert asked.stdout.split() == [package, manifest(package).findtext("version")]
    assert (folder / "resource" / package).is_file()
    cfg = configparser.ConfigParser()
    cfg.read(folder / "setup.cfg")
    assert cfg["develop"]["script_dir"] == f"$base/lib/{package}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{package}"
    root = manifest(package)
    assert root.findtext("name") == package
    assert root.findtext("buildtool_depend") == "ament_python"
    assert root.findtext("export/build_type") == "ament_python"


@pytest.mark.parametrize("package", ament.PACKAGES)
def test_console_scripts_of_colcon_and_of_the_venv_are_the_same(package: str) -> None:
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    venv = {k.replace("-", "_"): v for k, v in scripts.items() if v.split(".")[0] == package}
    cfg = configparser.ConfigParser()
    cfg.read(REPO / package / "setup.cfg")
    lines = cfg.get("options.entry_points", "console_scripts", fallback="").strip().splitlines()
    colcon = dict(tuple(part.strip() for part in line.split("=")) for line in lines)
    assert colcon == venv


@pytest.mark.parametrize("package", ament.PACKAGES)
def test_package_xml_declares_every_module_the_package_imports(package: str) -> None:
    modules = set()
    for path in (REPO / package / package).rglob("*.py"):
        modules |= {name.split(".")[0] for name in imported_modules(path)}
    modules -= set(sys.stdlib_module_names) | {package, ""}
    root = manifest(package)
    declared = {e.text for e in root.iter("exec_depend")}
    comments = (REPO / package / "package.xml").read_text()
    for module in sorted(modules):
        if module in NO_ROSDEP_KEY:
            assert module in comments.split("<!--", 1)[1], f"{package}: say {module} has no key"
        else:
            assert ROSDEP_KEYS.get(module, module) in declared, f"{package} imports {module}"


def test_the_controller_package_declares_nothing_a_robot_would_not_install() -> None:
    # rosdep installs what package.xml names: a simulator or a plotting stack here would
    # land on the robot (imports: tests/test_import_direction.py).
    forbidden = {ROSDEP_KEYS.get(m, m) for m in NOT_ON_A_ROBOT} | {"python3-matplotlib"}
    root = manifest("leveling_controller")
    declared = {e.text for tag in ("depend", "exec_depend", "build_depend") for e in root.iter(tag)}
    assert not declared & forbidden, sorted(declared & forbidden)
    assert declared <= {
        "leveling_common", "rclpy", "t2fnn_core", "python3-numpy", "std_msgs", "std_srvs",
        "sensor_msgs", "geometry_msgs", "diagnostic_msgs", "rcl_interfaces", "lifecycle_msgs",
    }, sorted(declared)  # fmt: skip


def _nodes(context: Any) -> dict[str, Any]:
    from angle_sensor_sim.node import AngleSensorSimNode
    from cable_rig_sim.node import CableRigSimNode
    from leveling_controller.node import LevelingControllerNode

    classes = {"cable_rig_sim": CableRigSimNode, "angle_sensor_sim": AngleSensorSimNode,
               "leveling_controller": LevelingControllerNode}  # fmt: skip
    return {name: cls(context=context) for name, cls in classes.items()}


def test_config_files_and_launch_parameters_name_only_declared_parameters_of_their_type(
    ros_context: Any,
) -> None:
    nodes = _nodes(ros_context)
    try:
        plan = load(SHIPPED, share=share)
        for process in plan.processes:
            node = nodes[process.name]
            args = list(process.arguments)
            config = Path(args[args.index("--params-file") + 1])
            params = yaml.safe_load(config.read_text())["/**"]["ros__parameters"]
            assert params, config
            for name, value in params.items():
                assert node.has_parameter(name), f"{config.name}: {name} is not declared"
                declared = node.get_parameter(name).value
                assert type(value) is type(declared), f"{config.name}: {name} {value!r}"
            names = [args[i + 1].split(":=")[0] for i, a in enumerate(args) if a == "-p"]
            for name in names:
                assert node.has_parameter(name), (
                    f"launch file sets undeclared {process.name}.{name}"
                )
    finally:
        for node in nodes.values():
            node.destroy_node()
