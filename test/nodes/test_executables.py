"""Every executable is found the way ``ros2 run`` finds it, starts, publishes, stops on SIGINT.

ros2run looks for ``<prefix>/lib/<package>/<exe>`` with ``<prefix>`` from the ament index on
``AMENT_PREFIX_PATH``; this test resolves each executable the same way with
``ament_index_python``, runs it as a subprocess with ``--ros-args``, gives it the input it needs,
sees its output on the expected topic, then sends SIGINT and expects exit code 0, no traceback
and no process left behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Temperature
from std_msgs.msg import Header

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.msg import (
    DutyCycles,
    HeatMeter,
    RoomEnergy,
    RoomStates,
    ValveStates,
    WeatherForecast,
)
from buildmpc_ros.nodes.base import s_to_stamp

ROOT = Path(__file__).resolve().parents[2]
EXECUTABLES = (ROOT / "buildmpc_ros" / "nodes" / "executables.txt").read_text().split()
ROOMS = LoopConfig().room_names
T0 = 1_736_467_200.0  # 2025-01-10 00:00 UTC, a control instant


def _header(time_s: float, frame: str = "") -> Header:
    return Header(stamp=s_to_stamp(time_s), frame_id=frame)


def feed_sensor(ros) -> None:
    for room in ROOMS:
        ros.publish(
            topics.room_temperature_topic(room),
            Temperature(header=_header(T0, room), temperature=21.0),
        )


def feed_estimator(ros) -> None:
    ros.publish(
        topics.HEAT_METER,
        HeatMeter(header=_header(T0), thermal_power_w=900.0, period_s=60.0, valid=True, mode=1),
    )
    ros.publish(
        topics.VALVE_STATES,
        ValveStates(header=_header(T0), room_names=ROOMS, open=[True, False, True]),
    )


def feed_valve_driver(ros) -> None:
    ros.publish(
        topics.DUTY_CYCLES,
        DutyCycles(header=_header(T0), room_names=ROOMS, duty=[0.5, 0.0, 1.0], period_s=1800.0),
    )
    ros.publish(
        topics.VALVE_STATES,
        ValveStates(header=_header(T0), room_names=ROOMS, open=[False, False, False]),
    )


def feed_hysteresis(ros) -> None:
    ros.publish(
        topics.ROOM_STATES,
        RoomStates(
            header=_header(T0),
            room_names=ROOMS,
            temperature_c=[19.0, 22.5, 21.5],
            last_temperature_c=[19.0, 22.5, 21.5],
            quality=[0, 0, 0],
            sample_count=[30, 30, 30],
            period_s=1800.0,
        ),
    )


def feed_clock(ros) -> None:
    ros.publish(topics.CLOCK, Clock(clock=s_to_stamp(T0)))


#: executable -> (input, output topic, output type); mpc_node and bag tools have own tests.
CASES = {
    "plant_simulator": (None, topics.HEAT_METER, HeatMeter),
    "sensor_node": (feed_sensor, topics.ROOM_STATES, RoomStates),
    "forecast_node": (feed_clock, topics.WEATHER_FORECAST, WeatherForecast),
    "energy_estimator": (feed_estimator, topics.ROOM_ENERGY, RoomEnergy),
    "valve_driver": (feed_valve_driver, topics.VALVE_COMMAND, ValveStates),
    "hysteresis_controller": (feed_hysteresis, topics.DUTY_CYCLES, DutyCycles),
}


def test_every_executable_is_installed_where_ros2_run_looks():
    prefix = Path(get_package_prefix("buildmpc_ros"))
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / "buildmpc_ros"
    assert marker.is_file()
    share = Path(get_package_share_directory("buildmpc_ros"))
    assert (share / "package.xml").is_file()
    assert (share / "config" / "apartment.yaml").is_file()
    assert sorted(p.stem for p in (share / "msg").glob("*.msg")) == sorted(
        p.stem for p in (ROOT / "msg").glob("*.msg")
    )
    for exe in EXECUTABLES:
        path = prefix / "lib" / "buildmpc_ros" / exe
        assert path.is_file() and os.access(path, os.X_OK), exe
        console = Path(sys.prefix) / "bin" / exe
        assert console.is_file(), f"console script {exe} missing"


@pytest.mark.parametrize("exe", sorted(CASES))
def test_ros2_run_starts_publishes_and_stops_on_sigint(ros, exe, tmp_path):
    feed, topic, message_type = CASES[exe]
    path = Path(get_package_prefix("buildmpc_ros")) / "lib" / "buildmpc_ros" / exe
    params = Path(get_package_share_directory("buildmpc_ros")) / "config" / "apartment.yaml"
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.context.get_domain_id()), PYTHONUNBUFFERED="1")
    sim_time = "false" if exe == "plant_simulator" else "true"
    process = subprocess.Popen(
        [str(path), "--ros-args", "--params-file", str(params), "-p", f"use_sim_time:={sim_time}"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        received = ros.collect(topic, message_type)
        if feed is not None:
            ros.spin_until(lambda: ros.helper.count_publishers(topic) > 0, 20.0)
            ros.spin_until(lambda: False, 1.0)  # let the node's subscriptions match
            feed(ros)
        ros.wait_for(received, timeout_s=20.0)
    finally:
        process.send_signal(signal.SIGINT)
        try:
            stdout, stderr = process.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            stdout, stderr = process.communicate()
            pytest.fail(f"{exe} did not stop on SIGINT")
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr + stdout
    leftover = subprocess.run(["pgrep", "-g", str(process.pid)], capture_output=True, text=True)
    assert leftover.stdout.strip() == "", "processes left behind"


def test_invalid_params_file_gives_one_line_error_and_nonzero_exit(tmp_path):
    import yaml

    from buildmpc_ros.tools.config_cmd import default_params_document

    document = default_params_document()
    rooms = document["/**"]["ros__parameters"]["building"]["rooms"]
    rooms["bedroom_1"]["design_mass_flow_kg_s"] = -0.1
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(document))
    path = Path(get_package_prefix("buildmpc_ros")) / "lib" / "buildmpc_ros" / "sensor_node"
    result = subprocess.run(
        [str(path), "--ros-args", "--params-file", str(bad)],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "design_mass_flow_kg_s" in result.stderr
