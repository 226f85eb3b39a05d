"""Python packaging of buildmpc_ros: the package, its console scripts and its data.

The ROS 2 interfaces (msg/) are compiled by CMakeLists.txt (rosidl); `make setup` runs that
build and installs this package in editable mode. See README.md.
"""

from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).resolve().parent
NODE_EXECUTABLES = (HERE / "buildmpc_ros" / "nodes" / "executables.txt").read_text().split()

setup(
    name="buildmpc_ros",
    version="0.1.0",
    description="Model predictive control of building heating and cooling on ROS 2",
    license="BSD-3-Clause",
    python_requires=">=3.11,<3.12",
    packages=find_packages(include=["buildmpc_ros", "buildmpc_ros.*"]),
    package_data={
        "buildmpc_ros": [
            "data/weather/*",
            "data/bestest/*",
            "data/buildings/*",
            "nodes/executables.txt",
            "msg/*.py",
            "*.so",
        ]
    },
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "buildmpc = buildmpc_ros.tools.cli:main",
            *(f"{name} = buildmpc_ros.nodes.{name}:main" for name in NODE_EXECUTABLES),
        ]
    },
)
