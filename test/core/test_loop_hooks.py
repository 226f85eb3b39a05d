"""The closed loop's hooks: both implementations keep the interface the loop calls."""

from __future__ import annotations

import inspect

import numpy as np

from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import FaultInjector, FaultScenario
from buildmpc_ros.core.loop_hooks import LoopHooks, NoFaults
from buildmpc_ros.core.plant import ThermalPlant
from buildmpc_ros.core.sensing import RoomStateAggregator
from buildmpc_ros.core.weather import default_weather

CONFIG = LoopConfig()
START = parse_time("2025-01-13")
HOOKS = [
    name
    for name, member in vars(LoopHooks).items()
    if not name.startswith("_") and inspect.isfunction(member)
]


def test_both_implementations_have_every_hook_with_its_parameters():
    assert len(HOOKS) == 10
    for implementation in (NoFaults, FaultInjector):
        for name in HOOKS:
            declared = inspect.signature(getattr(LoopHooks, name))
            implemented = inspect.signature(getattr(implementation, name))
            assert list(implemented.parameters) == list(declared.parameters), (
                implementation.__name__,
                name,
            )


def test_no_faults_passes_everything_through():
    controller = BaselineController(CONFIG)
    hooks = NoFaults(CONFIG.room_names, controller)
    aggregator = RoomStateAggregator(CONFIG.room_names, CONFIG.step_s)
    measured = np.array([20.5, 21.0, 21.5])
    hooks.feed_sensors(aggregator, START, measured)
    sample = aggregator.close_step(START + 1.0)
    np.testing.assert_array_equal(sample.temperature_c, measured)
    assert hooks.meter_sample_arrives(START) and hooks.energy_valid()
    temperature = np.array([20.0, np.nan, 22.0])
    assert hooks.controller_temperature(START, sample, temperature) is temperature
    ambient, ghi = np.zeros(4), np.ones(4)
    assert hooks.controller_forecast(START, ambient, ghi) == (ambient, ghi, START)
    commanded = np.array([True, False, True])
    assert hooks.applied_valves(START, commanded) is commanded
    assert hooks.finish(None) is None


def test_the_fault_injector_is_what_a_scenario_hands_the_loop():
    plant = ThermalPlant(CONFIG.building, default_weather(), START)
    hooks = FaultScenario().injector(CONFIG, plant, START, BaselineController(CONFIG))
    assert isinstance(hooks, FaultInjector)
