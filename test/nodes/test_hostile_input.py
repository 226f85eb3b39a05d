"""Hostile messages against the subscribers of mpc_node, plant_simulator and forecast_node: the
node logs and drops, keeps running, and never publishes NaN or an out-of-range value
(property-based, with hypothesis); and a flood of them leaves the nodes' buffers bounded
(mpc_node, plant_simulator, energy_estimator, sensor_node), far-future stamps included."""

from __future__ import annotations

import gc
import math
import tracemalloc
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from hostile import FAR_FUTURE, ROOMS, SETTINGS, T0, floats, names, stamps
from hypothesis import given
from hypothesis import strategies as st
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Temperature

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.units import HOUR_S
from buildmpc_ros.msg import (
    DutyCycles,
    HeatMeter,
    MpcPlan,
    RoomEnergy,
    RoomStates,
    ValveStates,
    WeatherForecast,
    WeatherObservation,
)
from buildmpc_ros.nodes.base import s_to_stamp, stamp_to_s
from buildmpc_ros.nodes.convert import header
from buildmpc_ros.nodes.energy_estimator import EnergyEstimatorNode
from buildmpc_ros.nodes.forecast_node import ForecastNode
from buildmpc_ros.nodes.mpc_node import MpcNode
from buildmpc_ros.nodes.plant_simulator import PlantSimulatorNode
from buildmpc_ros.nodes.sensor_node import SensorNode

CONFIG = LoopConfig()
STEP_S = CONFIG.step_s
HORIZON = CONFIG.horizon_steps
BIG = 100_000
STAMPS = stamps(FAR_FUTURE, 2**31 - 1.0)
MODEL = Path(__file__).resolve().parents[2] / "bags" / "models" / "armax_apartment.npz"
#: Finite but extreme values, for messages that get past the shape checks.
extremes = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64),
    st.sampled_from([1e308, -1e308, 5e-324, 0.0]),
)


class Received:
    """Counts the messages that a node's subscription has handled (wraps its callback)."""

    def __init__(self, node, callback=None, *, topic: str | None = None) -> None:
        (self.subscription,) = [
            s
            for s in node.subscriptions
            if (s.callback == callback if topic is None else s.topic_name == topic)
        ]
        self.count = 0
        handler = self.subscription.callback

        def counted(message) -> None:
            handler(message)
            self.count += 1

        self.subscription.callback = counted


def _deliver(ros, items: list[tuple[str, object]], received: dict[str, Received]) -> None:
    """Publish ``(topic, message)`` items in batches, each handled before the next is sent."""
    batch = 40
    for start in range(0, len(items), batch):
        targets = {topic: r.count for topic, r in received.items()}
        for topic, message in items[start : start + batch]:
            ros.publish(topic, message)
            targets[topic] += 1
        done = ros.spin_until(
            lambda t=targets: all(received[k].count >= n for k, n in t.items()), 30.0
        )
        assert done, {k: (received[k].count, n) for k, n in targets.items()}


def _sizes(**containers) -> dict[str, int]:
    """Number of entries of each container; nested lists (per room) are summed."""
    sizes = {}
    for name, container in containers.items():
        if isinstance(container, list) and container and isinstance(container[0], list):
            sizes[name] = sum(len(part) for part in container)
        else:
            sizes[name] = len(container)
    return sizes


def _container_sizes(*objects) -> dict[str, int]:
    """Entries of every list, tuple, dict, set, deque or array attribute of ``objects``."""
    sizes = {}
    for obj in objects:
        for name, value in vars(obj).items():
            key = f"{type(obj).__name__}.{name}"
            if isinstance(value, list | tuple | dict | set | deque):
                sizes[key] = len(value)
            elif isinstance(value, np.ndarray):
                sizes[key] = value.size
    return sizes


def _traced_bytes() -> int:
    gc.collect()
    return tracemalloc.get_traced_memory()[0]


# -- mpc_node -----------------------------------------------------------------------------


