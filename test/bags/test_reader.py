"""Tests of the bag reader: foreign bags, filters, multi-file bags and clear errors."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from bag_messages import STORE, T
from mcap.writer import Writer as McapWriter
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter

from buildmpc_ros.bags.metadata import (
    BagError,
    FileMetadata,
    TopicMetadata,
    build_metadata,
    write_metadata_yaml,
)
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.bags.schema import message_definition
from buildmpc_ros.bags.writer import BagWriter

ROOMS = ["bedroom_1", "living"]


def room_states(stamp_s: int, temperatures: list[float]) -> bytes:
    msg = T["buildmpc_ros/msg/RoomStates"](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=stamp_s, nanosec=0), frame_id=""
        ),
        room_names=ROOMS,
        temperature_c=np.asarray(temperatures, dtype=float),
        last_temperature_c=np.asarray(temperatures, dtype=float),
        quality=np.zeros(len(ROOMS), dtype=np.uint8),
        sample_count=np.full(len(ROOMS), 30, dtype=np.uint32),
        period_s=1800.0,
    )
    return STORE.serialize_cdr(msg, "buildmpc_ros/msg/RoomStates")


def clock(stamp_s: int) -> bytes:
    msg = T["rosgraph_msgs/msg/Clock"](
        clock=T["builtin_interfaces/msg/Time"](sec=stamp_s, nanosec=0)
    )
    return STORE.serialize_cdr(msg, "rosgraph_msgs/msg/Clock")


def small_bag(folder: Path, start_s: int = 1000, steps: int = 5) -> None:
    with BagWriter(folder) as bag:
        bag.add_topic("/rooms/state", "buildmpc_ros/msg/RoomStates")
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k in range(steps):
            t = start_s + 10 * k
            bag.write("/clock", clock(t), t * 10**9)
            bag.write("/rooms/state", room_states(t, [20.0 + k, 21.0 - k]), t * 10**9 + 1)


def digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def test_reads_bag_written_by_rosbags(tmp_path: Path) -> None:
    folder = tmp_path / "foreign"
    writer = RosbagsWriter(folder, version=9, storage_plugin=StoragePlugin.MCAP)
    with writer:
        states = writer.add_connection(
            "/rooms/state", "buildmpc_ros/msg/RoomStates", typestore=STORE
        )
        ticks = writer.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=STORE)
        for k in range(4):
            writer.write(ticks, (50 + k) * 10**9, clock(50 + k))
            writer.write(states, (50 + k) * 10**9 + 5, room_states(50 + k, [19.5 + k, 22.0]))
    with BagReader(folder) as bag:
        assert [(t.name, t.type, t.count) for t in bag.topics()] == [
            ("/clock", "rosgraph_msgs/msg/Clock", 4),
            ("/rooms/state", "buildmpc_ros/msg/RoomStates", 4),
        ]
        assert bag.time_range() == (50 * 10**9, 53 * 10**9 + 5)
        got = [(t, msg.temperature_c.tolist()) for _, t, msg in bag.decoded("/rooms/state")]
        assert got == [((50 + k) * 10**9 + 5, [19.5 + k, 22.0]) for k in range(4)]
        raw = list(bag.messages())
        assert [m[2] for m in raw] == sorted(m[2] for m in raw)
        assert raw[0][:2] == ("/clock", "rosgraph_msgs/msg/Clock")


def test_time_and_topic_filters(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    small_bag(folder)
    with BagReader(folder) as bag:
        # [start, end) is half open, on log time
        window = list(bag.messages(start_ns=1010 * 10**9, end_ns=1030 * 10**9))
        assert [m[2] for m in window] == [
            1010 * 10**9,
            1010 * 10**9 + 1,
            1020 * 10**9,
            1020 * 10**9 + 1,
        ]
        only = list(bag.messages(topics=["/rooms/state", "/not/recorded"]))
        assert {m[0] for m in only} == {"/rooms/state"} and len(only) == 5
        with pytest.raises(BagError, match=r"no topic matches.*/clock.*/rooms/state"):
            list(bag.messages(topics=["/nothing"]))
        with pytest.raises(BagError, match="no topic matches"):
            list(bag.decoded("/nothing"))
        assert bag.message_count == 10
        assert bag.duration_ns == 40 * 10**9 + 1


def test_single_mcap_file_and_multi_file_bag(tmp_path: Path) -> None:
    first, second = tmp_path / "a", tmp_path / "b"
    small_bag(first, start_s=1000)
    small_bag(second, start_s=1005)  # interleaves with the first in time
    with BagReader(first / "a_0.mcap") as bag:
        assert bag.message_count == 10 and bag.custom_data == {}

    combined = tmp_path / "combined"
    combined.mkdir()
    files, topics = [], {}
    for source in (first, second):
        mcap = source / f"{source.name}_0.mcap"
        (combined / mcap.name).write_bytes(mcap.read_bytes())
        with BagReader(source) as bag:
            files.append(FileMetadata(mcap.name, bag.start_ns, bag.duration_ns, bag.message_count))
            for t in bag.topics():
                entry = topics.setdefault(t.name, TopicMetadata(t.name, t.type, [], "", 0))
                entry.message_count += t.count
    write_metadata_yaml(combined, build_metadata(files=files, topics=list(topics.values())))
    with BagReader(combined) as bag:
        assert {t.name: t.count for t in bag.topics()} == {"/clock": 10, "/rooms/state": 10}
        times = [m[2] for m in bag.messages()]
        assert times == sorted(times) and len(times) == 20
        stamps = [msg.header.stamp.sec for _, _, msg in bag.decoded("/rooms/state")]
        assert stamps == sorted(
            [1000 + 10 * k for k in range(5)] + [1005 + 10 * k for k in range(5)]
        )


def test_bad_input_gives_one_line_errors(tmp_path: Path) -> None:
    errors = []
    with pytest.raises(BagError, match="not found") as error:
        BagReader(tmp_path / "missing")
    errors.append(error.value)

    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match="no metadata.yaml") as error:
        BagReader(empty)
    errors.append(error.value)

    folder = tmp_path / "run"
    small_bag(folder)
    (folder / "run_0.mcap").rename(tmp_path / "moved.mcap")
    with pytest.raises(BagError, match="missing .mcap") as error:
        BagReader(folder)
    errors.append(error.value)

    garbage = tmp_path / "garbage"
    small_bag(garbage)
    rng = np.random.default_rng(3)
    (garbage / "garbage_0.mcap").write_bytes(rng.bytes(4096))
    with pytest.raises(BagError, match="not an MCAP file") as error:
        BagReader(garbage)
    errors.append(error.value)

    no_magic_tail = tmp_path / "tail"
    small_bag(no_magic_tail)
    path = no_magic_tail / "tail_0.mcap"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 20] + rng.bytes(20))
    with pytest.raises(BagError, match="truncated or corrupted") as error:
        BagReader(no_magic_tail)
    errors.append(error.value)

    (tmp_path / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    with pytest.raises(BagError, match="not valid YAML") as error:
        BagReader(tmp_path)
    errors.append(error.value)

    for item in errors:
        assert isinstance(item, ValueError)
        assert "\n" not in str(item)


def test_truncated_bag_is_an_error_and_left_untouched(tmp_path: Path) -> None:
    folder = tmp_path / "cut"
    small_bag(folder, steps=50)
    path = folder / "cut_0.mcap"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    before = digest(folder)
    with pytest.raises(BagError, match="repair"):
        BagReader(folder)
    with pytest.raises(BagError, match="truncated"):
        BagReader(path)
    assert digest(folder) == before


def test_unknown_message_type_fails_decoding_but_not_raw_reading(tmp_path: Path) -> None:
    path = tmp_path / "plain.mcap"
    with path.open("wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="ros2", library="test")
        schemaless = writer.register_channel("/mystery", "cdr", schema_id=0)
        empty_schema = writer.register_schema("pkg/msg/Empty", "ros2msg", b"")
        emptied = writer.register_channel("/empty", "cdr", schema_id=empty_schema)
        writer.add_message(schemaless, 10, b"\x00\x01\x00\x00\x01\x00\x00\x00", 10)
        writer.add_message(emptied, 11, b"\x00\x01\x00\x00", 11)
        writer.finish()
    with BagReader(path) as bag:
        assert [m[0] for m in bag.messages()] == ["/mystery", "/empty"]
        with pytest.raises(BagError, match="/mystery: no definition"):
            list(bag.decoded("/mystery"))
        with pytest.raises(BagError, match="/empty: no definition of message type pkg/msg/Empty"):
            list(bag.decoded("/empty"))


def test_reading_does_not_modify_the_bag(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    small_bag(folder)
    before = digest(folder)
    with BagReader(folder) as bag:
        list(bag.decoded())
        bag.metadata_records()
    assert digest(folder) == before


@pytest.mark.parametrize(
    ("profile", "chunked"), [("ros2", True), ("", True), ("ros2", False), ("", False)]
)
def test_mcap_files_of_any_layout_read_alike(tmp_path: Path, profile: str, chunked: bool) -> None:
    """Indexed ros2 files take a fast path; other layouts the generic one: same messages."""
    path = tmp_path / "plain.mcap"
    expected = []
    with path.open("wb") as stream:
        writer = McapWriter(stream, chunk_size=1024, use_chunking=chunked)
        writer.start(profile=profile, library="test")
        schema_id = writer.register_schema(
            "buildmpc_ros/msg/RoomStates",
            "ros2msg",
            message_definition("buildmpc_ros/msg/RoomStates").encode(),
        )
        states = writer.register_channel("/rooms/state", "cdr", schema_id)
        ticks_schema = writer.register_schema(
            "rosgraph_msgs/msg/Clock",
            "ros2msg",
            message_definition("rosgraph_msgs/msg/Clock").encode(),
        )
        ticks = writer.register_channel("/clock", "cdr", ticks_schema)
        for k in range(60):
            writer.add_message(ticks, k * 100, clock(k), k * 100)
            writer.add_message(states, k * 100 + 50, room_states(k, [float(k), -float(k)]), 0)
            expected.append((k * 100 + 50, [float(k), -float(k)]))
        writer.finish()
    with BagReader(path) as bag:
        assert {t.name: t.count for t in bag.topics()} == {"/clock": 60, "/rooms/state": 60}
        got = [(t, msg.temperature_c.tolist()) for _, t, msg in bag.decoded("/rooms/state")]
        assert got == expected
        window = [m[2] for m in bag.messages(start_ns=1000, end_ns=1150)]
        assert window == [1000, 1050, 1100]


def test_damaged_chunk_is_reported_while_reading(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    with BagWriter(folder, chunk_size_bytes=1024) as bag:
        bag.add_topic("/rooms/state", "buildmpc_ros/msg/RoomStates")
        for k in range(100):
            bag.write("/rooms/state", room_states(k, [1.0 * k, 2.0]), k)
    path = folder / "run_0.mcap"
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 16] = bytes(16)
    path.write_bytes(bytes(data))
    with BagReader(folder) as bag, pytest.raises(BagError, match="corrupted"):
        list(bag.messages())
