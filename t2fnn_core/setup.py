"""colcon's build of the t2fnn_core ROS package: metadata as in its package.xml.

The venv installs every package at once from the top-level pyproject.toml; this file is
what colcon (ament_python) runs. Console scripts and their lib/ directory: setup.cfg.
"""

from setuptools import find_packages, setup

setup(
    name="t2fnn_core",
    version="0.1.0",
    packages=find_packages(include=["t2fnn_core", "t2fnn_core.*"]),
    package_data={"t2fnn_core": ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/t2fnn_core"]),
        ("share/t2fnn_core", ["package.xml"]),
    ],
    zip_safe=False,
)
