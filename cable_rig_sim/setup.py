"""colcon's build of the cable_rig_sim ROS package: metadata as in its package.xml.

The venv installs every package at once from the top-level pyproject.toml; this file is
what colcon (ament_python) runs. Console scripts and their lib/ directory: setup.cfg.
"""

from glob import glob

from setuptools import find_packages, setup

setup(
    name="cable_rig_sim",
    version="0.1.0",
    packages=find_packages(include=["cable_rig_sim", "cable_rig_sim.*"]),
    package_data={"cable_rig_sim": ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/cable_rig_sim"]),
        ("share/cable_rig_sim", ["package.xml"]),
        ("share/cable_rig_sim/config", glob("config/*")),
    ],
    zip_safe=False,
)
