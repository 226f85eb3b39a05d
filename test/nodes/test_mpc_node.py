"""mpc_node on real topics: the same plan as the core, fallback on stale inputs and on a
solver that hits its time limit, recovery, and a closed loop that keeps the bounds."""

from __future__ import annotations

import numpy as np
import pytest

from buildmpc_ros.bags import topics
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.models.armax import ArmaxModel
from buildmpc_ros.core.models.files import save_model
from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.msg import DutyCycles, MpcPlan
from buildmpc_ros.nodes.bag_recorder import message_class
from buildmpc_ros.nodes.base import RELIABLE_QOS
from buildmpc_ros.nodes.mpc_node import MpcNode
from buildmpc_ros.tools.loop import LoopOptions, run_loop
from buildmpc_ros.tools.report import run_kpis

START = "2025-01-10"


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    config = LoopConfig()
    train = simulate(config, BaselineController(config), parse_time("2024-12-10"), 14).dataset
    model = ArmaxModel(config.room_names, config.step_s)
    model.fit(train)
    path = tmp_path_factory.mktemp("model") / "armax.npz"
    save_model(model, path)
    return path


@pytest.fixture(scope="module")
def mpc_bag(model_file, tmp_path_factory):
    bag = tmp_path_factory.mktemp("mpc") / "run"
    result = run_loop(
        LoopOptions(start=START, days=1.0, controller="mpc", model=model_file, output=bag)
    )
    assert result.lost_commands == 0
    return bag


def test_graph_mpc_equals_core_mpc_and_keeps_comfort(mpc_bag, model_file):
    from buildmpc_ros.bags.dataset import dataset_from_bag
    from buildmpc_ros.core.models.files import load_model

    config = LoopConfig()
    policy = MpcPolicy(config, load_model(model_file), MpcSettings(max_input_age_s=600.0))
    core = simulate(config, policy, parse_time(START), 1.0)
    with BagReader(mpc_bag) as bag:
        duty = np.array([m.duty for _, _, m in bag.decoded([topics.DUTY_CYCLES])])
        plans = [m for _, _, m in bag.decoded([topics.MPC_PLAN])]
    np.testing.assert_allclose(duty, core.duty_commanded, atol=1e-9)
    assert len(plans) == 48
    assert all(0.0 <= d <= 1.0 for row in duty for d in row)
    solved = [p for p in plans if not p.fallback and p.status != MpcPlan.STATUS_SKIPPED]
    assert len(solved) >= 44 and all(p.status == MpcPlan.STATUS_OPTIMAL for p in solved)
    kpis = run_kpis(dataset_from_bag(mpc_bag), config.comfort)
    baseline = run_kpis(
        simulate(config, BaselineController(config), parse_time(START), 1.0).dataset,
        config.comfort,
    )
    assert kpis.total_comfort_violation_kh < baseline.total_comfort_violation_kh


def _replay(ros, bag, skip_forecast_at=None):
    """Publish the bag's controller inputs in order; return the duty and plan answers."""
    inputs = [
        topics.HEAT_METER,
        topics.WEATHER_OBSERVATION,
        topics.WEATHER_FORECAST,
        topics.ROOM_ENERGY,
        topics.ROOM_STATES,
    ]
    with BagReader(bag) as reader:
        types = {info.name: info.type for info in reader.topics()}
        messages = list(reader.messages(inputs))
    duty = ros.collect(topics.DUTY_CYCLES, DutyCycles)
    plans = ros.collect(topics.MPC_PLAN, MpcPlan)
    publishers = {
        name: ros.helper.create_publisher(message_class(types[name]), name, RELIABLE_QOS)
        for name in inputs
    }
    for publisher in publishers.values():
        ros.spin_until(lambda p=publisher: p.get_subscription_count() > 0, 5.0)
    states_pending = False
    for index, (topic, _, log_ns, cdr) in enumerate(messages):
        if not (topic == topics.WEATHER_FORECAST and skip_forecast_at == log_ns * 1e-9):
            publishers[topic].publish(cdr)
            ros.spin_once(0.0)
        states_pending |= topic == topics.ROOM_STATES
        last_of_instant = index + 1 == len(messages) or messages[index + 1][2] > log_ns
        if states_pending and last_of_instant:  # every input of the instant is out
            ros.wait_for(duty, count=len(duty) + 1, timeout_s=10.0)
            states_pending = False
    return duty, plans


def test_fallback_on_a_missing_forecast_then_recovery(ros, mpc_bag, model_file):
    instants = 1_736_467_200.0 + 1800.0 * np.arange(48)
    missing = float(instants[10])
    ros.add_node(
        MpcNode,
        parameters={
            **LoopConfig().to_dict(),
            "mpc": {"model_file": str(model_file), "input_timeout_s": 0.3},
        },
    )
    duty, plans = _replay(ros, mpc_bag, skip_forecast_at=missing)
    ros.spin_until(lambda: len(plans) >= 48, 5.0)
    by_time = {p.header.stamp.sec: p for p in plans.messages}
    assert by_time[int(missing)].fallback
    assert "forecast" in by_time[int(missing)].fallback_reason
    assert not by_time[int(instants[11])].fallback  # recovered on the next good step
    assert all(0.0 <= d <= 1.0 and np.isfinite(d) for m in duty.messages for d in m.duty)


def test_fallback_when_the_solver_hits_its_time_limit(ros, mpc_bag, model_file):
    ros.add_node(
        MpcNode,
        parameters={
            **LoopConfig().to_dict(),
            "mpc": {"model_file": str(model_file), "time_limit_s": 1e-7},
        },
    )
    duty, plans = _replay(ros, mpc_bag)
    ros.spin_until(lambda: len(plans) >= 48, 5.0)
    late = [p for p in plans.messages if p.header.stamp.sec > 1_736_467_200 + 4 * 1800]
    assert late and all(p.fallback for p in late)
    assert all(m.fallback for m in duty.messages[5:])
    assert all(set(m.duty) <= {0.0, 1.0} for m in duty.messages)


def test_a_model_for_other_rooms_is_refused_at_start(ros, tmp_path):
    from buildmpc_ros.nodes.base import ConfigError

    config = LoopConfig()
    train = simulate(config, BaselineController(config), parse_time("2024-12-10"), 3).dataset
    other = train.select(slice(None))
    other.room_names = ["a", "b", "c"]
    other.neighbours = {}
    model = ArmaxModel(["a", "b", "c"], config.step_s, delta=1, tau=3)
    model.fit(other)
    path = tmp_path / "other.npz"
    save_model(model, path)
    with pytest.raises(ConfigError, match="room"):
        ros.add_node(MpcNode, parameters={**config.to_dict(), "mpc": {"model_file": str(path)}})