class MpcRig:
    """mpc_node fed valid inputs one control instant after the other."""

    def __init__(self, ros) -> None:
        self.ros = ros
        self.node = ros.add_node(
            MpcNode,
            parameters={
                **CONFIG.to_dict(),
                "mpc": {"model_file": str(MODEL), "input_timeout_s": 0.2},
            },
        )
        self.duty = ros.collect(topics.DUTY_CYCLES, DutyCycles)
        self.plans = ros.collect(topics.MPC_PLAN, MpcPlan)
        node = self.node
        self.received = {
            topics.ROOM_STATES: Received(node, node.on_states),
            topics.ROOM_ENERGY: Received(node, node.on_energy),
            topics.WEATHER_FORECAST: Received(node, node.on_forecast),
            topics.WEATHER_OBSERVATION: Received(node, node.on_weather),
        }
        self.instant = T0

    @property
    def next_instant(self) -> float:
        return self.instant + STEP_S

    def publish(self, items: list[tuple[str, object]]) -> None:
        _deliver(self.ros, items, {t: self.received[t] for t, _ in items})

    def step(self, hostile: tuple[str, object] | None = None, replace: bool = False) -> DutyCycles:
        """The inputs of the next control instant, ``hostile`` first (in place of the valid
        message of its topic if ``replace``); returns the duty cycles for that instant."""
        self.instant += STEP_S
        t = self.instant
        self.ros.publish(topics.CLOCK, Clock(clock=s_to_stamp(t)))
        items = valid_inputs(t)
        if hostile is not None:
            if replace:
                items = [item for item in items if item[0] != hostile[0]]
            items.insert(0, hostile)
        self.publish(items)
        stamp = s_to_stamp(t)
        if not self.ros.spin_until(
            lambda: any(m.header.stamp == stamp for m in self.duty.messages), 5.0
        ):
            raise TimeoutError(f"no duty cycles for {t}")
        self.check_outputs()
        return next(m for m in self.duty.messages if m.header.stamp == stamp)

    def check_outputs(self) -> None:
        for message in self.duty.messages:
            assert list(message.room_names) == ROOMS
            duty = np.array(message.duty)
            assert duty.shape == (len(ROOMS),)
            assert np.all(np.isfinite(duty)) and np.all((duty >= 0.0) & (duty <= 1.0)), duty
        for plan in self.plans.messages:
            if plan.status in (MpcPlan.STATUS_OPTIMAL, MpcPlan.STATUS_INACCURATE):
                planned = np.array(plan.planned_duty)
                assert planned.shape == (HORIZON * len(ROOMS),)
                assert np.all(np.isfinite(planned))
                assert np.all((planned > -1e-6) & (planned < 1.0 + 1e-6)), planned
                assert np.all(np.isfinite(plan.predicted_temperature_c))


def valid_inputs(t: float) -> list[tuple[str, object]]:
    """Weather, forecast, energy and room states of control instant ``t``, as the graph sends."""
    hours = (t - T0) / HOUR_S
    ambient = 3.0 + 4.0 * math.sin(2 * math.pi * hours / 24.0)
    return [
        (
            topics.WEATHER_OBSERVATION,
            WeatherObservation(
                header=header(t),
                ambient_temperature_c=ambient,
                global_horizontal_irradiance_w_m2=0.0,
            ),
        ),
        (
            topics.WEATHER_FORECAST,
            WeatherForecast(
                header=header(t),
                start=s_to_stamp(t),
                step_s=STEP_S,
                ambient_temperature_c=[ambient] * HORIZON,
                global_horizontal_irradiance_w_m2=[0.0] * HORIZON,
            ),
        ),
        (
            topics.ROOM_ENERGY,
            RoomEnergy(
                header=header(t),
                period_start=s_to_stamp(t - STEP_S),
                period_s=STEP_S,
                room_names=ROOMS,
                energy_j=[1.5e6, 1.0e6, 2.0e6],
                mean_power_w=[1.5e6 / STEP_S, 1.0e6 / STEP_S, 2.0e6 / STEP_S],
                valve_duty=[0.5, 0.3, 0.6],
                supply_temperature_c=35.0,
                mode=HeatMeter.MODE_HEATING,
                valid=True,
            ),
        ),
        (
            topics.ROOM_STATES,
            RoomStates(
                header=header(t),
                room_names=ROOMS,
                temperature_c=[20.6, 20.9, 21.2],
                last_temperature_c=[20.6, 20.9, 21.2],
                quality=[0, 0, 0],
                sample_count=[30] * 3,
                period_s=STEP_S,
            ),
        ),
    ]


