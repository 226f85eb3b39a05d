"""The closed loop in the core, without ROS: the node graph's computation, step for step.

Each raw step does what the nodes do, in the order the lock step imposes: the plant's outputs
at t go to the sensor aggregation, the energy estimator and the weather history; at a control
instant the room state, the energy of the past step and the forecast are formed and the
controller decides; the PWM driver commands the valves for t; the plant advances. The same
core objects with the same parameters are used as in the nodes, so a run gives the same data
set as the graph does (a test checks this), minutes of wall time for a year of sim time. The
long studies (sample efficiency, comparisons) use it.

With a :class:`~buildmpc_ros.core.faults.FaultScenario` (``faults=``) the faults are injected
where they happen in the graph (see :mod:`buildmpc_ros.core.faults`) and the result carries a
:class:`~buildmpc_ros.core.faults.FaultRecord`; without one the loop runs the code it always
did.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.estimator import EnergyEstimator
from buildmpc_ros.core.forecast import ForecastErrorConfig, WeatherForecaster
from buildmpc_ros.core.history import DatasetBuilder
from buildmpc_ros.core.plant import ThermalPlant
from buildmpc_ros.core.pwm import PwmConfig, PwmDriver
from buildmpc_ros.core.sensing import RoomStateAggregator
from buildmpc_ros.core.types import MODE_OFF, Dataset
from buildmpc_ros.core.weather import WeatherSeries, default_weather

if TYPE_CHECKING:
    from buildmpc_ros.core.faults import FaultRecord, FaultScenario


@dataclass
class ControlContext:
    """What a controller sees at a control instant.

    Attributes
    ----------
    time_s : float
        The control instant (start of the step to decide).
    temperature_c : (R,) array
        Room temperatures of the step that just ended, °C (NaN where not usable).
    mode : int
        Heating/cooling mode last reported by the heat meter.
    history : DatasetBuilder
        Everything measured so far (the controller's recent history).
    forecast_ambient_c, forecast_ghi_w_m2 : (N,) arrays
        The weather forecast issued at ``time_s``.
    supply_c : float
        Last supply temperature reported by the heat meter, °C.
    step_supply_c : float
        Mean supply temperature over the step that just ended (``RoomEnergy``), °C; that of
        the last RoomEnergy when this step has none (heat meter silent).
    step_mode : int
        Mode during the step that just ended (``RoomEnergy.mode``), or of the last RoomEnergy
        when this step has none.
    plant : ThermalPlant
        The plant itself; only the oracle controller may look at it.
    """

    time_s: float
    temperature_c: np.ndarray
    mode: int
    history: DatasetBuilder
    forecast_ambient_c: np.ndarray
    forecast_ghi_w_m2: np.ndarray
    supply_c: float
    step_supply_c: float
    step_mode: int
    plant: ThermalPlant


class Controller(Protocol):
    name: str

    def decide(self, context: ControlContext) -> np.ndarray:
        """Duty cycles (R,) in [0, 1] for the step starting at ``context.time_s``."""


@dataclass
class SimulationResult:
    dataset: Dataset
    duty_commanded: np.ndarray  # (K, R) duty cycles the controller asked for
    decisions: list[dict]  # per control instant: whatever the controller reports
    true_energy_j: np.ndarray  # (R,) hydronic energy really delivered (signed), J
    faults: FaultRecord | None = None  # what a run with a fault scenario showed


def simulate(
    config: LoopConfig,
    controller: Controller,
    start_s: float,
    days: float,
    seed: int = 0,
    weather: WeatherSeries | None = None,
    forecast_error: ForecastErrorConfig | None = None,
    progress: Callable[[float, float], None] | None = None,
    faults: FaultScenario | None = None,
) -> SimulationResult:
    """Run the closed loop for ``days`` of sim time from ``start_s``.

    Parameters mirror the nodes' defaults (see ``config/apartment.yaml``). ``faults``
    injects a fault scenario and records it (``SimulationResult.faults``); an empty scenario
    gives the same run as none.
    """
    if not days > 0:
        raise ValueError(f"days must be > 0, got {days}")
    weather = weather if weather is not None else default_weather()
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
    end_s = start_s + days * 86400.0
    injector = faults.injector(config, plant, start_s, controller) if faults is not None else None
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
        if injector is None:
            for room, value in zip(rooms, measured, strict=True):
                aggregator.add_reading(room, time_s, float(value), now_s=time_s)
        else:
            injector.feed_sensors(aggregator, time_s, measured)
        # weather history (the MPC node's /plant/weather subscription)
        ambient, ghi = plant.weather_now()
        history.add_weather(time_s, float(ambient), float(ghi))
        # energy_estimator
        if step is not None:
            if injector is None or injector.meter_works(time_s):
                estimator.add_sample(step.meter_power_w, config.raw_step_s, step.valve_open)
                supply_sum += step.supply_c * config.raw_step_s
                supply_weight += config.raw_step_s
                previous_meter_mode, meter_mode = meter_mode, step.mode
                last_supply = step.supply_c
            true_energy += step.hydronic_power_w * config.raw_step_s
        if control:
            sample = aggregator.close_step(time_s)
            temperature = np.where(np.isfinite(sample.temperature_c), sample.temperature_c, np.nan)
            if injector is not None:
                temperature = injector.room_states(time_s, sample, temperature)
            history.add_room_states(time_s, temperature)
            # mpc_node: mode and supply of the last RoomEnergy it got (held while none comes)
            step_supply, step_mode = energy_supply, energy_mode
            if estimator.pending_period_s > 0:
                energy = estimator.close_step()
                supply = supply_sum / supply_weight if supply_weight else math.nan
                step_supply, step_mode = supply, meter_mode
                energy_supply, energy_mode = supply, meter_mode
                valid = energy.period_s >= config.step_s - 1e-6
                if injector is not None:
                    valid = injector.energy_valid() and valid
                nan = np.full(len(rooms), math.nan)
                history.add_energy(
                    time_s - config.step_s,
                    energy.energy_j if valid else nan,
                    energy.valve_duty if valid else nan,
                    supply if valid else math.nan,
                    meter_mode,
                )
                supply_sum = supply_weight = 0.0
            forecast_ambient, forecast_ghi = forecaster.forecast(time_s)
            issued_s = time_s
            if injector is not None:
                forecast_ambient, forecast_ghi, issued_s = injector.forecast(
                    time_s, forecast_ambient, forecast_ghi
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
            if injector is None:
                duty = np.asarray(controller.decide(context), dtype=float)
                commanded.append(duty)
                decisions.append(getattr(controller, "last_report", {}) or {})
                driver.set_duty(duty, time_s)
            else:
                duty, report, answered = injector.decide(context, issued_s)
                commanded.append(duty)
                decisions.append(report)
                if answered:  # else the valve driver has no duty cycles: valves closed
                    driver.set_duty(duty, time_s)
        # valve_driver, then the plant advances
        if injector is None:
            step = plant.step(driver.valve_states(time_s))
        else:
            injector.before_step(time_s)
            step = plant.step(injector.valves(time_s, driver.valve_states(time_s)))
            injector.observe(step)
        if progress is not None and plant.time_s - last_progress >= 86400.0:
            last_progress = plant.time_s
            progress(plant.time_s - start_s, end_s - start_s)
    dataset = history.dataset()
    return SimulationResult(
        dataset=dataset,
        duty_commanded=np.array(commanded),
        decisions=decisions,
        true_energy_j=true_energy,
        faults=injector.finish(dataset) if injector is not None else None,
    )
