"""The closed loop in the core, without ROS: the node graph's computation, step for step.

Each raw step does what the nodes do, in the order the lock step imposes: the plant's outputs
at t go to the sensor aggregation, the energy estimator and the weather history; at a control
instant the room state, the energy of the past step and the forecast are formed and the
controller decides; the PWM driver commands the valves for t; the plant advances. The same
core objects with the same parameters are used as in the nodes, so a run gives the same data
set as the graph does (a test checks this), minutes of wall time for a year of sim time. The
long studies (sample efficiency, comparisons) use it.

The loop runs one path: wherever a fault could act it asks its
:class:`~buildmpc_ros.core.loop_hooks.LoopHooks`. Without ``faults=`` those are
:class:`~buildmpc_ros.core.loop_hooks.NoFaults`, the healthy graph; with a
:class:`~buildmpc_ros.core.faults.FaultScenario` its injector plays the faults where they happen
in the graph (see :mod:`buildmpc_ros.core.faults`) and the result carries its
:class:`~buildmpc_ros.core.faults.FaultRecord`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.estimator import EnergyEstimator
from buildmpc_ros.core.forecast import ForecastErrorConfig, WeatherForecaster
from buildmpc_ros.core.history import DatasetBuilder
from buildmpc_ros.core.loop_hooks import ControlContext, Controller, FaultSource, NoFaults
from buildmpc_ros.core.plant import ThermalPlant
from buildmpc_ros.core.pwm import PwmConfig, PwmDriver
from buildmpc_ros.core.sensing import RoomStateAggregator
from buildmpc_ros.core.types import MODE_OFF, Dataset
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.core.weather import WeatherSeries


@dataclass
class SimulationResult:
    dataset: Dataset
    duty_commanded: np.ndarray  # (K, R) duty cycles the controller asked for
    decisions: list[dict]  # per control instant: whatever the controller reports
    true_energy_j: np.ndarray  # (R,) hydronic energy really delivered (signed), J
    # What the hooks recorded: a FaultRecord (core.faults) for a run with a fault scenario.
    faults: Any = None


def simulate(
    config: LoopConfig,
    controller: Controller,
    start_s: float,
    days: float,
    seed: int = 0,
    weather: WeatherSeries | None = None,
    forecast_error: ForecastErrorConfig | None = None,
    progress: Callable[[float, float], None] | None = None,
    faults: FaultSource | None = None,
) -> SimulationResult:
    """Run the closed loop for ``days`` of sim time from ``start_s``.

    Parameters mirror the nodes' defaults (see ``config/apartment.yaml``). ``faults``
    injects a fault scenario and records it (``SimulationResult.faults``); an empty scenario
    gives the same run as none.
    """
    if not days > 0:
        raise ValueError(f"days must be > 0, got {days}")
    # Long on purpose: one raw step of the node graph, in the order the lock step imposes, reads
    # top to bottom here; split into helpers, that order and the state the nodes share (meter
    # mode, supply sums, the last RoomEnergy) would be spread over several functions.
    weather = weather if weather is not None else config.weather()  # as the nodes read it
    building = config.building
    rooms = config.room_names
    plant = ThermalPlant(building, weather, start_s, seed=seed)
    aggregator = RoomStateAggregator(rooms, config.step_s)
    estimator = EnergyEstimator(rooms, np.array(building.design_mass_flows_kg_s), config.step_s)
    forecaster = WeatherForecaster(weather, config.horizon_steps, config.step_s, forecast_error)
    driver = PwmDriver(rooms, PwmConfig(period_s=config.step_s, raw_step_s=config.raw_step_s))
    history = DatasetBuilder(
        rooms,
        config.step_s,
        building.neighbours(),
        building.latitude_deg,
        building.longitude_deg,
        building.altitude_m,
    )
    end_s = start_s + days * DAY_S
    hooks = (
        NoFaults(rooms, controller)
        if faults is None
        else faults.injector(config, plant, start_s, controller)
    )
    step = None
    meter_mode = previous_meter_mode = MODE_OFF
    supply_sum = supply_weight = 0.0
    last_supply = energy_supply = math.nan
    energy_mode = MODE_OFF
    commanded: list[np.ndarray] = []
    decisions: list[dict] = []
    true_energy = np.zeros(len(rooms))
    last_progress = start_s
    while plant.time_s < end_s - 1e-6:
        time_s = plant.time_s
        control = config.is_control_instant(time_s)
        measured = plant.measure() if step is None else step.measured_temperature_c
        # sensor_node
        hooks.feed_sensors(aggregator, time_s, measured)
        # weather history (the MPC node's /plant/weather subscription)
        ambient, ghi = plant.weather_now()
        history.add_weather(time_s, float(ambient), float(ghi))
        # energy_estimator
        if step is not None:
            if hooks.meter_sample_arrives(time_s):
                estimator.add_sample(step.meter_power_w, config.raw_step_s, step.valve_open)
                supply_sum += step.supply_c * config.raw_step_s
                supply_weight += config.raw_step_s
                previous_meter_mode, meter_mode = meter_mode, step.mode
                last_supply = step.supply_c
            true_energy += step.hydronic_power_w * config.raw_step_s
        if control:
            sample = aggregator.close_step(time_s)
            temperature = np.where(np.isfinite(sample.temperature_c), sample.temperature_c, np.nan)
            temperature = hooks.controller_temperature(time_s, sample, temperature)
            history.add_room_states(time_s, temperature)
            # mpc_node: mode and supply of the last RoomEnergy it got (held while none comes)
            step_supply, step_mode = energy_supply, energy_mode
            if estimator.pending_period_s > 0:
                energy = estimator.close_step()
                supply = supply_sum / supply_weight if supply_weight else math.nan
                step_supply, step_mode = supply, meter_mode
                energy_supply, energy_mode = supply, meter_mode
                valid = hooks.energy_valid() and energy.period_s >= config.step_s - 1e-6
                nan = np.full(len(rooms), math.nan)
                history.add_energy(
                    time_s - config.step_s,
                    energy.energy_j if valid else nan,
                    energy.valve_duty if valid else nan,
                    supply if valid else math.nan,
                    meter_mode,
                )
                supply_sum = supply_weight = 0.0
            forecast_ambient, forecast_ghi, issued_s = hooks.controller_forecast(
                time_s, *forecaster.forecast(time_s)
            )
            # hysteresis_controller / mpc_node: the mode of the last meter sample before t
            context = ControlContext(
                time_s=time_s,
                temperature_c=temperature,
                mode=previous_meter_mode,
                history=history,
                forecast_ambient_c=forecast_ambient,
                forecast_ghi_w_m2=forecast_ghi,
                supply_c=last_supply,
                step_supply_c=step_supply,
                step_mode=step_mode,
                plant=plant,
            )
            duty, report, answered = hooks.decide(context, issued_s)
            commanded.append(duty)
            decisions.append(report)
            if answered:  # else the valve driver has no duty cycles: valves closed
                driver.set_duty(duty, time_s)
        # valve_driver, then the plant advances
        hooks.before_plant_step(time_s)
        step = plant.step(hooks.applied_valves(time_s, driver.valve_states(time_s)))
        hooks.after_plant_step(step)
        if progress is not None and plant.time_s - last_progress >= DAY_S:
            last_progress = plant.time_s
            progress(plant.time_s - start_s, end_s - start_s)
    dataset = history.dataset()
    return SimulationResult(
        dataset=dataset,
        duty_commanded=np.array(commanded),
        decisions=decisions,
        true_energy_j=true_energy,
        faults=hooks.finish(dataset),
    )
