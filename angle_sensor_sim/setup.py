"""colcon's build of the angle_sensor_sim ROS package: metadata as in its package.xml.

The venv installs every package at once from the top-level pyproject.toml; this file is
what colcon (ament_python) runs. Console scripts and their lib/ directory: setup.cfg.
"""

from glob import glob

from setuptools import find_packages, setup

setup(
    name="angle_sensor_sim",
    version="0.1.0",
    packages=find_packages(include=["angle_sensor_sim", "angle_sensor_sim.*"]),
    package_data={"angle_sensor_sim": ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/angle_sensor_sim"]),
        ("share/angle_sensor_sim", ["package.xml"]),
        ("share/angle_sensor_sim/config", glob("config/*")),
    ],
    zip_safe=False,
)
