"""The closed loop through real ROS topics: deterministic, and equal to the core simulation."""

from __future__ import annotations

import numpy as np
import pytest

from buildmpc_ros.bags.dataset import dataset_from_bag
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools.cli import main

START = "2025-01-10"
DAYS = 0.5


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("loop")
    bags = []
    for name in ("first", "second"):
        bag = folder / name
        code = main(
            [
                "run",
                "--start",
                START,
                "--days",
                str(DAYS),
                "--output",
                str(bag),
                "--no-progress",
                "--json",
                str(folder / f"{name}.json"),
            ]
        )
        assert code == 0
        bags.append(bag)
    return folder, bags


def _messages(bag):
    with BagReader(bag) as reader:
        return sorted((topic, log_ns, bytes(cdr)) for topic, _, log_ns, cdr in reader.messages())


def test_two_runs_with_the_same_seed_record_identical_bags(two_runs):
    _, (first, second) = two_runs
    a, b = _messages(first), _messages(second)
    assert len(a) > 1000
    assert a == b


def test_run_writes_kpis_figure_and_a_complete_bag(two_runs):
    import json

    folder, (first, _) = two_runs
    report = json.loads((folder / "first.json").read_text())
    assert report["lost_commands"] == 0
    assert report["kpis"]["heating_energy_kwh"][0] > 0
    assert (folder / "first.png").stat().st_size > 10_000
    with BagReader(first) as reader:
        counts = {info.name: info.count for info in reader.topics()}
    steps = int(DAYS * DAY_S / 60)
    assert counts["/plant/rooms/bedroom_1/temperature"] == steps
    assert counts["/valves/command"] == steps
    assert counts["/rooms/state"] == steps // 30
    assert counts["/control/duty_cycles"] == steps // 30


def test_graph_equals_core_simulation(two_runs):
    _, (first, _) = two_runs
    config = LoopConfig()
    core = simulate(config, BaselineController(config), parse_time(START), DAYS).dataset
    graph = dataset_from_bag(first)
    np.testing.assert_array_equal(graph.time_s, core.time_s)
    for field in ("temperature_c", "energy_j", "duty", "supply_c", "mode"):
        np.testing.assert_array_equal(getattr(graph, field), getattr(core, field), err_msg=field)
    for field in ("ambient_c", "ghi_w_m2"):  # means summed in another order
        np.testing.assert_allclose(getattr(graph, field), getattr(core, field), rtol=1e-12)
