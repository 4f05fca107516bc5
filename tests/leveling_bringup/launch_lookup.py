"""ros2launch's lookup of a package's file, as ``ros2 launch <pkg> <file>`` does it.

ros2launch/api/api.py (jazzy), get_share_file_path_from_package: the package's share folder
from the ament index, then ``os.walk`` over it (which does not follow links to folders),
every file of that name; none is "not found", more than one is an error too.
"""

from __future__ import annotations

import os
from pathlib import Path


def ros2launch_lookup(share: Path, file_name: str) -> list[Path]:
    """Every path ros2launch would consider for ``file_name`` under the share folder."""
    return [Path(root) / name for root, _, files in os.walk(share) for name in files
            if name == file_name]  # fmt: skip


def shipped_files(package_folder: Path) -> list[Path]:
    """The launch and config files a package ships (relative to its folder)."""
    return sorted(
        p.relative_to(package_folder)
        for folder in ("launch", "config")
        for p in (package_folder / folder).rglob("*")
        if p.is_file()
    )