@pytest.fixture
def mpc(ros):
    rig = MpcRig(ros)
    for _ in range(6):  # enough history for the model's lags
        rig.step()
    return rig


def test_mpc_solves_on_the_valid_inputs(mpc):
    """The reference for the tests below: on these inputs the MPC plans, no fallback."""
    answer = mpc.step()
    assert not answer.fallback
    assert mpc.plans.messages[-1].status == MpcPlan.STATUS_OPTIMAL


@SETTINGS
@given(
    rooms=names,
    temperatures=st.lists(floats, max_size=8),
    quality=st.integers(0, 4),
    fits=st.booleans(),
    permutation=st.permutations(ROOMS),
    values=st.lists(floats, min_size=3, max_size=3),
    stamp=st.one_of(st.none(), STAMPS),
    big=st.booleans(),
)
def test_mpc_survives_hostile_room_states(
    mpc, rooms, temperatures, quality, fits, permutation, values, stamp, big
):
    if fits:  # past the shape checks: the values and the stamp are what is hostile
        rooms, temperatures, quality = permutation, values, 3
    elif big:
        temperatures = [21.0] * BIG
    message = RoomStates(
        header=header(mpc.instant if stamp is None else stamp),  # None: rewrite the last step
        room_names=rooms,
        temperature_c=temperatures,
        quality=[0] * quality,
    )
    mpc.step((topics.ROOM_STATES, message))


@SETTINGS
@given(
    rooms=names,
    energy=st.lists(floats, max_size=4),
    duty=st.lists(floats, max_size=4),
    fits=st.booleans(),
    permutation=st.permutations(ROOMS),
    finite=st.lists(extremes, min_size=3, max_size=3),
    supply=floats,
    mode=st.one_of(st.integers(0, 255), st.sampled_from([3, 255])),
    stamp=st.one_of(st.none(), STAMPS),
    start=st.one_of(st.none(), STAMPS),
    valid=st.booleans(),
    replace=st.booleans(),
    big=st.booleans(),
)
def test_mpc_survives_hostile_room_energy(
    mpc,
    rooms,
    energy,
    duty,
    fits,
    permutation,
    finite,
    supply,
    mode,
    stamp,
    start,
    valid,
    replace,
    big,
):
    now = mpc.next_instant
    if fits:
        rooms, energy, duty = permutation, finite, (duty + [0.5] * 3)[:3]
    elif big:
        energy = duty = [1.0] * BIG
    message = RoomEnergy(
        header=header(now if stamp is None else stamp),  # None: the instant being decided
        period_start=s_to_stamp(now - STEP_S if start is None else start),
        period_s=STEP_S,
        room_names=rooms,
        energy_j=energy,
        valve_duty=duty,
        supply_temperature_c=supply,
        mode=mode,
        valid=valid,
    )
    mpc.step((topics.ROOM_ENERGY, message), replace)


