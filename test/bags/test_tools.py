"""Tests of ``info``, CSV export and repair of bags cut off by a hard kill."""

from __future__ import annotations

import csv
import hashlib
import io
from pathlib import Path

import numpy as np
import pytest
import yaml
from bag_messages import T, header, serialize, stamp
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore

from buildmpc_ros.bags.metadata import BagError
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.bags.repair import repair
from buildmpc_ros.bags.tools import export_csv, info
from buildmpc_ros.bags.writer import BagWriter

ROOMS = ["bedroom_1", "living"]


def test_info_lists_counts_and_types(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    with BagWriter(folder) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.add_topic("/rooms/state", "buildmpc_ros/msg/RoomStates")
        for k in range(7):
            bag.write("/clock", serialize(T["rosgraph_msgs/msg/Clock"](clock=stamp(k))), k * 10**9)
    text = info(folder)
    assert "run_0.mcap" in text
    assert "Messages:          7" in text
    assert "Duration:          6.000000000s" in text
    assert "Start:             Jan 01 1970 00:00:00.000000000 UTC (0.000000000)" in text
    lines = [line for line in text.splitlines() if "Topic: " in line]
    assert len(lines) == 2
    assert (
        "/clock" in lines[0] and "rosgraph_msgs/msg/Clock" in lines[0] and "Count: 7 " in lines[0]
    )
    assert "buildmpc_ros/msg/RoomStates" in lines[1] and "Count: 0 " in lines[1]
    assert all("Serialization Format: cdr" in line for line in lines)


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def room_states_msg(stamp_s: int, temperature_c: np.ndarray):
    return T["buildmpc_ros/msg/RoomStates"](
        header=header(stamp_s, 5),
        room_names=ROOMS,
        temperature_c=temperature_c,
        last_temperature_c=temperature_c + 0.1,
        quality=np.array([0, 4], dtype=np.uint8),
        sample_count=np.array([30, 0], dtype=np.uint32),
        period_s=1800.0,
    )


def plan_msg(stamp_s: int, predicted_temperature_c: np.ndarray, horizon: int):
    size = horizon * len(ROOMS)
    return T["buildmpc_ros/msg/MpcPlan"](
        header=header(stamp_s),
        room_names=ROOMS,
        horizon=horizon,
        step_s=1800.0,
        predicted_temperature_c=predicted_temperature_c,
        planned_duty=np.zeros(size),
        lower_bound_c=np.full(size, 20.0),
        upper_bound_c=np.full(size, 24.0),
        slack_k=np.zeros(size),
        objective=1.5,
        model_family="armax",
        solver="osqp",
        status=0,
        status_text="solved",
        iterations=12,
        solve_time_s=0.01,
        fallback=True,
        fallback_reason="",
    )


def forecast_msg(stamp_s: int, ambient_temperature_c: np.ndarray):
    return T["buildmpc_ros/msg/WeatherForecast"](
        header=header(stamp_s),
        start=stamp(stamp_s),
        step_s=1800.0,
        ambient_temperature_c=ambient_temperature_c,
        global_horizontal_irradiance_w_m2=np.zeros(ambient_temperature_c.size),
        source="file",
        error_model="none",
    )


def energy_msg(stamp_s: int):
    """The energy of the step before ``stamp_s``, its start 0.25 s late."""
    return T["buildmpc_ros/msg/RoomEnergy"](
        header=header(stamp_s),
        period_start=stamp(stamp_s - 1800, 250_000_000),
        period_s=1800.0,
        room_names=ROOMS,
        energy_j=np.array([1.0e6, -2.0e5]),
        mean_power_w=np.array([555.5, -111.1]),
        valve_duty=np.array([0.5, 0.25]),
        supply_temperature_c=35.0,
        mode=1,
        metered_energy_j=8.0e5,
        unallocated_energy_j=0.0,
        valid=True,
    )


def write_export_bag(
    folder: Path,
    states: np.ndarray,
    plan_temps: np.ndarray,
    horizon: int,
    forecast_ambient: np.ndarray,
) -> None:
    """Two room states, a plan, a forecast, a clock and an energy message, at known times."""
    with BagWriter(folder) as bag:
        bag.add_topic("/rooms/state", "buildmpc_ros/msg/RoomStates")
        bag.add_topic("/mpc/plan", "buildmpc_ros/msg/MpcPlan")
        bag.add_topic("/weather/forecast", "buildmpc_ros/msg/WeatherForecast")
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.add_topic("/rooms/energy", "buildmpc_ros/msg/RoomEnergy")
        for k in range(2):
            stamp_s = 1_700_000_000 + 1800 * k
            bag.write(
                "/rooms/state", serialize(room_states_msg(stamp_s, states[k])), stamp_s * 10**9 + 99
            )
        plan = plan_msg(1_700_000_000, plan_temps, horizon)
        bag.write("/mpc/plan", serialize(plan), 1_700_000_000 * 10**9)
        forecast = forecast_msg(1_700_000_000, forecast_ambient)
        bag.write("/weather/forecast", serialize(forecast), 1_700_000_000 * 10**9)
        bag.write("/clock", serialize(T["rosgraph_msgs/msg/Clock"](clock=stamp(3, 5))), 3)
        bag.write("/rooms/energy", serialize(energy_msg(1_700_001_800)), 1_700_001_800 * 10**9)


def test_export_columns_and_values(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    rng = np.random.default_rng(11)
    horizon = 3
    plan_temps = rng.normal(21, 1, horizon * len(ROOMS))
    states = rng.normal(21, 1, (2, len(ROOMS)))
    forecast_ambient = rng.normal(5, 2, 4)
    write_export_bag(folder, states, plan_temps, horizon, forecast_ambient)

    out = tmp_path / "csv"
    paths = export_csv(folder, out)
    assert [p.name for p in paths] == [
        "clock.csv",
        "mpc.plan.csv",
        "rooms.energy.csv",
        "rooms.state.csv",
        "weather.forecast.csv",
    ]

    rows = read_csv(out / "rooms.state.csv")
    assert list(rows[0]) == [
        "log_time_s",
        "stamp_s",
        "frame_id",
        "temperature_c[bedroom_1]",
        "temperature_c[living]",
        "last_temperature_c[bedroom_1]",
        "last_temperature_c[living]",
        "quality[bedroom_1]",
        "quality[living]",
        "sample_count[bedroom_1]",
        "sample_count[living]",
        "period_s",
    ]
    assert rows[1]["log_time_s"] == "1700001800.000000099"
    assert rows[1]["stamp_s"] == "1700001800.000000005"
    for k in range(2):
        assert float(rows[k]["temperature_c[living]"]) == states[k, 1]
        assert float(rows[k]["last_temperature_c[bedroom_1]"]) == states[k, 0] + 0.1
    assert rows[0]["quality[living]"] == "4"

    (plan_row,) = read_csv(out / "mpc.plan.csv")
    for k in range(horizon):
        for i, room in enumerate(ROOMS):
            assert (
                float(plan_row[f"predicted_temperature_c[{k}][{room}]"])
                == plan_temps[k * len(ROOMS) + i]
            )
    assert plan_row["fallback"] == "1" and plan_row["model_family"] == "armax"
    assert plan_row["iterations"] == "12"

    (forecast_row,) = read_csv(out / "weather.forecast.csv")
    assert forecast_row["start_s"] == "1700000000.000000000"
    assert [float(forecast_row[f"ambient_temperature_c[{k}]"]) for k in range(4)] == list(
        forecast_ambient
    )

    (clock_row,) = read_csv(out / "clock.csv")
    assert clock_row == {"log_time_s": "0.000000003", "stamp_s": "", "clock_s": "3.000000005"}

    (energy_row,) = read_csv(out / "rooms.energy.csv")
    assert energy_row["period_start_s"] == "1700000000.250000000"
    assert float(energy_row["energy_j[living]"]) == -2.0e5
    assert energy_row["valid"] == "1"

    only = export_csv(folder, tmp_path / "one", topics=["/clock"])
    assert [p.name for p in only] == ["clock.csv"]
    with pytest.raises(BagError, match="no topic matches"):
        export_csv(folder, tmp_path / "none", topics=["/nope"])
    with pytest.raises(BagError, match="bag folder itself"):
        export_csv(folder, folder)


# -- repair -------------------------------------------------------------------------------------


def long_bag(folder: Path, messages: int = 400) -> None:
    with BagWriter(folder, chunk_size_bytes=2048) as bag:
        bag.add_metadata("buildmpc", {"building": "{}"})
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.add_topic("/plant/weather", "buildmpc_ros/msg/WeatherObservation")
        for k in range(messages):
            bag.write("/clock", serialize(T["rosgraph_msgs/msg/Clock"](clock=stamp(60 * k))), k)
            obs = T["buildmpc_ros/msg/WeatherObservation"](
                header=header(60 * k),
                ambient_temperature_c=float(k),
                global_horizontal_irradiance_w_m2=0.5 * k,
            )
            bag.write("/plant/weather", serialize(obs), k * 10 + 1)


def messages_in_chunks(data: bytes, keep) -> list[tuple[str, int, bytes]]:
    """Reference: messages of the chunks ``keep(index)`` selects, read via the file's index."""
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    out = []
    for index in summary.chunk_indexes:
        if not keep(index):
            continue
        stream = io.BytesIO(
            data[index.chunk_start_offset : index.chunk_start_offset + index.chunk_length]
        )
        stream.seek(9)
        chunk = Chunk.read(ReadDataStream(stream))
        for record in breakup_chunk(chunk):
            if isinstance(record, Message):
                out.append(
                    (summary.channels[record.channel_id].topic, record.log_time, record.data)
                )
    return sorted(out, key=lambda m: m[1])


@pytest.mark.parametrize("where", ["middle of the file", "middle of a chunk"])
def test_repair_recovers_complete_chunks_and_keeps_backup(tmp_path: Path, where: str) -> None:
    folder = tmp_path / "killed"
    long_bag(folder)
    path = folder / "killed_0.mcap"
    intact = path.read_bytes()
    cut = len(intact) // 2
    if where == "middle of a chunk":
        chunks = make_reader(io.BytesIO(intact)).get_summary().chunk_indexes
        chunk = next(c for c in chunks if c.chunk_start_offset + c.chunk_length > cut)
        cut = chunk.chunk_start_offset + chunk.chunk_length // 2
    truncated = intact[:cut]
    path.write_bytes(truncated)
    # A kill leaves the metadata.yaml of the recording's start: topics, no counts.
    expected = messages_in_chunks(intact, lambda c: c.chunk_start_offset + c.chunk_length <= cut)
    assert 100 < len(expected) < 800

    with pytest.raises(BagError, match="repair"):
        BagReader(folder)
    assert path.read_bytes() == truncated  # reading never modifies the input

    report = repair(folder)
    assert report.repaired
    (file_report,) = report.files
    assert file_report.status == "repaired"
    assert file_report.backup == folder / "killed_0.mcap.bak"
    assert file_report.backup.read_bytes() == truncated
    assert file_report.messages == len(expected)
    assert report.messages_per_topic == {
        "/clock": sum(1 for m in expected if m[0] == "/clock"),
        "/plant/weather": sum(1 for m in expected if m[0] == "/plant/weather"),
    }
    assert "killed_0.mcap: repaired" in str(report)

    with BagReader(folder) as bag:
        got = [(topic, t, data) for topic, _, t, data in bag.messages()]
        assert bag.metadata_record("buildmpc") == {"building": "{}"}
    assert got == expected

    with RosbagsReader(folder) as reader:
        assert reader.message_count == len(expected)
        assert {c.topic: c.msgcount for c in reader.connections} == report.messages_per_topic
    with AnyReader([folder], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        decoded = [
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages()
            if c.topic == "/plant/weather"
        ]
    assert [m.ambient_temperature_c for m in decoded] == [float(k) for k in range(len(decoded))]
    information = yaml.safe_load((folder / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert information["message_count"] == len(expected)
    assert (folder / "metadata.yaml.bak").is_file()

    again = repair(folder)
    assert not again.repaired and again.files[0].status == "intact"
    assert not (folder / "killed_0.mcap.bak1").exists()


def test_repair_skips_a_damaged_chunk_and_keeps_the_rest(tmp_path: Path) -> None:
    folder = tmp_path / "damaged"
    long_bag(folder)
    path = folder / "damaged_0.mcap"
    intact = path.read_bytes()
    chunks = make_reader(io.BytesIO(intact)).get_summary().chunk_indexes
    bad = chunks[3]
    expected = messages_in_chunks(intact, lambda c: c.chunk_start_offset != bad.chunk_start_offset)
    data = bytearray(intact)
    middle = bad.chunk_start_offset + bad.chunk_length // 2
    data[middle : middle + 8] = bytes(b ^ 0xFF for b in data[middle : middle + 8])
    path.write_bytes(bytes(data))

    report = repair(folder)
    (file_report,) = report.files
    assert file_report.status == "repaired" and file_report.damaged_chunks == 1
    with BagReader(folder) as bag:
        assert [(topic, t, raw) for topic, _, t, raw in bag.messages()] == expected


def test_repair_of_a_cut_inside_the_first_chunk(tmp_path: Path) -> None:
    folder = tmp_path / "early"
    long_bag(folder, messages=50)
    path = folder / "early_0.mcap"
    data = path.read_bytes()
    reader = make_reader(io.BytesIO(data))
    first = reader.get_summary().chunk_indexes[0]
    path.write_bytes(data[: first.chunk_start_offset + first.chunk_length // 2])
    report = repair(folder)
    assert report.total_messages == 0
    with BagReader(folder) as bag:
        assert bag.message_count == 0
        assert bag.metadata_record("buildmpc") == {"building": "{}"}


def test_repair_leaves_an_intact_bag_alone(tmp_path: Path) -> None:
    folder = tmp_path / "fine"
    long_bag(folder, messages=20)
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}
    report = repair(folder)
    assert not report.repaired
    assert report.messages_per_topic == {"/clock": 20, "/plant/weather": 20}
    after = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}
    assert after == before

    (folder / "metadata.yaml").unlink()
    with pytest.raises(BagError, match="no metadata.yaml"):
        BagReader(folder)
    report = repair(folder)
    assert report.metadata_rewritten and report.files[0].status == "intact"
    with RosbagsReader(folder) as reader:
        assert reader.message_count == 40

    with pytest.raises(BagError, match="not found"):
        repair(tmp_path / "absent")
    (tmp_path / "hollow").mkdir()
    with pytest.raises(BagError, match="no .mcap"):
        repair(tmp_path / "hollow")
