"""colcon's build of the leveling_evaluation ROS package: metadata as in its package.xml.

The venv installs every package at once from the top-level pyproject.toml; this file is
what colcon (ament_python) runs. Console scripts and their lib/ directory: setup.cfg.
"""

from setuptools import find_packages, setup

setup(
    name="leveling_evaluation",
    version="0.1.0",
    packages=find_packages(include=["leveling_evaluation", "leveling_evaluation.*"]),
    package_data={
        "leveling_evaluation": ["py.typed"],
        "leveling_evaluation.experiment": ["*.yaml"],
    },
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/leveling_evaluation"]),
        ("share/leveling_evaluation", ["package.xml"]),
    ],
    zip_safe=False,
)
