"""Install the project's executables where ``ros2 run`` looks for them (no colcon here).

For each ROS package of the source tree (every top-level folder with a ``package.xml``
beside the Python package of the same name): ``<prefix>/share/ament_index/resource_index/
packages/<pkg>`` (the ament index marker), ``<prefix>/share/<pkg>/package.xml``, its
``launch/`` and ``config/`` folders with a symlink to the source per file (edits take effect
at once, as with ``colcon build --symlink-install``; folders stay real, so ros2launch's
``os.walk`` finds the files) and, for every console script
of the project whose entry point lives in the package, ``<prefix>/lib/<pkg>/<exe>``: a
small Python script with this interpreter that calls the entry point, exactly what pip's
console script does. Executable names use underscores (``cable-rig-sim`` ->
``cable_rig_sim``), so ``ros2 run leveling_controller leveling_controller`` works with
AMENT_PREFIX_PATH containing the prefix, and ``$(find-pkg-share pkg)`` finds the launch
and parameter files. colcon builds the same layout from each package's setup.py.

    python -m leveling_bringup.ament [--prefix PREFIX]   # default: this venv
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

DISTRIBUTION = "t2fnn-leveling"
SOURCE_ROOT = Path(__file__).resolve().parents[2]  # the folder holding the package folders
MARKER_DIR = Path("share/ament_index/resource_index/packages")
SHARED_DIRS = ("launch", "config")


def ros_packages(root: Path = SOURCE_ROOT) -> list[str]:
    """The ROS packages under root: folders with a package.xml and a Python package inside."""
    return sorted(
        xml.parent.name
        for xml in root.glob("*/package.xml")
        if (xml.parent / xml.parent.name).is_dir()
    )


PACKAGES = tuple(ros_packages())


class AmentInstallError(RuntimeError):
    """The project is not installed, or a package lacks its package.xml."""


@dataclass(frozen=True)
class Executable:
    """One ``ros2 run <package> <name>`` target and the entry point it calls."""

    package: str
    name: str
    module: str
    function: str


def executables() -> list[Executable]:
    """Every console script of the installed project, by the package that holds it.

    Raises:
        AmentInstallError: the project's distribution is not installed.
    """
    try:
        dist = distribution(DISTRIBUTION)
    except PackageNotFoundError:
        raise AmentInstallError(
            f"{DISTRIBUTION} is not installed in {sys.prefix}: run `make venv` first"
        ) from None
    found = []
    for ep in dist.entry_points:
        if ep.group != "console_scripts":
            continue
        module, _, function = ep.value.partition(":")
        package = module.split(".")[0]
        if package in PACKAGES:
            found.append(Executable(package, ep.name.replace("-", "_"), module, function.strip()))
    return sorted(found, key=lambda e: (e.package, e.name))


def package_xml(package: str) -> Path:
    """The package.xml of the ROS package folder that holds the Python package."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise AmentInstallError(f"package {package} is not importable")
    path = Path(next(iter(spec.submodule_search_locations))).parent / "package.xml"
    if not path.is_file():
        raise AmentInstallError(f"{path}: missing (every package ships its package.xml)")
    return path


def wrapper_text(exe: Executable, python: str = sys.executable) -> str:
    """The script installed as ``lib/<package>/<name>``."""
    return (
        f"#!{python}\n"
        f"# ros2 run {exe.package} {exe.name}: written by leveling_bringup.ament\n"
        "import sys\n"
        f"from {exe.module} import {exe.function}\n"
        f"sys.exit({exe.function}())\n"
    )


def share_files(source: Path, target: Path) -> list[Path]:
    """Mirror the folder ``source`` at ``target``: real folders, a link per file.

    ros2launch finds launch files by walking the share folder with ``os.walk``, which does
    not follow links to folders (ros2launch/api/api.py), so a linked folder hides them. A
    link per file keeps edits live, as ``colcon build --symlink-install`` does; a file added
    to the sources needs ``make venv`` (or this module) again. Links whose source is gone
    are removed.
    """
    if target.is_symlink() or target.is_file():
        target.unlink()  # an older install linked the folder itself
    if not source.is_dir():
        return []
    written = []
    for path in sorted(source.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            link = target / path.relative_to(source)
            link.parent.mkdir(parents=True, exist_ok=True)
            if link.is_symlink() or link.exists():
                link.unlink()
            link.symlink_to(path)
            written.append(link)
    for link in sorted(target.rglob("*")):
        if link.is_symlink() and not link.exists():
            link.unlink()
    return written


def install(prefix: Path) -> list[Path]:
    """Write markers, package.xml files and executables under prefix; returns the files."""
    written = []
    for package in PACKAGES:
        marker = prefix / MARKER_DIR / package
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text("")
        share = prefix / "share" / package / "package.xml"
        share.parent.mkdir(parents=True, exist_ok=True)
        share.write_bytes(package_xml(package).read_bytes())
        written += [marker, share]
        for folder in SHARED_DIRS:
            written += share_files(package_xml(package).parent / folder, share.parent / folder)
    for exe in executables():
        path = prefix / "lib" / exe.package / exe.name
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(wrapper_text(exe))
        tmp.chmod(0o755)
        os.replace(tmp, path)
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m leveling_bringup.ament", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--prefix", type=Path, default=Path(sys.prefix), help="install prefix")
    args = parser.parse_args(argv)
    try:
        files = install(args.prefix)
    except (AmentInstallError, OSError) as error:
        print(f"ament install: {error}", file=sys.stderr)
        return 1
    n_exe = sum(1 for f in files if f.parent.parent.name == "lib")
    print(f"ament install: {len(PACKAGES)} packages, {n_exe} executables under {args.prefix}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
