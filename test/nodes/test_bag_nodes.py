"""Recorder and player as real nodes: SIGINT/SIGTERM finalise, SIGKILL is repairable, replay
publishes what was recorded, and bags interoperate with rosbags and mcap_ros2."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from buildmpc_ros.bags import topics
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.bags.repair import repair
from buildmpc_ros.msg import HeatMeter
from buildmpc_ros.nodes.bag_player import BagPlayerNode
from buildmpc_ros.nodes.base import s_to_stamp
from buildmpc_ros.nodes.convert import header

T0 = 1_736_467_200.0


def _start_recorder(ros, folder: Path, extra: list[str] = ()) -> subprocess.Popen:
    exe = Path(get_package_prefix("buildmpc_ros")) / "lib" / "buildmpc_ros" / "bag_recorder"
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.context.get_domain_id()))
    process = subprocess.Popen(
        [
            str(exe),
            "--ros-args",
            "-p",
            f"recorder.output:={folder}",
            "-p",
            f"recorder.topics:=['{topics.HEAT_METER}']",
            *extra,
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    publisher = ros.helper.create_publisher(HeatMeter, topics.HEAT_METER, 50)
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0)
    ros.spin_until(lambda: False, 0.5)  # let discovery settle on the recorder's side too
    return process, publisher


def _publish_meters(ros, publisher, count: int, start: int = 0) -> None:
    for index in range(start, start + count):
        publisher.publish(
            HeatMeter(
                header=header(T0 + 60 * index),
                thermal_power_w=float(index),
                period_s=60.0,
                valid=True,
                mode=1,
            )
        )
        ros.spin_once(0.0)
        if index % 50 == 0:
            time.sleep(0.02)


def _anyreader_values(folder: Path) -> list[float]:
    with AnyReader([folder], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        return [
            reader.deserialize(raw, conn.msgtype).thermal_power_w
            for conn, _, raw in reader.messages()
        ]


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_recorder_finalises_on_signal(ros, tmp_path, stop):
    folder = tmp_path / "bag"
    process, publisher = _start_recorder(ros, folder)
    _publish_meters(ros, publisher, 200)
    time.sleep(1.0)
    process.send_signal(stop)
    _, stderr = process.communicate(timeout=20)
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert _anyreader_values(folder) == [float(i) for i in range(200)]


def test_hard_killed_recording_is_repaired_up_to_the_last_flush(ros, tmp_path):
    folder = tmp_path / "bag"
    process, publisher = _start_recorder(ros, folder, ["-p", "recorder.flush_every_s:=0.5"])
    _publish_meters(ros, publisher, 300)
    time.sleep(1.5)  # at least one flush after the last message
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=20)
    mcap = next(folder.glob("*.mcap"))
    before = mcap.read_bytes()
    with pytest.raises(ValueError):
        list(BagReader(folder).messages())
    assert mcap.read_bytes() == before  # reading never modifies the input
    report = repair(folder)
    assert report.repaired
    assert report.messages_per_topic[topics.HEAT_METER] == 300
    assert any(path.suffix == ".bak" for path in folder.iterdir()) or report.files[0].backup
    assert _anyreader_values(folder) == [float(i) for i in range(300)]


def _write_small_bag(folder: Path, count: int = 120) -> None:
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from buildmpc_ros.bags.writer import BagWriter

    with BagWriter(folder) as writer:
        writer.add_topic(topics.HEAT_METER, "buildmpc_ros/msg/HeatMeter")
        writer.add_topic(topics.CLOCK, "rosgraph_msgs/msg/Clock")
        for index in range(count):
            stamp = T0 + 60 * index
            meter = HeatMeter(header=header(stamp), thermal_power_w=float(index), valid=True)
            writer.write(topics.HEAT_METER, serialize_message(meter), int(stamp * 1e9))
            writer.write(
                topics.CLOCK, serialize_message(Clock(clock=s_to_stamp(stamp))), int(stamp * 1e9)
            )


@pytest.mark.parametrize("rate", [0.0, 200.0])
def test_player_replays_the_recorded_messages_with_clock(ros, tmp_path, rate):
    from rosgraph_msgs.msg import Clock

    folder = tmp_path / "bag"
    _write_small_bag(folder)
    received = ros.collect(topics.HEAT_METER, HeatMeter)
    clock = ros.collect(topics.CLOCK, Clock)
    player = ros.add_node(
        BagPlayerNode,
        use_sim_time=False,
        parameters={
            "player": {
                "bag": str(folder),
                "rate": rate,
                "start_offset_s": 600.0,
                "duration_s": 3000.0,
                "topics": [topics.HEAT_METER],
            }
        },
    )
    assert ros.spin_until(lambda: player.done, 30.0)
    ros.spin_until(lambda: len(received) >= 50, 5.0)
    assert [m.thermal_power_w for m in received.messages] == [float(i) for i in range(10, 60)]
    assert len(clock) > 0


def test_player_refuses_bad_input(ros, tmp_path):
    from buildmpc_ros.nodes.base import ConfigError

    with pytest.raises(ConfigError, match="metadata"):
        ros.add_node(BagPlayerNode, parameters={"player": {"bag": str(tmp_path)}})
    folder = tmp_path / "bag"
    _write_small_bag(folder, 3)
    with pytest.raises(ConfigError, match="/nothing"):
        ros.add_node(
            BagPlayerNode, parameters={"player": {"bag": str(folder), "topics": ["/nothing"]}}
        )


def test_player_replays_a_bag_written_by_rosbags(ros, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_types_from_msg

    from buildmpc_ros.bags.schema import msg_text

    store = get_typestore(Stores.ROS2_KILTED)
    store.register(
        get_types_from_msg(msg_text("buildmpc_ros/msg/HeatMeter"), "buildmpc_ros/msg/HeatMeter")
    )
    heat_meter = store.types["buildmpc_ros/msg/HeatMeter"]
    time_type = store.types["builtin_interfaces/msg/Time"]
    header_type = store.types["std_msgs/msg/Header"]
    folder = tmp_path / "rosbags_bag"
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection(
            topics.HEAT_METER, heat_meter.__msgtype__, typestore=store
        )
        for index in range(20):
            stamp = int((T0 + 60 * index) * 1e9)
            message = heat_meter(
                header=header_type(stamp=time_type(sec=stamp // 10**9, nanosec=0), frame_id=""),
                thermal_power_w=float(index),
                period_s=60.0,
                heating_energy_j=0.0,
                cooling_energy_j=0.0,
                supply_temperature_c=30.0,
                return_temperature_c=25.0,
                mass_flow_kg_s=0.1,
                mode=1,
                valid=True,
            )
            writer.write(connection, stamp, store.serialize_cdr(message, heat_meter.__msgtype__))
    received = ros.collect(topics.HEAT_METER, HeatMeter)
    player = ros.add_node(
        BagPlayerNode, use_sim_time=False, parameters={"player": {"bag": str(folder), "rate": 0.0}}
    )
    assert ros.spin_until(lambda: player.done, 30.0)
    ros.spin_until(lambda: len(received) >= 20, 5.0)
    assert [m.thermal_power_w for m in received.messages] == [float(i) for i in range(20)]
