"""plant_simulator in lock step (waits for each command, or counts it lost) and on wall time."""

from __future__ import annotations

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.msg import HeatMeter, ValveStates
from buildmpc_ros.nodes.base import stamp_to_s
from buildmpc_ros.nodes.convert import header
from buildmpc_ros.nodes.plant_simulator import PlantSimulatorNode

ROOMS = LoopConfig().room_names
T0 = 1_736_467_200.0


def test_lock_step_waits_for_the_command_then_counts_it_lost(ros):
    states = ros.collect(topics.VALVE_STATES, ValveStates)
    plant = ros.add_node(
        PlantSimulatorNode,
        use_sim_time=False,
        parameters={"plant": {"command_timeout_s": 0.5, "start_time": "2025-01-10"}},
    )
    ros.wait_for(states, timeout_s=5.0)
    assert stamp_to_s(states.last.header.stamp) == T0
    ros.publish(
        topics.VALVE_COMMAND,
        ValveStates(header=header(T0), room_names=ROOMS, open=[True, False, True]),
    )
    ros.wait_for(states, count=2, timeout_s=5.0)
    assert stamp_to_s(states.last.header.stamp) == T0 + 60
    assert list(states.last.open) == [True, False, True]
    # no command for T0 + 60: after the timeout the plant advances, valves hold
    ros.wait_for(states, count=3, timeout_s=5.0)
    assert plant.lost_commands == 1
    assert list(states.last.open) == [True, False, True]
    # a command for another instant is ignored
    ros.publish(
        topics.VALVE_COMMAND, ValveStates(header=header(T0), room_names=ROOMS, open=[False] * 3)
    )
    ros.assert_silent(states, duration_s=0.2)


def test_wall_time_mode_advances_on_its_own(ros):
    meters = ros.collect(topics.HEAT_METER, HeatMeter)
    ros.add_node(
        PlantSimulatorNode,
        use_sim_time=False,
        parameters={"plant": {"time_mode": "wall", "wall_rate": 1200.0}},
    )
    ros.wait_for(meters, count=6, timeout_s=10.0)
    stamps = [stamp_to_s(m.header.stamp) for m in meters.messages]
    assert all(b - a == 60.0 for a, b in zip(stamps, stamps[1:], strict=False))
    assert all(m.valid for m in meters.messages[1:])
