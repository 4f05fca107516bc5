"""setup.py of an ament_python package of t2fnn-leveling (identical in every package folder).

Everything package-specific comes from the folder itself, so adding a package is copying
this file: the name, version, description, maintainer and licence from ``package.xml``; the
Python package of the same name with its subpackages and every non-Python file inside it
(models) as package data; ``package.xml``, the ament index marker ``resource/<name>`` and
``launch/`` and ``config/`` as data files under ``share/``. Console scripts and the
``lib/<name>`` script directory ``ros2 run`` looks in are in the folder's ``setup.cfg``.
The top-level ``pyproject.toml`` is the editable install of all packages for the venv;
this file is what colcon builds.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).resolve().parent
MANIFEST = ET.parse(HERE / "package.xml").getroot()
NAME = MANIFEST.findtext("name", "").strip()
MAINTAINER = MANIFEST.find("maintainer")
DATA_DIRS = ("launch", "config")


def package_data(package: str) -> list[str]:
    """Every file inside the Python package that is not Python source (relative paths)."""
    root = HERE / package.replace(".", "/")
    return sorted(
        str(f.relative_to(root))
        for f in root.iterdir()
        if f.is_file() and f.suffix not in (".py", ".pyc")
    )


def data_files() -> list[tuple[str, list[str]]]:
    """package.xml, the ament index marker, and launch/ and config/ under share/<name>/."""
    files = [
        ("share/ament_index/resource_index/packages", [f"resource/{NAME}"]),
        (f"share/{NAME}", ["package.xml"]),
    ]
    for folder in DATA_DIRS:
        found = sorted(str(f.relative_to(HERE)) for f in (HERE / folder).glob("*") if f.is_file())
        if found:
            files.append((f"share/{NAME}/{folder}", found))
    return files


packages = find_packages(include=[NAME, f"{NAME}.*"])
setup(
    name=NAME,
    version=MANIFEST.findtext("version", "").strip(),
    description=MANIFEST.findtext("description", "").strip(),
    maintainer=MAINTAINER.text.strip() if MAINTAINER is not None else "",
    maintainer_email=MAINTAINER.get("email", "") if MAINTAINER is not None else "",
    license=MANIFEST.findtext("license", "").strip(),
    packages=packages,
    package_data={p: package_data(p) for p in packages if package_data(p)},
    data_files=data_files(),
    zip_safe=False,
)
