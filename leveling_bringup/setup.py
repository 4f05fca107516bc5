"""colcon's build of the leveling_bringup ROS package: metadata as in its package.xml.

The venv installs every package at once from the top-level pyproject.toml; this file is
what colcon (ament_python) runs. Console scripts and their lib/ directory: setup.cfg.
"""

from glob import glob

from setuptools import find_packages, setup

setup(
    name="leveling_bringup",
    version="0.1.0",
    packages=find_packages(include=["leveling_bringup", "leveling_bringup.*"]),
    package_data={
        "leveling_bringup": ["py.typed"],
    },
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/leveling_bringup"]),
        ("share/leveling_bringup", ["package.xml"]),
        ("share/leveling_bringup/launch", glob("launch/*")),
        ("share/leveling_bringup/config", glob("config/*")),
    ],
    zip_safe=False,
)
