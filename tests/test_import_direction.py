"""The folder tree is the architecture: these tests keep each layer's imports pointing down.

Every import statement is read from the source (module level and inside functions), so a
lazy import cannot hide a dependency.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PROJECT = (
    "t2fnn_core",
    "leveling_common",
    "cable_rig_sim",
    "angle_sensor_sim",
    "leveling_controller",
    "leveling_bag",
    "leveling_training",
    "leveling_evaluation",
    "leveling_bringup",
)
CONTROLLER = REPO / "leveling_controller" / "leveling_controller"
BAG = REPO / "leveling_bag" / "leveling_bag"
COMMON = REPO / "leveling_common" / "leveling_common"


def imported_modules(path: Path) -> set[str]:
    """Absolute names of every module imported in the file (relative imports resolved)."""
    # <ROS package folder>/<python package>/.../module.py
    package = ".".join(path.relative_to(REPO).parts[1:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def sources(folder: Path) -> list[Path]:
    return sorted(folder.rglob("*.py"))


def test_the_package_name_of_a_module_is_read_from_its_path() -> None:
    # Guards the resolution of relative imports that the checks below rely on.
    reader = BAG / "reader.py"
    assert "leveling_bag.errors" in imported_modules(reader)


# What a robot installs is the controller package alone: no simulator, no tool of the
# workstation, no plotting, no cluster, no launch system.
NOT_ON_A_ROBOT = (
    "cable_rig_sim",
    "angle_sensor_sim",
    "leveling_bag",
    "leveling_training",
    "leveling_evaluation",
    "leveling_bringup",
    "matplotlib",
    "dask",
    "distributed",
    "launch",
    "ros2launch",
)


@pytest.mark.parametrize("path", sources(CONTROLLER), ids=lambda p: p.name)
def test_the_controller_package_imports_nothing_a_robot_would_not_install(path: Path) -> None:
    bad = {name for name in imported_modules(path) if name.split(".")[0] in NOT_ON_A_ROBOT}
    assert not bad, f"{path.relative_to(REPO)} imports {sorted(bad)}"


def test_the_bag_library_imports_nothing_of_the_project_but_its_base_layer() -> None:
    # leveling_common (stop signals) sits below everything and depends on nothing else.
    allowed = ("leveling_bag", "leveling_common")
    for path in sources(BAG):
        bad = {
            name
            for name in imported_modules(path)
            if name.split(".")[0] in PROJECT and not name.startswith(allowed)
        }
        assert not bad, f"{path.relative_to(REPO)} imports {sorted(bad)}"


@pytest.mark.parametrize(
    "path",
    [
        *sources(REPO / "t2fnn_core" / "t2fnn_core"),
        REPO / "cable_rig_sim" / "cable_rig_sim" / "physics.py",
        REPO / "angle_sensor_sim" / "angle_sensor_sim" / "model.py",
        CONTROLLER / "policy.py",
        COMMON / "interface.py",
        COMMON / "validation.py",
        COMMON / "ownership.py",
    ],
    ids=lambda p: str(p.relative_to(REPO)),
)
def test_pure_modules_import_no_ros(path: Path) -> None:
    ros = {
        name for name in imported_modules(path) if name.split(".")[0] in ("rclpy", "rcl_interfaces")
    }
    assert not ros, f"{path.relative_to(REPO)} imports {sorted(ros)}"


def test_the_core_imports_no_other_package_of_the_project() -> None:
    for path in sources(REPO / "t2fnn_core" / "t2fnn_core"):
        bad = {n for n in imported_modules(path) if n.split(".")[0] in PROJECT[1:]}
        assert not bad, f"{path.relative_to(REPO)} imports {sorted(bad)}"


def test_the_shared_package_imports_nothing_else_of_the_project() -> None:
    # Below all three nodes: none of them may depend on another through it.
    for path in sources(COMMON):
        bad = {n for n in imported_modules(path) if n.split(".")[0] in PROJECT}
        bad = {n for n in bad if not n.startswith("leveling_common")}
        assert not bad, f"{path.relative_to(REPO)} imports {sorted(bad)}"


@pytest.mark.parametrize(
    ("node", "others"),
    [
        ("cable_rig_sim", ("angle_sensor_sim", "leveling_controller")),
        ("angle_sensor_sim", ("cable_rig_sim", "leveling_controller")),
        ("leveling_controller", ("cable_rig_sim", "angle_sensor_sim")),
    ],
)
def test_no_node_imports_another_node(node: str, others: tuple[str, ...]) -> None:
    # The controller must run on a real rig without the simulators (and the reverse).
    path = REPO / node / node / "node.py"
    bad = {n for n in imported_modules(path) if n.split(".")[0] in others}
    assert not bad, f"{path.relative_to(REPO)} imports {sorted(bad)}"


def test_the_bag_library_loads_rclpy_only_where_a_function_needs_it() -> None:
    # rclpy types are named under TYPE_CHECKING: reading or writing a bag needs no ROS.
    modules = sorted(p.stem for p in sources(BAG) if p.stem != "__init__")
    code = "import sys\n" + "".join(f"import leveling_bag.{m}\n" for m in modules)
    code += "print(sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
