"""The repository builds as an ament_cmake package in a ROS 2 workspace with colcon, and the
installed node runs from the workspace's install space."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from buildmpc_ros.bags import topics
from buildmpc_ros.msg import HeatMeter

ROOT = Path(__file__).resolve().parents[1]
COLCON = Path(sys.prefix) / "bin" / "colcon"


@pytest.fixture(scope="module")
def install_space(tmp_path_factory):
    if not COLCON.exists():
        pytest.skip("colcon is not installed in this environment")
    workspace = tmp_path_factory.mktemp("ws")
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if files.returncode != 0:
        pytest.skip("not a git checkout")
    for name in files.stdout.split():
        target = workspace / "src" / "buildmpc_ros" / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)
    env = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix)
    env["PATH"] = f"{Path(sys.prefix) / 'bin'}:{env['PATH']}"
    build = subprocess.run(
        [
            str(COLCON),
            "build",
            "--packages-select",
            "buildmpc_ros",
            "--cmake-args",
            f"-DPython3_EXECUTABLE={sys.executable}",
            "-DBUILD_TESTING=OFF",
        ],
        cwd=workspace,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    return workspace / "install" / "buildmpc_ros"


def _env(install: Path, ros) -> dict:
    return dict(
        os.environ,
        AMENT_PREFIX_PATH=f"{install}:{sys.prefix}",
        PYTHONPATH=str(install / "lib" / "python3.11" / "site-packages"),
        LD_LIBRARY_PATH=f"{install / 'lib'}:{os.environ.get('LD_LIBRARY_PATH', '')}",
        ROS_DOMAIN_ID=str(ros.context.get_domain_id()),
    )


def test_installed_package_has_the_ament_layout(install_space):
    assert (
        install_space / "share" / "ament_index" / "resource_index" / "packages" / "buildmpc_ros"
    ).is_file()
    assert (install_space / "share" / "buildmpc_ros" / "msg" / "RoomStates.msg").is_file()
    assert (install_space / "share" / "buildmpc_ros" / "config" / "apartment.yaml").is_file()
    site = install_space / "lib" / "python3.11" / "site-packages" / "buildmpc_ros"
    assert (site / "msg" / "_room_states.py").is_file()
    assert (site / "core" / "plant.py").is_file()


def test_node_from_the_install_space_runs(install_space, ros, tmp_path):
    exe = install_space / "lib" / "buildmpc_ros" / "plant_simulator"
    params = install_space / "share" / "buildmpc_ros" / "config" / "apartment.yaml"
    received = ros.collect(topics.HEAT_METER, HeatMeter)
    process = subprocess.Popen(
        [str(exe), "--ros-args", "--params-file", str(params)],
        cwd=tmp_path,
        env=_env(install_space, ros),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ros.wait_for(received, timeout_s=30.0)
    finally:
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=20)
    assert process.returncode == 0, stderr
    probe = subprocess.run(
        [sys.executable, "-c", "import buildmpc_ros; print(buildmpc_ros.__file__)"],
        cwd=tmp_path,
        env=_env(install_space, ros),
        capture_output=True,
        text=True,
    )
    assert str(install_space) in probe.stdout
