"""`ros2 launch <pkg> <file>` finds every shipped launch and config file in the venv install.

colcon's installs (plain and --symlink-install) are checked the same way in test_colcon.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory

from leveling_bringup import ament
from tests.leveling_bringup.launch_lookup import ros2launch_lookup, shipped_files

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("prefix")
    ament.install(path)
    return path


def test_the_simulation_and_controller_packages_ship_launch_and_config_files() -> None:
    assert Path("launch/leveling.launch.xml") in shipped_files(REPO / "leveling_bringup")
    assert Path("config/leveling_controller.yaml") in shipped_files(REPO / "leveling_controller")


@pytest.mark.parametrize("package", ament.PACKAGES)
def test_ros2launch_finds_each_shipped_file_once(
    package: str, prefix: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    share = Path(get_package_share_directory(package))
    assert share == prefix / "share" / package
    for relative in shipped_files(REPO / package):
        found = ros2launch_lookup(share, relative.name)
        assert found == [share / relative], (package, relative, found)
        assert found[0].read_bytes() == (REPO / package / relative).read_bytes()


def test_an_older_install_that_linked_folders_is_repaired(prefix: Path) -> None:
    share = prefix / "share" / "leveling_bringup"
    launch = share / "launch"
    for path in sorted(launch.rglob("*"), reverse=True):
        path.unlink() if not path.is_dir() or path.is_symlink() else path.rmdir()
    launch.rmdir()
    launch.symlink_to(REPO / "leveling_bringup" / "launch", target_is_directory=True)
    assert ros2launch_lookup(share, "leveling.launch.xml") == []  # what users hit
    ament.install(prefix)
    assert ros2launch_lookup(share, "leveling.launch.xml") == [launch / "leveling.launch.xml"]
