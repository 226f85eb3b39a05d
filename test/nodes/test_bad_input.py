"""Hostile messages against every subscriber: the node logs and drops, keeps running, and
never publishes NaN or an out-of-range command (property-based, with hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hostile import ROOMS, SETTINGS, T0, floats, names, stamps
from hypothesis import given
from hypothesis import strategies as st
from sensor_msgs.msg import Temperature

from buildmpc_ros.bags import topics
from buildmpc_ros.msg import (
    DutyCycles,
    HeatMeter,
    RoomStates,
    ValveStates,
)
from buildmpc_ros.nodes.base import s_to_stamp
from buildmpc_ros.nodes.convert import header
from buildmpc_ros.nodes.energy_estimator import EnergyEstimatorNode
from buildmpc_ros.nodes.hysteresis_controller import HysteresisControllerNode
from buildmpc_ros.nodes.sensor_node import SensorNode
from buildmpc_ros.nodes.valve_driver import ValveDriverNode

STAMPS = stamps(4e9 - 1)  # beyond int32 seconds: the header stamps overflow


def _valid_states(time_s: float) -> RoomStates:
    return RoomStates(
        header=header(time_s),
        room_names=ROOMS,
        temperature_c=[20.0, 21.0, 22.5],
        last_temperature_c=[20.0, 21.0, 22.5],
        quality=[0, 0, 0],
        sample_count=[30] * 3,
        period_s=1800.0,
    )


@pytest.fixture
def hysteresis(ros):
    ros.add_node(HysteresisControllerNode, parameters={"hysteresis": {"mode": "heating"}})
    return ros, ros.collect(topics.DUTY_CYCLES, DutyCycles)


@SETTINGS
@given(rooms=names, temperatures=st.lists(floats, max_size=8), stamp=STAMPS, big=st.booleans())
def test_hysteresis_survives_hostile_room_states(hysteresis, rooms, temperatures, stamp, big):
    ros, duty = hysteresis
    if big:
        temperatures = [21.0] * 100_000
    message = RoomStates(
        header=header(stamp),
        room_names=rooms,
        temperature_c=temperatures,
        quality=[0] * len(temperatures),
    )
    ros.publish(topics.ROOM_STATES, message)
    before = len(duty)
    ros.publish(topics.ROOM_STATES, _valid_states(T0))
    ros.wait_for(duty, count=before + 1, timeout_s=5.0)
    for answer in duty.messages:
        assert list(answer.room_names) == ROOMS
        assert all(d in (0.0, 1.0) for d in answer.duty)
    duty.messages.clear()


@pytest.fixture
def valve_driver(ros):
    ros.add_node(ValveDriverNode)
    return ros, ros.collect(topics.VALVE_COMMAND, ValveStates)


@SETTINGS
@given(rooms=names, values=st.lists(floats, max_size=8), stamp=STAMPS)
def test_valve_driver_survives_hostile_duty_cycles(valve_driver, rooms, values, stamp):
    ros, commands = valve_driver
    ros.publish(
        topics.DUTY_CYCLES,
        DutyCycles(header=header(stamp), room_names=rooms, duty=values, period_s=1800.0),
    )
    tick = T0 + 60.0  # not a control instant: the driver answers at once
    ros.publish(
        topics.VALVE_STATES, ValveStates(header=header(tick), room_names=ROOMS, open=[False] * 3)
    )
    answer = ros.wait_for(commands, count=len(commands) + 1, timeout_s=5.0)
    assert list(answer.room_names) == ROOMS and len(answer.open) == 3


@pytest.fixture
def estimator(ros):
    ros.add_node(EnergyEstimatorNode)
    return ros, ros.collect(topics.ROOM_ENERGY, __import__("buildmpc_ros.msg").msg.RoomEnergy)


@SETTINGS
@given(
    power=floats,
    period=floats,
    rooms=names,
    states=st.lists(st.booleans(), max_size=8),
    stamp=STAMPS,
)
def test_estimator_survives_hostile_meter_and_valves(
    estimator, power, period, rooms, states, stamp
):
    ros, energy = estimator
    ros.publish(
        topics.HEAT_METER,
        HeatMeter(header=header(stamp), thermal_power_w=power, period_s=period, valid=True, mode=1),
    )
    ros.publish(
        topics.VALVE_STATES, ValveStates(header=header(stamp), room_names=rooms, open=states)
    )
    ros.spin_until(lambda: False, 0.02)
    for message in energy.messages:
        assert all(np.isfinite(message.energy_j)), message


@pytest.fixture
def sensor(ros):
    ros.add_node(SensorNode, parameters={"sensor": {"completion_timeout_s": 0.05}})
    return ros, ros.collect(topics.ROOM_STATES, RoomStates)


@SETTINGS
@given(value=floats, stamp=STAMPS, frame=st.text(max_size=5))
def test_sensor_survives_hostile_readings(sensor, value, stamp, frame):
    ros, states = sensor
    topic = topics.room_temperature_topic(ROOMS[0])
    ros.publish(topic, Temperature(header=header(stamp, frame), temperature=value))
    ros.spin_until(lambda: False, 0.1)
    for message in states.messages:
        quality = np.array(message.quality)
        temperature = np.array(message.temperature_c)
        assert np.all(np.isfinite(temperature[quality == 0]))
        assert np.all(
            (temperature[np.isfinite(temperature)] > -10)
            & (temperature[np.isfinite(temperature)] < 50)
        )


def test_sensor_flags_and_recovers(ros):
    """NaN, out-of-range and silent rooms are flagged; valid readings are averaged."""
    ros.add_node(SensorNode, parameters={"sensor": {"completion_timeout_s": 0.1}})
    states = ros.collect(topics.ROOM_STATES, RoomStates)
    values = {ROOMS[0]: 21.0, ROOMS[1]: math.nan, ROOMS[2]: 99.0}
    for room, value in values.items():
        ros.publish(
            topics.room_temperature_topic(room),
            Temperature(header=header(T0, room), temperature=value),
        )
    message = ros.wait_for(states, timeout_s=5.0)
    assert message.temperature_c[0] == 21.0 and message.quality[0] == RoomStates.QUALITY_OK
    assert message.quality[1] in (RoomStates.QUALITY_INVALID, RoomStates.QUALITY_MISSING)
    assert message.quality[2] in (RoomStates.QUALITY_OUT_OF_RANGE, RoomStates.QUALITY_MISSING)
    # one room goes silent: the step still closes, that room is flagged
    for room in ROOMS[:2]:
        ros.publish(
            topics.room_temperature_topic(room),
            Temperature(header=header(T0 + 1800, room), temperature=21.5),
        )
    message = ros.wait_for(states, count=2, timeout_s=5.0)
    assert message.header.stamp == s_to_stamp(T0 + 1800)
    assert message.quality[2] != RoomStates.QUALITY_OK