@SETTINGS
@given(
    ambient=st.lists(floats, max_size=HORIZON + 2),
    ghi=st.lists(floats, max_size=HORIZON + 2),
    fill=st.one_of(st.none(), floats),
    step=st.sampled_from([STEP_S, STEP_S, 0.0, -STEP_S, 60.0, math.nan, math.inf]),
    start=st.one_of(st.none(), STAMPS),
    replace=st.booleans(),
    big=st.booleans(),
)
def test_mpc_survives_hostile_forecasts(mpc, ambient, ghi, fill, step, start, replace, big):
    if fill is not None:  # the right length: the values and the stamp are what is hostile
        ambient = ghi = [fill] * (BIG if big else HORIZON)
    start = mpc.next_instant if start is None else start
    message = WeatherForecast(
        header=header(start),
        start=s_to_stamp(start),
        step_s=step,
        ambient_temperature_c=ambient,
        global_horizontal_irradiance_w_m2=ghi,
    )
    mpc.step((topics.WEATHER_FORECAST, message), replace)


@SETTINGS
@given(ambient=floats, ghi=floats, stamp=st.one_of(st.none(), STAMPS), replace=st.booleans())
def test_mpc_survives_hostile_weather(mpc, ambient, ghi, stamp, replace):
    message = WeatherObservation(
        header=header(mpc.next_instant if stamp is None else stamp),
        ambient_temperature_c=ambient,
        global_horizontal_irradiance_w_m2=ghi,
    )
    mpc.step((topics.WEATHER_OBSERVATION, message), replace)


def _mpc_input(kind: int, i: int, stamp: float) -> tuple[str, object]:
    """Hostile input number ``i`` of one of four kinds, stamped ``stamp``; large or for an
    unknown room now and then, otherwise well formed."""
    size = BIG if i % 400 == kind else None
    if kind == 0:
        message = WeatherObservation(
            header=header(stamp), ambient_temperature_c=5.0, global_horizontal_irradiance_w_m2=0.0
        )
        return topics.WEATHER_OBSERVATION, message
    if kind == 1:
        message = WeatherForecast(
            header=header(stamp),
            start=s_to_stamp(stamp),
            step_s=STEP_S,
            ambient_temperature_c=[5.0] * (size or HORIZON),
            global_horizontal_irradiance_w_m2=[0.0] * (size or HORIZON),
        )
        return topics.WEATHER_FORECAST, message
    rooms = ["attic", *ROOMS[1:]] if i % 10 == kind else ROOMS
    if kind == 2:
        message = RoomEnergy(
            header=header(stamp),
            period_start=s_to_stamp(stamp - STEP_S),
            period_s=STEP_S,
            room_names=rooms,
            energy_j=[1e6] * (size or 3),
            valve_duty=[0.5] * (size or 3),
            supply_temperature_c=35.0,
            mode=HeatMeter.MODE_HEATING,
            valid=True,
        )
        return topics.ROOM_ENERGY, message
    temperatures = [21.0] * (size or 3)
    message = RoomStates(
        header=header(stamp),
        room_names=rooms,
        temperature_c=temperatures,
        quality=[0] * len(temperatures),
    )
    return topics.ROOM_STATES, message


