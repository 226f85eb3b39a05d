"""Faults played by the nodes themselves (``faults.scenario_file``): the ROS graph under a
fault scenario gives the same run as the core loop with the same scenario injected, and the
nodes log each fault at onset and end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from buildmpc_ros.bags import topics
from buildmpc_ros.bags.dataset import dataset_from_bag
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import FaultScenario
from buildmpc_ros.core.models.files import load_model
from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.tools.cli import main
from buildmpc_ros.tools.loop import LoopOptions, run_loop

START = "2025-01-10"
DAYS = 1.625
MODEL = Path(__file__).resolve().parents[2] / "bags" / "models" / "armax_apartment.npz"
FAULTS = [
    {"kind": "valve_link_lost", "start": 3, "duration_h": 2},
    {"kind": "sensor_nan", "start": 5, "duration_h": 2, "room": "living"},
    {"kind": "sensor_freeze", "start": 8, "duration_h": 3, "room": "bedroom_1"},
    {"kind": "sensor_drift", "start": 12, "duration_h": 3, "room": "bedroom_2", "rate_k_per_h": 1},
    {"kind": "meter_stopped", "start": 16, "duration_h": 1.5},
    {"kind": "forecast_jump", "start": 19, "duration_h": 2, "offset_k": 5},
    {"kind": "forecast_stopped", "start": 22, "duration_h": 1.5},
    {"kind": "clock_jump_back", "start": 25, "duration_h": 0.5, "seconds": 600},
    {"kind": "sensor_silent", "start": 28, "duration_h": 1, "room": "bedroom_2"},
    {"kind": "blinds_opened", "start": 32, "duration_h": 3, "factor": 3},
    {"kind": "solver_time_limit", "start": 36, "duration_h": 1},
]


@pytest.fixture(scope="module")
def faulted_graph(tmp_path_factory):
    folder = tmp_path_factory.mktemp("faults_graph")
    scenario = folder / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"faults": FAULTS}))
    bag = folder / "bag"
    options = LoopOptions(
        start=START, days=DAYS, controller="mpc", model=MODEL, output=bag, faults=scenario
    )
    result = run_loop(options)
    return bag, result


@pytest.fixture(scope="module")
def faulted_core():
    config = LoopConfig()
    policy = MpcPolicy(config, load_model(MODEL), MpcSettings(max_input_age_s=600.0))
    scenario = FaultScenario.from_dict({"faults": FAULTS})
    return simulate(config, policy, parse_time(START), DAYS, faults=scenario)


def test_graph_under_faults_equals_core_under_faults(faulted_graph, faulted_core):
    bag, _ = faulted_graph
    with BagReader(bag) as reader:
        duty = np.array([m.duty for _, _, m in reader.decoded([topics.DUTY_CYCLES])])
        plans = [m for _, _, m in reader.decoded([topics.MPC_PLAN])]
    np.testing.assert_allclose(duty, faulted_core.duty_commanded, atol=1e-9)
    fallback = [bool(d.get("fallback")) for d in faulted_core.decisions]
    assert [p.fallback for p in plans] == fallback
    reasons = [str(d.get("fallback_reason", "")) for d in faulted_core.decisions]
    assert [p.fallback_reason for p in plans] == reasons
    graph, core = dataset_from_bag(bag), faulted_core.dataset
    np.testing.assert_array_equal(graph.time_s, core.time_s)
    for field in ("temperature_c", "energy_j", "duty", "supply_c", "mode"):
        np.testing.assert_array_equal(getattr(graph, field), getattr(core, field), err_msg=field)


def test_each_fault_shows_where_the_core_says(faulted_graph, faulted_core):
    bag, result = faulted_graph
    record = faulted_core.faults
    assert result.lost_commands == int(record.link_lost.sum()) == 120
    with BagReader(bag) as reader:
        counts = {info.name: info.count for info in reader.topics()}
        forecasts = [m for _, _, m in reader.decoded([topics.WEATHER_FORECAST])]
        jumped = [
            m.ambient_temperature_c[0]
            for _, _, m in reader.decoded([topics.WEATHER_FORECAST])
            if parse_time(START) + 19 * 3600 <= m.start.sec < parse_time(START) + 21 * 3600
        ]
        states = [m for _, _, m in reader.decoded([topics.ROOM_STATES])]
        plans = [m for _, _, m in reader.decoded([topics.MPC_PLAN])]
    steps = round(DAYS * 1440)
    assert counts[topics.HEAT_METER] == steps - 90  # 1.5 h without meter samples
    assert counts["/plant/rooms/living/temperature"] == steps  # NaN readings are published
    assert counts["/plant/rooms/bedroom_2/temperature"] == steps - 60  # silent for an hour
    assert len(forecasts) == round(DAYS * 48) - 3  # three instants without a forecast
    assert len(jumped) == 4
    np.testing.assert_array_equal(
        np.array([s.quality for s in states], dtype=np.uint8), record.quality
    )
    assert (record.quality != 0).any()
    limited = [p.status for p in plans if p.header.stamp.sec - parse_time(START) >= 36 * 3600]
    assert limited[:2] == [3, 3]  # MpcPlan.STATUS_TIME_LIMIT inside the window


def test_onsets_and_recoveries_are_on_the_diagnostics_topic(faulted_graph):
    bag, _ = faulted_graph
    with BagReader(bag) as reader:
        statuses = [
            (s.name, int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else s.level)
            for _, _, m in reader.decoded([topics.DIAGNOSTICS])
            for s in m.status
        ]
    warn, ok = 1, 0
    for name in (
        "plant_simulator: link",
        "plant_simulator: meter",
        "plant_simulator: sensor:living",
        "plant_simulator: blinds",
        "forecast_node: stopped",
        "forecast_node: jump",
        "mpc_node: solver",
    ):
        assert [level for n, level in statuses if n == name] == [warn, ok], name
    fallback = [level for n, level in statuses if n == "mpc_node: fallback"]
    assert len(fallback) >= 8 and fallback[::2] == [warn] * (len(fallback) // 2)


def test_run_refuses_a_scenario_with_a_controller_restart(tmp_path, capsys):
    scenario = tmp_path / "restart.yaml"
    scenario.write_text(
        yaml.safe_dump({"faults": [{"kind": "controller_restart", "start": 1, "duration_h": 0}]})
    )
    code = main(["run", "--days", "1", "--faults", str(scenario), "--output", str(tmp_path / "b")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller_restart is not played by the nodes" in err[0]


def test_the_example_scenario_is_valid_for_the_default_building():
    path = Path(__file__).resolve().parents[2] / "config" / "faults_example.yaml"
    scenario = FaultScenario.from_yaml(path)
    scenario.check(LoopConfig().room_names, parse_time(START))
    assert len(scenario.faults) >= 5


def test_nodes_refuse_an_invalid_scenario_file_naming_the_parameter(ros, tmp_path):
    from buildmpc_ros.nodes.base import ConfigError
    from buildmpc_ros.nodes.forecast_node import ForecastNode
    from buildmpc_ros.nodes.plant_simulator import PlantSimulatorNode

    bad = tmp_path / "bad.yaml"
    bad.write_text(
        yaml.safe_dump({"faults": [{"kind": "earthquake", "start": 1, "duration_h": 1}]})
    )
    with pytest.raises(
        ConfigError, match=r"faults\.scenario_file .*unknown fault kind 'earthquake'"
    ):
        ros.add_node(PlantSimulatorNode, parameters={"faults": {"scenario_file": str(bad)}})
    hours = tmp_path / "hours.yaml"
    hours.write_text(yaml.safe_dump({"faults": [FAULTS[5]]}))
    with pytest.raises(ConfigError, match=r"faults\.run_start is needed"):
        ros.add_node(ForecastNode, parameters={"faults": {"scenario_file": str(hours)}})
