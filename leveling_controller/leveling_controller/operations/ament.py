"""Install the project's executables where ``ros2 run`` looks for them (no colcon here).

For each of the four packages: ``<prefix>/share/ament_index/resource_index/packages/<pkg>``
(the ament index marker), ``<prefix>/share/<pkg>/package.xml`` and, for every console script
of the project whose entry point lives in the package, ``<prefix>/lib/<pkg>/<exe>``: a
small Python script with this interpreter that calls the entry point, exactly what pip's
console script does. Executable names use underscores (``cable-rig-sim`` ->
``cable_rig_sim``), so ``ros2 run leveling_controller leveling_controller`` works with
AMENT_PREFIX_PATH containing the prefix.

    python -m leveling_controller.operations.ament [--prefix PREFIX]   # default: this venv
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
PACKAGES = (
    "t2fnn_core",
    "leveling_common",
    "cable_rig_sim",
    "angle_sensor_sim",
    "leveling_controller",
)
MARKER_DIR = Path("share/ament_index/resource_index/packages")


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
        f"# ros2 run {exe.package} {exe.name}: written by leveling_controller.operations.ament\n"
        "import sys\n"
        f"from {exe.module} import {exe.function}\n"
        f"sys.exit({exe.function}())\n"
    )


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
        prog="python -m leveling_controller.operations.ament", description=__doc__.split("\n")[0]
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
