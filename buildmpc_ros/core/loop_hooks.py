"""What the core closed loop hands to its controller, and where a fault may change the loop.

:func:`~buildmpc_ros.core.simulation.simulate` runs one path. At each point where a fault
could act (a sensor reading, a heat meter sample, the room states and forecast the controller
gets, its decision, the valves the plant applies) it asks a :class:`LoopHooks`.
:class:`NoFaults` answers as the healthy node graph does; the fault scenario's injector
(:class:`~buildmpc_ros.core.faults.injector.FaultInjector`) plays its faults there and
records what the nodes would show.

This module imports neither the loop nor the faults, so both can import it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:
    from buildmpc_ros.core.config import LoopConfig
    from buildmpc_ros.core.history import DatasetBuilder
    from buildmpc_ros.core.plant import PlantStep, ThermalPlant
    from buildmpc_ros.core.sensing import RoomStateAggregator, RoomStateSample
    from buildmpc_ros.core.types import Dataset

__all__ = ["ControlContext", "Controller", "FaultSource", "LoopHooks", "NoFaults"]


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


class LoopHooks(Protocol):
    """The points of the closed loop where a fault can act, in the order the loop calls them.

    Per raw step at ``time_s``: :meth:`feed_sensors`, :meth:`meter_sample_arrives` (from the
    second raw step on); at a control instant :meth:`controller_temperature`,
    :meth:`energy_valid` (when the estimator closes a step), :meth:`controller_forecast`,
    :meth:`decide`; then :meth:`before_plant_step`, :meth:`applied_valves`, the plant's step
    and :meth:`after_plant_step`. At the end of the run :meth:`finish`.
    """

    def feed_sensors(
        self, aggregator: RoomStateAggregator, time_s: float, measured_c: np.ndarray
    ) -> None:
        """The sensor_node: hand the raw readings of ``time_s`` to ``aggregator``.

        Parameters
        ----------
        aggregator : RoomStateAggregator
            The loop's sensor aggregation.
        time_s : float
            Sim time of the readings, UNIX s.
        measured_c : (R,) array
            The plant's sensor temperatures at ``time_s``, °C.
        """

    def meter_sample_arrives(self, time_s: float) -> bool:
        """Whether the heat meter's sample of the raw step ending at ``time_s`` reaches the
        energy estimator (False: no sample, the loop books nothing for the step)."""

    def controller_temperature(
        self, time_s: float, sample: RoomStateSample, temperature_c: np.ndarray
    ) -> np.ndarray:
        """The room temperatures the controller gets at the control instant ``time_s``.

        Parameters
        ----------
        time_s : float
            The control instant, UNIX s.
        sample : RoomStateSample
            The step the sensor aggregation just closed (with its quality flags).
        temperature_c : (R,) array
            The step's temperatures, °C, NaN where the aggregation has none.

        Returns
        -------
        (R,) array
            The temperatures, °C, put in the history and the controller's context.
        """

    def energy_valid(self) -> bool:
        """Whether the RoomEnergy the estimator just closed is valid (False: its row is NaN)."""

    def controller_forecast(
        self, time_s: float, ambient_c: np.ndarray, ghi_w_m2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The forecast the controller holds at ``time_s``.

        Parameters
        ----------
        time_s : float
            The control instant, UNIX s.
        ambient_c, ghi_w_m2 : (N,) arrays
            The forecast issued at ``time_s``: ambient temperature, °C, and GHI, W/m².

        Returns
        -------
        ambient_c, ghi_w_m2 : (N,) arrays
            The forecast the controller has.
        issued_s : float
            When it was issued, UNIX s (earlier than ``time_s`` when no new one came).
        """

    def decide(self, context: ControlContext, issued_s: float) -> tuple[np.ndarray, dict, bool]:
        """The decision at ``context.time_s``.

        Parameters
        ----------
        context : ControlContext
            What the controller sees.
        issued_s : float
            Issue time of the context's forecast, UNIX s.

        Returns
        -------
        duty : (R,) array
            The duty cycles commanded, in [0, 1].
        report : dict
            What the controller reports about the decision (its ``last_report``).
        answered : bool
            False when no controller answered: the valve driver gets no duty cycles and
            closes the valves.
        """

    def before_plant_step(self, time_s: float) -> None:
        """Set up the plant for the raw step from ``time_s`` (before it runs)."""

    def applied_valves(self, time_s: float, commanded: np.ndarray) -> np.ndarray:
        """The valve states (R,) bool the plant applies in the raw step from ``time_s``, given
        the (R,) bool states the valve driver ``commanded``."""

    def after_plant_step(self, step: PlantStep) -> None:
        """See the plant's step that just ran (its true values)."""

    def finish(self, dataset: Dataset) -> Any:
        """End of the run (``dataset``: its data set); the record for
        ``SimulationResult.faults``, None when there is nothing to record."""


class FaultSource(Protocol):
    """What ``simulate(faults=...)`` takes: a maker of the run's :class:`LoopHooks`
    (a :class:`~buildmpc_ros.core.faults.FaultScenario`)."""

    def injector(
        self, config: LoopConfig, plant: ThermalPlant, start_s: float, controller: Controller
    ) -> LoopHooks:
        """The hooks of one run of ``controller`` on ``plant`` from ``start_s``, UNIX s."""


class NoFaults:
    """The loop without faults: every hook does what the healthy node graph does.

    Parameters
    ----------
    room_names : sequence of str
        The rooms, in the order of the plant's arrays.
    controller : Controller
        The loop's controller; :meth:`decide` asks it.
    """

    def __init__(self, room_names: list[str], controller: Controller) -> None:
        self.rooms = list(room_names)
        self.controller = controller

    def feed_sensors(
        self, aggregator: RoomStateAggregator, time_s: float, measured_c: np.ndarray
    ) -> None:
        for room, value in zip(self.rooms, measured_c, strict=True):
            aggregator.add_reading(room, time_s, float(value), now_s=time_s)

    def meter_sample_arrives(self, time_s: float) -> bool:
        return True

    def controller_temperature(
        self, time_s: float, sample: RoomStateSample, temperature_c: np.ndarray
    ) -> np.ndarray:
        return temperature_c

    def energy_valid(self) -> bool:
        return True

    def controller_forecast(
        self, time_s: float, ambient_c: np.ndarray, ghi_w_m2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        return ambient_c, ghi_w_m2, time_s

    def decide(self, context: ControlContext, issued_s: float) -> tuple[np.ndarray, dict, bool]:
        duty = np.asarray(self.controller.decide(context), dtype=float)
        return duty, getattr(self.controller, "last_report", {}) or {}, True

    def before_plant_step(self, time_s: float) -> None:
        return None

    def applied_valves(self, time_s: float, commanded: np.ndarray) -> np.ndarray:
        return commanded

    def after_plant_step(self, step: PlantStep) -> None:
        return None

    def finish(self, dataset: Dataset) -> None:
        return None
