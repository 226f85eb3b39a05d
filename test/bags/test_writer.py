"""Tests of the bag writer and the message definitions: round trips through three readers."""

from __future__ import annotations

import json
import sys
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from bag_messages import REPO, STORE
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from buildmpc_ros.bags import schema
from buildmpc_ros.bags.metadata import BagError, qos_profile
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.bags.topics import (
    TOPIC_TYPES,
    graph_topics,
    room_of_topic,
    room_temperature_topic,
    type_for_topic,
)
from buildmpc_ros.bags.writer import BagWriter

with warnings.catch_warnings():
    # The module warns on import that its helper is superseded; the helper is what we test with.
    warnings.simplefilter("ignore", DeprecationWarning)
    from mcap_ros2.reader import read_ros2_messages

ROOMS = ["bedroom_1", "bedroom_2", "living"]


def make_messages(rng: np.random.Generator, stamp_s: int) -> dict[str, object]:
    """One message per topic of the graph, every field set to a known, non-default value."""
    # Long on purpose: one literal per topic, so that every field of every message type the
    # graph records is visibly set here; split up, a field left at its default would not show.
    T = STORE.types
    time = T["builtin_interfaces/msg/Time"]
    header = T["std_msgs/msg/Header"](stamp=time(sec=stamp_s, nanosec=123), frame_id="unit_a")
    r = len(ROOMS)
    n = 4

    def floats(size: int) -> np.ndarray:
        return rng.normal(20.0, 3.0, size)

    return {
        "/clock": T["rosgraph_msgs/msg/Clock"](clock=time(sec=stamp_s, nanosec=7)),
        room_temperature_topic("bedroom_1"): T["sensor_msgs/msg/Temperature"](
            header=T["std_msgs/msg/Header"](
                stamp=time(sec=stamp_s, nanosec=0), frame_id="bedroom_1"
            ),
            temperature=float(rng.normal(21, 1)),
            variance=0.01,
        ),
        "/plant/heat_meter": T["buildmpc_ros/msg/HeatMeter"](
            header=header,
            thermal_power_w=float(rng.normal(-500, 50)),
            period_s=60.0,
            heating_energy_j=1.5e9,
            cooling_energy_j=2.5e8,
            supply_temperature_c=34.5,
            return_temperature_c=30.25,
            mass_flow_kg_s=0.125,
            mode=2,
            valid=True,
        ),
        "/plant/valves/state": T["buildmpc_ros/msg/ValveStates"](
            header=header, room_names=ROOMS, open=np.array([True, False, True])
        ),
        "/plant/weather": T["buildmpc_ros/msg/WeatherObservation"](
            header=header,
            ambient_temperature_c=float(rng.normal(5, 2)),
            global_horizontal_irradiance_w_m2=float(rng.uniform(0, 800)),
        ),
        "/rooms/state": T["buildmpc_ros/msg/RoomStates"](
            header=header,
            room_names=ROOMS,
            temperature_c=floats(r),
            last_temperature_c=floats(r),
            quality=np.array([0, 1, 5], dtype=np.uint8),
            sample_count=np.array([30, 29, 0], dtype=np.uint32),
            period_s=1800.0,
        ),
        "/weather/forecast": T["buildmpc_ros/msg/WeatherForecast"](
            header=header,
            start=time(sec=stamp_s, nanosec=0),
            step_s=1800.0,
            ambient_temperature_c=floats(n),
            global_horizontal_irradiance_w_m2=np.abs(floats(n)) * 10,
            source="pvgis file",
            error_model="gaussian",
        ),
        "/rooms/energy": T["buildmpc_ros/msg/RoomEnergy"](
            header=header,
            period_start=time(sec=stamp_s - 1800, nanosec=0),
            period_s=1800.0,
            room_names=ROOMS,
            energy_j=floats(r) * 1e5,
            mean_power_w=floats(r),
            valve_duty=rng.uniform(0, 1, r),
            supply_temperature_c=33.0,
            mode=1,
            metered_energy_j=4.2e6,
            unallocated_energy_j=-1.5,
            valid=False,
        ),
        "/control/duty_cycles": T["buildmpc_ros/msg/DutyCycles"](
            header=header,
            room_names=ROOMS,
            duty=rng.uniform(0, 1, r),
            period_s=1800.0,
            controller="mpc",
            fallback=True,
        ),
        "/valves/command": T["buildmpc_ros/msg/ValveStates"](
            header=header, room_names=ROOMS, open=np.array([False, True, True])
        ),
        "/mpc/plan": T["buildmpc_ros/msg/MpcPlan"](
            header=header,
            room_names=ROOMS,
            horizon=n,
            step_s=1800.0,
            predicted_temperature_c=floats(n * r),
            planned_duty=rng.uniform(0, 1, n * r),
            lower_bound_c=floats(n * r),
            upper_bound_c=floats(n * r),
            slack_k=np.abs(floats(n * r)),
            objective=12.75,
            model_family="armax",
            solver="osqp",
            status=1,
            status_text="solved inaccurate",
            iterations=417,
            solve_time_s=0.0125,
            fallback=False,
            fallback_reason="",
        ),
    }


