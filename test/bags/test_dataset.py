"""Tests of the training-set extraction from bags, aligned on the control step."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from bag_messages import T, header, serialize, stamp

from buildmpc_ros.bags.dataset import dataset_from_bag, load_dataset_csv, save_dataset_csv
from buildmpc_ros.bags.metadata import BagError
from buildmpc_ros.bags.writer import BagWriter
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_OFF

ROOMS = ["bedroom_1", "living"]
STEP = 1800
T0 = 1_700_000_000
K = 8
BUILDING = {
    "neighbours": {"bedroom_1": ["living"], "living": ["bedroom_1"]},
    "latitude_deg": 47.4,
    "longitude_deg": 8.5,
    "altitude_m": 430.0,
    "windows": [],  # other keys of the building description are ignored
}


def t(k: int) -> int:
    return T0 + STEP * k


def ambient_at(s: int) -> float:
    return 2.0 + 1e-3 * (s - T0)


def ghi_at(s: int) -> float:
    return 100.0 + 0.01 * (s - T0)


def temperature(k: int, i: int) -> float:
    return 20.0 + 0.1 * k + i


Entry = tuple[int, str, str, bytes]


def entry(log_s: int, topic: str, msg, offset_ns: int = 0) -> Entry:
    """(log time ns, topic, type, cdr) of one message logged ``offset_ns`` after ``log_s``."""
    return (log_s * 10**9 + offset_ns, topic, msg.__msgtype__, serialize(msg))


def state_messages() -> list[Entry]:
    """Room states at t_k, except k = 3 (a gap); at k = 5 bedroom_1 is absent."""
    out = []
    for k in range(K):
        if k == 3:
            continue
        rooms = ["living"] if k == 5 else ROOMS
        values = [temperature(k, ROOMS.index(r)) for r in rooms]
        msg = T["buildmpc_ros/msg/RoomStates"](
            header=header(t(k)),
            room_names=rooms,
            temperature_c=np.asarray(values),
            last_temperature_c=np.asarray(values),
            quality=np.zeros(len(rooms), dtype=np.uint8),
            sample_count=np.full(len(rooms), 30, dtype=np.uint32),
            period_s=float(STEP),
        )
        out.append(entry(t(k), "/rooms/state", msg, offset_ns=2))
    return out


def weather_messages() -> list[Entry]:
    """Weather every minute, except in (t_5, t_7]."""
    out = []
    for s in range(t(0) - STEP + 60, t(K - 1) + 1, 60):
        if t(5) < s <= t(7):
            continue
        msg = T["buildmpc_ros/msg/WeatherObservation"](
            header=header(s),
            ambient_temperature_c=ambient_at(s),
            global_horizontal_irradiance_w_m2=ghi_at(s),
        )
        out.append(entry(s, "/plant/weather", msg))
    return out


def forecast_messages() -> list[Entry]:
    """Forecasts issued at t_k, first period [t_k, t_k + Δt); none at t_6; t_5 reissued."""
    out = []
    for k, issue_offset, first in [(k, 0, 100.0 + k) for k in range(K) if k != 6] + [(5, 5, -9.0)]:
        msg = T["buildmpc_ros/msg/WeatherForecast"](
            header=header(t(k) + issue_offset),
            start=stamp(t(k)),
            step_s=float(STEP),
            ambient_temperature_c=np.array([first, 50.0]),
            global_horizontal_irradiance_w_m2=np.array([first + 100.0, 60.0]),
            source="file",
            error_model="none",
        )
        out.append(entry(t(k) + issue_offset, "/weather/forecast", msg, offset_ns=3))
    return out


def energy_messages() -> list[Entry]:
    """Energy over [t_k, t_k + Δt), published at its end; none for k = 2, invalid at k = 4,
    rooms listed in reverse order, and the start of k = 1 off by 2 ms."""
    out = []
    for k in range(K):
        if k == 2:
            continue
        off_ns = 2_000_000 if k == 1 else 0
        msg = T["buildmpc_ros/msg/RoomEnergy"](
            header=header(t(k + 1)),
            period_start=stamp(t(k), off_ns),
            period_s=float(STEP),
            room_names=ROOMS[::-1],
            energy_j=np.array([-500.0 * k, 1000.0 * k]),
            mean_power_w=np.array([-500.0 * k, 1000.0 * k]) / STEP,
            valve_duty=np.array([0.05 * k, 0.1 * k]),
            supply_temperature_c=30.0 + k,
            mode=MODE_COOLING if k == 4 else MODE_HEATING,
            metered_energy_j=500.0 * k,
            unallocated_energy_j=0.0,
            valid=k != 4,
        )
        out.append(entry(t(k + 1), "/rooms/energy", msg, offset_ns=4))
    return out


def synthetic_messages() -> list[Entry]:
    """(log time ns, topic, type, cdr) of a small run with known values and holes."""
    return sorted(state_messages() + weather_messages() + forecast_messages() + energy_messages())


def write(folder: Path, messages, building: dict | None = BUILDING) -> Path:
    with BagWriter(folder) as bag:
        if building is not None:
            bag.add_metadata("buildmpc", {"building": json.dumps(building), "config": "{}"})
        for _, topic, type_name, _ in messages:
            bag.add_topic(topic, type_name)
        for log_ns, topic, _, data in messages:
            bag.write(topic, data, log_ns)
    return folder


def expected_rows() -> dict[str, np.ndarray]:
    """The data set by hand, row by row, from the definitions in the module docstring."""
    ks = [k for k in range(K) if k != 3]
    exp = {
        "time_s": np.array([float(t(k)) for k in ks]),
        "temperature_c": np.array([[temperature(k, 0), temperature(k, 1)] for k in ks]),
        "ambient_c": [],
        "ghi_w_m2": [],
        "energy_j": [],
        "duty": [],
        "supply_c": [],
        "mode": [],
    }
    exp["temperature_c"][ks.index(5), 0] = np.nan
    for k in ks:
        if k <= 5:  # 30 samples at t - 1800 + 60 j, j = 1..30: their mean time is t - 870
            exp["ambient_c"].append(ambient_at(t(k) - 870))
            exp["ghi_w_m2"].append(ghi_at(t(k) - 870))
        elif k == 6:  # no observation: the reissued forecast of t_5, first sample
            exp["ambient_c"].append(-9.0)
            exp["ghi_w_m2"].append(91.0)
        else:  # neither observation nor forecast of t_6
            exp["ambient_c"].append(np.nan)
            exp["ghi_w_m2"].append(np.nan)
        if k == 2:
            exp["energy_j"].append([np.nan, np.nan])
            exp["duty"].append([np.nan, np.nan])
            exp["supply_c"].append(np.nan)
            exp["mode"].append(MODE_OFF)
        elif k == 4:
            exp["energy_j"].append([np.nan, np.nan])
            exp["duty"].append([np.nan, np.nan])
            exp["supply_c"].append(np.nan)
            exp["mode"].append(MODE_COOLING)
        else:
            exp["energy_j"].append([1000.0 * k, -500.0 * k])
            exp["duty"].append([0.1 * k, 0.05 * k])
            exp["supply_c"].append(30.0 + k)
            exp["mode"].append(MODE_HEATING)
    return {name: np.asarray(value) for name, value in exp.items()}


def assert_dataset(dataset, expected) -> None:
    assert dataset.room_names == ROOMS
    assert dataset.step_s == STEP
    for name, value in expected.items():
        np.testing.assert_allclose(getattr(dataset, name), value, rtol=0, atol=1e-9, err_msg=name)
    assert dataset.mode.dtype == np.int64


def test_alignment_with_gaps_and_fallbacks(tmp_path: Path) -> None:
    folder = write(tmp_path / "run", synthetic_messages())
    dataset = dataset_from_bag(folder)
    assert_dataset(dataset, expected_rows())
    assert dataset.neighbours == BUILDING["neighbours"]
    assert (dataset.latitude_deg, dataset.longitude_deg, dataset.altitude_m) == (47.4, 8.5, 430.0)


def test_several_bags_concatenate_in_time_order(tmp_path: Path) -> None:
    messages = synthetic_messages()
    split = t(4) * 10**9
    early = write(tmp_path / "early", [m for m in messages if m[0] < split])
    late = write(tmp_path / "late", [m for m in messages if m[0] >= split])
    dataset = dataset_from_bag([late, early])  # order of the arguments does not matter
    assert_dataset(dataset, expected_rows())

    other = dict(BUILDING, latitude_deg=40.0)
    moved = write(tmp_path / "moved", [m for m in messages if m[0] >= split], building=other)
    with pytest.raises(ValueError, match="different buildings"):
        dataset_from_bag([early, moved])


def test_building_description_is_required_or_given(tmp_path: Path) -> None:
    folder = write(tmp_path / "anonymous", synthetic_messages(), building=None)
    with pytest.raises(ValueError, match="no building description"):
        dataset_from_bag(folder)
    site = {"neighbours": {}, "latitude_deg": 45.0, "longitude_deg": 8.0, "altitude_m": 250.0}
    dataset = dataset_from_bag(folder, building=site, step_s=STEP)
    assert dataset.neighbours == {} and dataset.latitude_deg == 45.0
    with pytest.raises(ValueError, match="lacks key 'altitude_m'"):
        dataset_from_bag(folder, building={"neighbours": {}, "latitude_deg": 1, "longitude_deg": 2})

    only_clock = tmp_path / "clock_only"
    with BagWriter(only_clock) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    with pytest.raises(BagError, match="no /rooms/state"):
        dataset_from_bag(only_clock, building=site)


def test_dataset_csv_round_trip(tmp_path: Path) -> None:
    dataset = dataset_from_bag(write(tmp_path / "run", synthetic_messages()))
    path = save_dataset_csv(dataset, tmp_path / "train.csv")
    first, columns = path.read_text().splitlines()[:2]
    assert first.startswith("# buildmpc-dataset {")
    assert columns.split(",")[:6] == [
        "time_s",
        "ambient_c",
        "ghi_w_m2",
        "supply_c",
        "mode",
        "temperature_c[bedroom_1]",
    ]
    loaded = load_dataset_csv(path)
    assert loaded.room_names == dataset.room_names and loaded.step_s == dataset.step_s
    assert loaded.neighbours == dataset.neighbours
    assert loaded.altitude_m == dataset.altitude_m
    for name in dataset.ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(dataset, name), err_msg=name)

    (tmp_path / "plain.csv").write_text("time_s\n1\n")
    with pytest.raises(ValueError, match="not a buildmpc dataset"):
        load_dataset_csv(tmp_path / "plain.csv")
    lines = path.read_text().splitlines()
    lines[1] = lines[1].replace("duty[living]", "duty[kitchen]")
    (tmp_path / "renamed.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match="columns"):
        load_dataset_csv(tmp_path / "renamed.csv")
    with pytest.raises(ValueError, match="not found"):
        load_dataset_csv(tmp_path / "absent.csv")
