"""colcon's build of the leveling_training ROS package: metadata as in its package.xml.

The venv installs every package at once from the top-level pyproject.toml; this file is
what colcon (ament_python) runs. Console scripts and their lib/ directory: setup.cfg.
"""

from setuptools import find_packages, setup

setup(
    name="leveling_training",
    version="0.1.0",
    packages=find_packages(include=["leveling_training", "leveling_training.*"]),
    package_data={
        "leveling_training": ["py.typed"],
    },
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/leveling_training"]),
        ("share/leveling_training", ["package.xml"]),
    ],
    zip_safe=False,
)