def topic_type(topic: str) -> str:
    return TOPIC_TYPES.get(topic, "sensor_msgs/msg/Temperature")


def write_bag(folder: Path, steps: int = 3, **kwargs) -> dict[str, list[tuple[int, object]]]:
    """Write ``steps`` messages on every topic; return the messages written per topic."""
    rng = np.random.default_rng(7)
    written: dict[str, list[tuple[int, object]]] = {}
    with BagWriter(folder, **kwargs) as bag:
        for k in range(steps):
            stamp_s = 1_700_000_000 + 1800 * k
            for index, (topic, msg) in enumerate(make_messages(rng, stamp_s).items()):
                if k == 0:
                    bag.add_topic(topic, topic_type(topic))
                log_ns = stamp_s * 10**9 + index
                bag.write(topic, STORE.serialize_cdr(msg, topic_type(topic)), log_ns)
                written.setdefault(topic, []).append((log_ns, msg))
    return written


def field_names(msg: object) -> list[str]:
    return [name for name, _ in STORE.fielddefs[msg.__msgtype__][1]]


def assert_same(expected: object, actual: object, path: str = "") -> None:
    """Compare every field of a reference message with a decoded one (rosbags or mcap_ros2)."""
    for name in field_names(expected):
        want, got = getattr(expected, name), getattr(actual, name)
        where = f"{path}.{name}"
        if hasattr(want, "__msgtype__"):
            assert_same(want, got, where)
        elif isinstance(want, np.ndarray):
            got_array = np.frombuffer(got, dtype=np.uint8) if isinstance(got, bytes) else got
            np.testing.assert_array_equal(np.asarray(got_array), want, err_msg=where)
        elif isinstance(want, float):
            assert got == want, where
        else:
            assert got == want, where


