"""colcon's build of the leveling_controller ROS package: metadata as in its package.xml.

The venv installs every package at once from the top-level pyproject.toml; this file is
what colcon (ament_python) runs. Console scripts and their lib/ directory: setup.cfg.
"""

from glob import glob

from setuptools import find_packages, setup

setup(
    name="leveling_controller",
    version="0.1.0",
    packages=find_packages(include=["leveling_controller", "leveling_controller.*"]),
    package_data={
        "leveling_controller": ["py.typed"],
        "leveling_controller.models": ["*.json", "*.csv", "*.md"],
    },
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/leveling_controller"]),
        ("share/leveling_controller", ["package.xml"]),
        ("share/leveling_controller/config", glob("config/*")),
        ("share/leveling_controller/launch", glob("launch/*")),
    ],
    zip_safe=False,
)