def _mpc_flood(count: int, now: float) -> list[tuple[str, object]]:
    """``count`` hostile inputs, each with a stamp of its own."""
    items = []
    for i in range(count):
        kind = i % 4
        if kind == 0:  # weather beyond every row, or behind them all
            stamp = FAR_FUTURE + 1e8 + STEP_S * i if i % 8 else 1e9 - STEP_S * i
        else:  # a control step apart: down and up from the far future, down from the far past
            stamp = (FAR_FUTURE - STEP_S * i, FAR_FUTURE + STEP_S * i, 1e9 - STEP_S * i)[i % 3]
        items.append(_mpc_input(kind, i, stamp))
    # then forecasts and energy estimates within the hour before the clock, off the control
    # instants, each one earlier than the one before
    items += [_mpc_input(1 + i % 2, i, now - 0.5 * i) for i in range(count // 4)]
    return items


def test_mpc_buffers_stay_bounded_under_a_flood(mpc):
    node = mpc.node
    mpc.publish(_mpc_flood(3000, mpc.instant))
    sizes = _sizes(
        forecasts=node._forecasts,
        energy=node._energy,
        history_rows=node.history._rows,
        history_weather=node.history._weather,
    )
    rows = node.history.max_rows + 1
    assert sizes["history_rows"] <= rows, sizes
    assert sizes["history_weather"] <= rows + 2, sizes
    assert sizes["forecasts"] <= 16 and sizes["energy"] <= 16, sizes
    # and the controller goes on: duty cycles for the next instants, back to planning
    answers = [mpc.step() for _ in range(node.policy.history_rows + 2)]
    assert not answers[-1].fallback


# -- plant_simulator ----------------------------------------------------------------------


class PlantRig:
    """plant_simulator in lock step, answered with valid commands."""

    def __init__(self, ros) -> None:
        self.ros = ros
        self.states = ros.collect(topics.VALVE_STATES, ValveStates)
        self.meters = ros.collect(topics.HEAT_METER, HeatMeter)
        self.weather = ros.collect(topics.WEATHER_OBSERVATION, WeatherObservation)
        self.node = ros.add_node(
            PlantSimulatorNode,
            use_sim_time=False,
            parameters={"plant": {"command_timeout_s": 600.0, "start_time": "2025-01-10"}},
        )
        self.received = {topics.VALVE_COMMAND: Received(self.node, self.node.on_command)}
        ros.wait_for(self.states, timeout_s=5.0)
        self.pattern = 0

    def hostile(self, messages: list[ValveStates]) -> None:
        _deliver(self.ros, [(topics.VALVE_COMMAND, m) for m in messages], self.received)

    def step(self) -> ValveStates:
        """The command for the plant's current step; returns the states of the next one."""
        now = self.node.time_s
        self.pattern += 1
        valves = [bool(self.pattern >> i & 1) for i in range(len(ROOMS))]
        self.hostile([ValveStates(header=header(now), room_names=ROOMS, open=valves)])
        stamp = s_to_stamp(now + CONFIG.raw_step_s)
        if not self.ros.spin_until(
            lambda: any(m.header.stamp == stamp for m in self.states.messages), 5.0
        ):
            raise TimeoutError(f"the plant did not advance from {now}")
        self.check_outputs()
        answer = next(m for m in self.states.messages if m.header.stamp == stamp)
        assert list(answer.open) == valves
        assert self.node.lost_commands == 0
        return answer

    def check_outputs(self) -> None:
        STAMPS = [stamp_to_s(m.header.stamp) for m in self.states.messages]
        assert all(b - a == CONFIG.raw_step_s for a, b in zip(STAMPS, STAMPS[1:], strict=False))
        for message in self.states.messages:
            assert list(message.room_names) == ROOMS and len(message.open) == len(ROOMS)
        for meter in self.meters.messages[1:]:
            values = [meter.thermal_power_w, meter.supply_temperature_c, meter.mass_flow_kg_s]
            assert meter.valid and all(map(math.isfinite, values)), meter
        for weather in self.weather.messages:
            assert math.isfinite(weather.ambient_temperature_c)
            assert math.isfinite(weather.global_horizontal_irradiance_w_m2)


@pytest.fixture
def plant(ros):
    return PlantRig(ros)


@SETTINGS
@given(
    rooms=st.one_of(names, st.permutations(ROOMS)),
    states=st.lists(st.booleans(), max_size=8),
    stamp=st.one_of(STAMPS, st.just(T0 + 30.0)),
    big=st.booleans(),
)
def test_plant_survives_hostile_commands(plant, rooms, states, stamp, big):
    if big:
        states = [True] * BIG
    plant.hostile([ValveStates(header=header(stamp), room_names=rooms, open=states)])
    plant.step()


def _plant_flood(first: int, count: int, now: float) -> list[ValveStates]:
    """Commands ``first`` to ``first + count`` of a flood that never fits the plant's step."""
    messages = []
    for i in range(first, first + count):
        kind = i % 4
        if kind == 0:  # the right rooms, for an instant that is not the plant's
            stamp = FAR_FUTURE - 60.0 * i if i % 8 else now - 60.0 * (i + 1)
            messages.append(ValveStates(header=header(stamp), room_names=ROOMS, open=[True] * 3))
        elif kind == 1:  # unknown rooms
            rooms = [f"room_{i}", *ROOMS[1:]]
            messages.append(ValveStates(header=header(now), room_names=rooms, open=[True] * 3))
        elif kind == 2:  # wrong length, large now and then
            size = BIG if i % 500 == 2 else (0, 1, 2, 4, 5)[i % 5]
            messages.append(ValveStates(header=header(now), room_names=ROOMS, open=[True] * size))
        else:  # no rooms at all
            messages.append(ValveStates(header=header(now + 0.5 * i), room_names=[], open=[]))
    return messages


def test_plant_memory_stays_bounded_under_a_flood(plant):
    node = plant.node
    plant.step()
    now = node.time_s
    tracemalloc.start()
    try:
        plant.hostile(_plant_flood(0, 1200, now))  # and rclpy's own pools fill up, traced
        sizes = _container_sizes(node, node.plant)
        before = _traced_bytes()
        plant.hostile(_plant_flood(1200, 2000, now))
        grown = _traced_bytes() - before
    finally:
        tracemalloc.stop()
    assert _container_sizes(node, node.plant) == sizes
    # A dict entry per stamp is > 100 bytes a message, > 200 kB here, a kept large command
    # 800 kB; what rclpy allocates and frees as it goes shows as up to about 60 kB.
    assert grown < 150_000, grown
    assert node.time_s == now and node.lost_commands == 0  # nothing fitted: no step
    plant.step()


# -- forecast_node ------------------------------------------------------------------------


class ForecastRig:
    """forecast_node on sim time, with /clock sent by the test."""

    def __init__(self, ros) -> None:
        self.ros = ros
        self.node = ros.add_node(ForecastNode)
        self.forecasts = ros.collect(topics.WEATHER_FORECAST, WeatherForecast)
        self.received = {topics.CLOCK: Received(self.node, self.node.on_clock)}
        self.instant = T0

    def clock(self, stamp: Time) -> None:
        _deliver(self.ros, [(topics.CLOCK, Clock(clock=stamp))], self.received)

    def step(self) -> WeatherForecast:
        """A clock a little past the next control instant; returns the forecast from it."""
        self.instant += STEP_S
        self.clock(s_to_stamp(self.instant + 60.0))
        start = s_to_stamp(self.instant)
        if not self.ros.spin_until(
            lambda: any(m.start == start for m in self.forecasts.messages), 5.0
        ):
            raise TimeoutError(f"no forecast for {self.instant}")
        self.check_outputs()
        return next(m for m in self.forecasts.messages if m.start == start)

    def check_outputs(self) -> None:
        for message in self.forecasts.messages:
            ambient = np.array(message.ambient_temperature_c)
            ghi = np.array(message.global_horizontal_irradiance_w_m2)
            assert ambient.shape == ghi.shape == (HORIZON,)
            assert message.step_s == STEP_S
            assert np.all(np.isfinite(ambient)) and np.all((ambient > -60) & (ambient < 60))
            assert np.all(np.isfinite(ghi)) and np.all((ghi >= 0) & (ghi < 1500))


@pytest.fixture
def forecast(ros):
    rig = ForecastRig(ros)
    rig.step()
    return rig


@SETTINGS
@given(
    stamp=st.one_of(
        STAMPS.map(s_to_stamp),
        st.builds(
            Time,
            sec=st.one_of(st.integers(0, 2**31 - 1), st.sampled_from([0, 2**31 - 1])),
            nanosec=st.one_of(st.integers(0, 2**32 - 1), st.sampled_from([0, 2**32 - 1])),
        ),
    )
)
def test_forecast_survives_hostile_clock(forecast, stamp):
    forecast.clock(stamp)
    forecast.step()
    forecast.step()  # and it goes on, one forecast per instant


# -- energy_estimator ---------------------------------------------------------------------


def test_estimator_buffers_stay_bounded_under_a_flood(ros):
    node = ros.add_node(EnergyEstimatorNode)
    received = {
        topics.HEAT_METER: Received(node, node.on_meter),
        topics.VALVE_STATES: Received(node, node.on_valves),
    }
    items: list[tuple[str, object]] = []
    for i in range(3000):
        stamp = FAR_FUTURE - 60.0 * i if i % 2 else T0 + 0.001 * i  # a stamp each, never paired
        if i % 3 == 0:
            meter = HeatMeter(
                header=header(stamp), thermal_power_w=500.0, period_s=60.0, valid=True, mode=1
            )
            items.append((topics.HEAT_METER, meter))
        else:
            rooms = ROOMS if i % 3 == 1 else ["attic", *ROOMS[1:]]
            size = BIG if i % 500 == 1 else 3
            valves = ValveStates(header=header(stamp + 30.0), room_names=rooms, open=[True] * size)
            items.append((topics.VALVE_STATES, valves))
    _deliver(ros, items, received)
    sizes = _sizes(meters=node._meters, valves=node._valves)
    assert sizes["meters"] <= 120 and sizes["valves"] <= 120, sizes


def _meter_and_valves(stamp: float) -> list[tuple[str, object]]:
    return [
        (
            topics.HEAT_METER,
            HeatMeter(
                header=header(stamp), thermal_power_w=500.0, period_s=60.0, valid=True, mode=1
            ),
        ),
        (
            topics.VALVE_STATES,
            ValveStates(header=header(stamp), room_names=ROOMS, open=[True] * 3),
        ),
    ]


# Far-future STAMPS once the node clock runs: dropped, so they cannot hold the buffers.


def _start_clock(ros, node) -> None:
    """Sim time at T0, and wait until ``node`` has seen it."""

    def seen() -> bool:
        ros.publish_clock(T0)
        return node.get_clock().now().nanoseconds > 0

    ros.spin_until(seen, 5.0)
    assert seen()


def test_estimator_pairs_again_after_far_future_meters(ros):
    node = ros.add_node(EnergyEstimatorNode)
    _start_clock(ros, node)
    energy = ros.collect(topics.ROOM_ENERGY, RoomEnergy)
    received = {
        topics.HEAT_METER: Received(node, node.on_meter),
        topics.VALVE_STATES: Received(node, node.on_valves),
    }
    flood = [
        (topics.HEAT_METER, HeatMeter(header=header(FAR_FUTURE + 60.0 * i), period_s=60.0))
        for i in range(200)
    ]
    _deliver(ros, flood, received)
    raw_steps = int(STEP_S // CONFIG.raw_step_s)
    steps = [T0 + CONFIG.raw_step_s * (k + 1) for k in range(raw_steps)]  # one control step
    _deliver(ros, [item for t in steps for item in _meter_and_valves(t)], received)
    ros.wait_for(energy, timeout_s=2.0)


def test_sensor_buffers_stay_bounded_under_far_future_readings(ros):
    node = ros.add_node(SensorNode, parameters={"sensor": {"completion_timeout_s": 0.05}})
    _start_clock(ros, node)
    topic = topics.room_temperature_topic(ROOMS[0])
    flood = [
        (
            topic,
            Temperature(  # off the control instants, valid or NaN
                header=header(FAR_FUTURE + 60.0 * i + 7.0), temperature=21.0 if i % 2 else math.nan
            ),
        )
        for i in range(2000)
    ]
    _deliver(ros, flood, {topic: Received(node, topic=topic)})
    sizes = _sizes(readings=node.aggregator._readings, drops=node.aggregator._drops)
    assert sizes["readings"] + sizes["drops"] <= 100, sizes