def test_round_trip_every_topic_through_three_readers(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    written = write_bag(folder)

    with BagReader(folder) as bag:
        decoded: dict[str, list] = {}
        for topic, log_ns, msg in bag.decoded():
            decoded.setdefault(topic, []).append((log_ns, msg))
    assert set(decoded) == set(written)
    for topic, items in written.items():
        assert [t for t, _ in decoded[topic]] == [t for t, _ in items]
        for (_, want), (_, got) in zip(items, decoded[topic], strict=True):
            assert_same(want, got, topic)

    # rosbags with an empty typestore: every definition comes from the bag itself.
    with AnyReader([folder], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        seen: dict[str, list] = {}
        for connection, log_ns, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            seen.setdefault(connection.topic, []).append((log_ns, msg))
    for topic, items in written.items():
        assert [t for t, _ in seen[topic]] == [t for t, _ in items]
        for (_, want), (_, got) in zip(items, seen[topic], strict=True):
            assert_same(want, got, topic)

    mcap_seen: dict[str, list] = {}
    for item in read_ros2_messages(str(folder / "run_0.mcap")):
        mcap_seen.setdefault(item.channel.topic, []).append((item.log_time_ns, item.ros_msg))
    for topic, items in written.items():
        assert [t for t, _ in mcap_seen[topic]] == [t for t, _ in items]
        for (_, want), (_, got) in zip(items, mcap_seen[topic], strict=True):
            assert_same(want, got, topic)


def test_metadata_yaml_passes_rosbags_parser(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    written = write_bag(folder, metadata={"experiment": "baseline"})
    with RosbagsReader(folder) as reader:
        assert reader.message_count == sum(len(v) for v in written.values())
        times = [t for items in written.values() for t, _ in items]
        assert reader.start_time == min(times)
        assert reader.end_time == max(times) + 1  # rosbags reports end as last + 1 ns
        assert reader.ros_distro == "kilted"
        assert reader.storage.metadata.custom == {"experiment": "baseline"}
        topics = reader.topics
        assert set(topics) == set(written)
        for topic, info in topics.items():
            assert info.msgcount == len(written[topic])
            assert info.msgtype == topic_type(topic)
        for connection in reader.connections:
            (qos,) = connection.ext.offered_qos_profiles
            assert qos.history == QosHistory.KEEP_LAST
            assert qos.durability == QosDurability.VOLATILE
            if connection.topic == "/clock":
                assert (qos.reliability, qos.depth) == (QosReliability.BEST_EFFORT, 1)
            else:
                assert (qos.reliability, qos.depth) == (QosReliability.RELIABLE, 10)
            assert connection.digest.startswith("RIHS01_")
    information = yaml.safe_load((folder / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert information["version"] == 9
    assert information["storage_identifier"] == "mcap"
    assert information["relative_file_paths"] == ["run_0.mcap"]
    assert information["files"][0]["message_count"] == information["message_count"]


def test_metadata_yaml_exists_while_recording(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    bag = BagWriter(folder)
    bag.add_topic("/rooms/state", "buildmpc_ros/msg/RoomStates")
    information = yaml.safe_load((folder / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    names = [t["topic_metadata"]["name"] for t in information["topics_with_message_count"]]
    assert names == ["/rooms/state"]
    bag.close()
    bag.close()  # idempotent
    with pytest.raises(BagError, match="closed"):
        bag.write("/rooms/state", b"\x00\x01\x00\x00", 1)


def test_custom_qos_and_metadata_record(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    qos = [qos_profile(reliability="best_effort", durability="transient_local", depth=3)]
    with BagWriter(folder, compression="none") as bag:
        bag.add_topic("/weather/forecast", "buildmpc_ros/msg/WeatherForecast", offered_qos=qos)
        bag.add_metadata("buildmpc", {"building": json.dumps({"rooms": ROOMS})})
        with pytest.raises(BagError, match="reliability"):
            bag.add_topic("/mpc/plan", "buildmpc_ros/msg/MpcPlan", [{**qos[0], "reliability": "x"}])
        with pytest.raises(BagError, match="str"):
            bag.add_metadata("bad", {"x": 1})
    with RosbagsReader(folder) as reader:
        (got,) = reader.connections[0].ext.offered_qos_profiles
        assert got.durability == QosDurability.TRANSIENT_LOCAL
        assert got.depth == 3
    with BagReader(folder) as bag:
        assert json.loads(bag.metadata_record("buildmpc")["building"]) == {"rooms": ROOMS}
        assert bag.topics()[0].offered_qos == qos
        assert bag.compression == []  # no chunk was written: no message


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    (folder / "notes").mkdir(parents=True)
    with pytest.raises(BagError, match="not empty"):
        BagWriter(folder)
    with pytest.raises(BagError, match="not a bag folder"):
        BagWriter(folder, overwrite=True)  # never deletes a folder that is not a bag
    assert (folder / "notes").is_dir()
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "other", compression="gzip")
    with BagWriter(tmp_path / "ok") as bag:
        with pytest.raises(BagError, match="no definition"):
            bag.add_topic("/x", "buildmpc_ros/msg/NoSuchType")
        with pytest.raises(BagError, match="pkg/msg/Type"):
            bag.add_topic("/x", "not a type")
        with pytest.raises(BagError, match="not registered"):
            bag.write("/rooms/state", b"", 0)
        bag.add_topic("/rooms/state", "buildmpc_ros/msg/RoomStates")
        bag.add_topic("/rooms/state", "buildmpc_ros/msg/RoomStates")  # same type: no-op
        with pytest.raises(BagError, match="already registered"):
            bag.add_topic("/rooms/state", "buildmpc_ros/msg/RoomEnergy")
        with pytest.raises(BagError, match="int"):
            bag.write("/rooms/state", b"\x00\x01\x00\x00", 1.5)
        with pytest.raises(BagError, match="bytes"):
            bag.write("/rooms/state", "text", 1)
        bag.write("/rooms/state", b"\x00\x01\x00\x00", np.int64(5))
    # overwrite replaces an existing bag
    with BagWriter(tmp_path / "ok", overwrite=True) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    with BagReader(tmp_path / "ok") as bag:
        assert [t.name for t in bag.topics()] == ["/clock"]
        assert bag.message_count == 0


def test_memory_stays_flat(tmp_path: Path) -> None:
    """Writing 10x more messages must not keep 10x more memory (messages are not retained)."""
    payload = bytes(range(256)) * 2  # 512 B, incompressible enough to fill chunks
    tracemalloc.start()
    try:
        with BagWriter(tmp_path / "long", chunk_size_bytes=256 * 1024, compression="none") as bag:
            bag.add_topic("/plant/weather", "buildmpc_ros/msg/WeatherObservation")
            usage = []
            for n in range(40_000):
                bag.write("/plant/weather", payload, n * 60 * 10**9)
                if n in (3_999, 39_999):
                    usage.append(tracemalloc.get_traced_memory()[0])
    finally:
        tracemalloc.stop()
    written_between = 36_000 * len(payload)  # about 18 MB
    assert usage[1] - usage[0] < 0.1 * written_between


def test_schema_text_follows_rosbag2_convention() -> None:
    text = schema.message_definition("buildmpc_ros/msg/RoomEnergy")
    sections = text.split("=" * 80 + "\n")
    assert sections[0].rstrip("\n") == schema.msg_text("buildmpc_ros/msg/RoomEnergy").rstrip("\n")
    headers = [s.splitlines()[0] for s in sections[1:]]
    assert headers == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    # The text parses to the same field definitions as the reference types.
    parsed = get_types_from_msg(text, "buildmpc_ros/msg/RoomEnergy")
    for name in ("buildmpc_ros/msg/RoomEnergy", "std_msgs/msg/Header"):
        assert parsed[name][1] == STORE.fielddefs[name][1]


def test_type_hash_matches_rosidl_type_descriptions() -> None:
    """rosidl writes share/<pkg>/msg/<Type>.json with the RIHS01 hash of each type."""
    checked = 0
    for type_name in [*set(TOPIC_TYPES.values()), "sensor_msgs/msg/Temperature"]:
        description = schema.find_msg_file(type_name).with_suffix(".json")
        if not description.is_file():
            continue
        hashes = json.loads(description.read_text())["type_hashes"]
        expected = next(h["hash_string"] for h in hashes if h["type_name"] == type_name)
        assert schema.type_hash(type_name) == expected
        checked += 1
    if checked == 0:
        pytest.skip("no rosidl type description (.json) installed")


def test_definition_search_order(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    overlay = tmp_path / "overlay"
    (overlay / "share" / "buildmpc_ros" / "msg").mkdir(parents=True)
    (overlay / "share" / "buildmpc_ros" / "msg" / "RoomStates.msg").write_text("float64 x\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(overlay))
    assert schema.find_msg_file("buildmpc_ros/RoomStates").parent.parent.parent == overlay / "share"
    assert schema.message_definition("buildmpc_ros/msg/RoomStates") == "float64 x\n"

    # Nothing installed anywhere: the project's types fall back to the repository's msg/.
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.setenv("AMENT_PREFIX_PATH", "")
    monkeypatch.setattr(sys, "prefix", str(empty))
    found = schema.find_msg_file("buildmpc_ros/msg/MpcPlan")
    assert found == (REPO / "msg" / "MpcPlan.msg").resolve()
    with pytest.raises(BagError, match="std_msgs/msg/Header"):
        schema.find_msg_file("std_msgs/msg/Header")


def test_topic_table() -> None:
    assert type_for_topic("/plant/rooms/bedroom_1/temperature") == "sensor_msgs/msg/Temperature"
    assert type_for_topic("/valves/command") == type_for_topic("/plant/valves/state")
    assert room_of_topic(room_temperature_topic("living")) == "living"
    assert room_of_topic("/rooms/state") is None
    topics = graph_topics(["a", "b"])
    assert len(topics) == len(TOPIC_TYPES) + 2
    for type_name in set(topics.values()):
        schema.find_msg_file(type_name)  # every type of the graph has a definition
    with pytest.raises(ValueError, match="unknown topic"):
        type_for_topic("/nope")
    with pytest.raises(ValueError, match="not a valid ROS name"):
        room_temperature_topic("2nd floor")
