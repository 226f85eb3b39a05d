"""The fault injector: a scenario played inside the core closed loop, and what it records.

:class:`FaultInjector` implements :class:`~buildmpc_ros.core.loop_hooks.LoopHooks`: at each
hook of :func:`~buildmpc_ros.core.simulation.simulate` it does what the node graph does under
the faults active then (through the same :class:`~.schedule.FaultSchedule` the nodes play),
and it records the run's :class:`~.record.FaultRecord`.
"""

from __future__ import annotations

import copy
import math
from collections import Counter
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.faults.record import FaultRecord
from buildmpc_ros.core.faults.scenario import Fault, FaultScenario
from buildmpc_ros.core.faults.schedule import FaultSchedule, SolverTimeLimit
from buildmpc_ros.core.loop_hooks import ControlContext, Controller
from buildmpc_ros.core.mpc.policy import MpcPolicy, forecast_at
from buildmpc_ros.core.types import Dataset

if TYPE_CHECKING:
    from buildmpc_ros.core.plant import PlantStep, ThermalPlant
    from buildmpc_ros.core.sensing import RoomStateAggregator, RoomStateSample

#: Unmatched valve-state messages the energy_estimator keeps (``_MAX_PENDING``); beyond,
#: it drops the oldest and marks its next RoomEnergy invalid.
ESTIMATOR_MAX_PENDING = 120


class _HistorySince:
    """The rows of a history from ``since_s`` on: what a restarted controller has seen."""

    def __init__(self, history: Any, since_s: float) -> None:
        self._history = history
        self._since_s = since_s

    def dataset(self, until_s: float | None = None, rows: int | None = None) -> Dataset:
        # The rows kept form a suffix, so the last `rows` of it are among the last `rows`.
        data = self._history.dataset(until_s=until_s, rows=rows)
        return data.select(data.time_s >= self._since_s - 1e-6)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._history, name)


class FaultInjector:
    """Applies a scenario inside :func:`~buildmpc_ros.core.simulation.simulate` and records.

    The loop's hooks for a fault scenario (made by its ``injector`` method); what each hook
    is for, and the order the loop calls them in, is on
    :class:`~buildmpc_ros.core.loop_hooks.LoopHooks`.

    Parameters
    ----------
    scenario : FaultScenario
    config : LoopConfig
    plant : ThermalPlant
    start_s : float
        Start of the run, UNIX s.
    controller : Controller
        The loop's controller; a pristine copy is kept for ``controller_restart``.
    """

    def __init__(
        self,
        scenario: FaultScenario,
        config: LoopConfig,
        plant: ThermalPlant,
        start_s: float,
        controller: Controller,
    ) -> None:
        self.schedule = FaultSchedule(scenario, config.room_names, start_s)
        self.scenario = scenario
        self.config = config
        self.plant = plant
        self.start_s = float(start_s)
        self.controller = controller
        self.rooms = config.room_names
        self.windows = self.schedule.windows
        kinds = {fault.kind for fault in scenario.faults}
        self._pristine = copy.deepcopy(controller) if "controller_restart" in kinds else None
        self._restarted: set[int] = set()
        self._history_since: float | None = None
        self._last_closed_s = -math.inf
        self._last_forecast: tuple[np.ndarray, np.ndarray, float] | None = None
        self._solver = SolverTimeLimit()
        self._unmatched = 0
        self._overflow = False
        rooms = len(self.rooms)
        self._held = np.zeros(rooms, dtype=bool)
        self._solar_factor = np.ones(rooms)
        self._episodes: dict[str, bool] = {}
        self.dropped: Counter[str] = Counter()
        self.log: list[tuple[float, str, str, str]] = []
        # per raw step
        self._raw_time: list[float] = []
        self._commanded: list[np.ndarray] = []
        self._applied: list[np.ndarray] = []
        self._lost: list[bool] = []
        # per control instant
        self._instants: list[float] = []
        self._up: list[bool] = []
        self._started: list[bool] = []
        self._energy_mode: list[int] = []
        self._recovered: list[bool] = []
        self._quality: list[np.ndarray] = []
        self._true_temp: list[np.ndarray] = []
        self._true_energy: list[np.ndarray] = []
        self._true_mode: list[int] = []
        self._solar: list[np.ndarray] = []
        self._sum_temp = np.zeros(rooms)
        self._sum_energy = np.zeros(rooms)
        self._sum_solar = np.zeros(rooms)
        self._count = 0

    # -- helpers ---------------------------------------------------------------------------
    def _active(self, kind: str, time_s: float, room: str | None = None) -> list[Fault]:
        return self.schedule.active(kind, time_s, room)

    def _episode(self, key: str, active: bool, time_s: float, node: str, text: str) -> None:
        """Log ``text`` once when an episode ``key`` starts."""
        if active and not self._episodes.get(key, False):
            self.log.append((time_s, "warning", node, text))
        self._episodes[key] = active

    # -- raw step --------------------------------------------------------------------------
    def feed_sensors(
        self, aggregator: RoomStateAggregator, time_s: float, measured_c: np.ndarray
    ) -> None:
        """The sensor_node: raw readings (faulted) into the aggregator."""
        stamp = self.schedule.reported_stamp_s(time_s)
        for i, room in enumerate(self.rooms):
            reported = self.schedule.reported_temperature_c(room, time_s, float(measured_c[i]))
            silent = reported is None
            value = math.nan if silent else reported
            self._episode(
                f"silent:{room}",
                silent,
                time_s,
                "sensor_node",
                f"no reading from ['{room}']; closing the step",
            )
            if silent:
                continue
            if stamp <= self._last_closed_s:
                # sensor_node.on_reading drops these before the aggregator sees them
                reason = "stamp before the last closed step"
            else:
                reason = aggregator.add_reading(room, stamp, value, now_s=stamp)
            if reason is not None:
                self.dropped[reason] += 1
            self._episode(
                f"drop:{room}",
                reason is not None,
                time_s,
                "sensor_node",
                f"{room}: reading dropped: {reason}",
            )

    def meter_sample_arrives(self, time_s: float) -> bool:
        """False while the heat meter is stopped (no sample stamped ``time_s``)."""
        stopped = bool(self._active("meter_stopped", time_s))
        if stopped:
            # energy_estimator: the valve state of this stamp stays unmatched
            self._unmatched += 1
            if self._unmatched > ESTIMATOR_MAX_PENDING:
                self._unmatched = ESTIMATOR_MAX_PENDING
                self._overflow = True
        self._episode(
            "meter", stopped, time_s, "energy_estimator", "no heat meter samples: no RoomEnergy"
        )
        return not stopped

    def applied_valves(self, time_s: float, commanded: np.ndarray) -> np.ndarray:
        """The valves the plant applies in the raw step from ``time_s``."""
        lost = bool(self._active("valve_link_lost", time_s))
        applied = self._held.copy() if lost else np.asarray(commanded, dtype=bool)
        self._episode(
            "link",
            lost,
            time_s,
            "plant_simulator",
            "no valve command within command_timeout_s; valves hold",
        )
        self._raw_time.append(time_s)
        self._commanded.append(np.asarray(commanded, dtype=bool).copy())
        self._applied.append(applied.copy())
        self._lost.append(lost)
        self._held = applied
        return applied

    def before_plant_step(self, time_s: float) -> None:
        """Set the plant's solar gain factor for the raw step from ``time_s``."""
        factor = self.schedule.solar_factor(time_s)
        if not np.array_equal(factor, self._solar_factor):
            self._solar_factor = factor
            self.plant.solar_gain_factor = 1.0 if np.all(factor == 1.0) else factor

    def after_plant_step(self, step: PlantStep) -> None:
        """Accumulate the true values of a plant step."""
        self._sum_temp += step.air_temperature_c
        self._sum_energy += step.hydronic_power_w * self.plant.step_s
        self._sum_solar += step.solar_gain_w
        self._count += 1

    # -- control instant -------------------------------------------------------------------
    def controller_temperature(
        self, time_s: float, sample: RoomStateSample, temperature_c: np.ndarray
    ) -> np.ndarray:
        """Record the step's quality and truth; return what the controller gets."""
        self._close_truth(time_s)
        self._last_closed_s = time_s
        self._quality.append(np.asarray(sample.quality, dtype=np.uint8).copy())
        gate = self.scenario.unusable_quality
        if gate:
            temperature_c = np.where(np.isin(sample.quality, gate), math.nan, temperature_c)
        return temperature_c

    def _close_truth(self, time_s: float) -> None:
        # Before the first plant step the state itself is the step's mean.
        mean = self._sum_temp / self._count if self._count else self.plant.air_temperature_c
        if self._instants:
            self._true_energy[-1] = self._sum_energy.copy()
            self._solar[-1] = self._sum_solar / max(self._count, 1)
        self._instants.append(time_s)
        self._true_temp.append(np.array(mean, dtype=float))
        self._true_energy.append(np.full(len(self.rooms), math.nan))
        self._solar.append(np.full(len(self.rooms), math.nan))
        self._true_mode.append(int(self.plant.mode))
        self._sum_temp[:] = 0.0
        self._sum_energy[:] = 0.0
        self._sum_solar[:] = 0.0
        self._count = 0

    def energy_valid(self) -> bool:
        """False once for the RoomEnergy after the estimator's unmatched states overflowed."""
        overflow, self._overflow = self._overflow, False
        return not overflow

    def controller_forecast(
        self, time_s: float, ambient_c: np.ndarray, ghi_w_m2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """The forecast the controller has at ``time_s``: (ambient, GHI, issue time)."""
        stopped = bool(self._active("forecast_stopped", time_s))
        self._episode("forecast", stopped, time_s, "forecast_node", "no forecast issued (stopped)")
        if stopped:
            if self._last_forecast is None:
                nan = np.full(self.config.horizon_steps, math.nan)
                return nan, nan.copy(), time_s - 1e9  # as mpc_node without any forecast
            return self._last_forecast
        ambient = np.asarray(ambient_c, dtype=float) + self.schedule.forecast_offset_k(time_s)
        self._last_forecast = (ambient, np.asarray(ghi_w_m2, dtype=float), time_s)
        return self._last_forecast

    def decide(self, context: ControlContext, issued_s: float) -> tuple[np.ndarray, dict, bool]:
        """The controller's decision at ``context.time_s``.

        Returns
        -------
        duty : (R,) array
        report : dict
            The controller's ``last_report`` (or the valve driver's default when down).
        answered : bool
            False when no controller answered (the valve driver closes the valves).
        """
        time_s = context.time_s
        down = self._restart(time_s)
        self._episode(
            "down",
            down,
            time_s,
            "valve_driver",
            "no duty cycles for the period; valves closed",
        )
        self._up.append(not down)
        self._energy_mode.append(int(context.step_mode))
        if down:
            self._started.append(False)
            self._recovered.append(False)
            report = {
                "fallback": True,
                "fallback_reason": "controller down: no duty cycles, valves closed",
                "status": "",
                "solve_time_s": math.nan,
                "objective": math.nan,
            }
            return np.zeros(len(self.rooms)), report, False
        self._solver_window(time_s)
        if self._history_since is not None:
            context = replace(context, history=_HistorySince(context.history, self._history_since))
        controller = self.controller
        if isinstance(controller, MpcPolicy):
            # as mpc_node.decide: the forecast it holds, with its own time base
            forecast = forecast_at(
                controller.config,
                issued_s,
                context.forecast_ambient_c,
                context.forecast_ghi_w_m2,
                context.step_supply_c,
                context.step_mode,
            )
            duty = controller.step(time_s, context.history, forecast, context.step_mode).duty
        else:
            duty = controller.decide(context)
        report = getattr(controller, "last_report", {}) or {}
        decision = getattr(controller, "last_decision", None)
        started = bool(getattr(decision, "fallback_started", False))
        recovered = bool(getattr(decision, "recovered", False))
        if started:
            text = f"fallback to hysteresis: {decision.fallback_reason}"
            self.log.append((time_s, "warning", "mpc_node", text))
        if recovered:
            self.log.append((time_s, "info", "mpc_node", "MPC recovered from fallback"))
        self._started.append(started)
        self._recovered.append(recovered)
        return np.asarray(duty, dtype=float), report, True

    def _restart(self, time_s: float) -> bool:
        """Rebuild the controller when a restart is due; True while it is down."""
        for index, fault in enumerate(self.scenario.faults):
            if fault.kind != "controller_restart":
                continue
            begin, end = self.windows[index]
            if begin <= time_s < end:
                return True
            if time_s >= begin and index not in self._restarted:
                self._restarted.add(index)
                self.controller = copy.deepcopy(self._pristine)
                self._history_since = time_s
                self._solver.forget()
                self.log.append(
                    (time_s, "info", "mpc_node", "started: model loaded, history empty")
                )
        return False

    def _solver_window(self, time_s: float) -> None:
        """Give the MPC's solver the fault's time limit inside the window, restore it after."""
        mpc = getattr(self.controller, "controller", None)
        self._solver.apply(mpc, self.schedule.solver_time_limit_s(time_s))

    # -- end -------------------------------------------------------------------------------
    def finish(self, dataset: Dataset) -> FaultRecord:
        """Close the record; ``dataset`` is the run's data set (one row per instant)."""
        rooms = len(self.rooms)
        if self._instants:
            self._true_energy[-1] = self._sum_energy.copy()
            self._solar[-1] = self._sum_solar / max(self._count, 1)
        instants = np.array(self._instants, dtype=float)
        temperature = np.full((len(dataset), rooms), math.nan)
        energy = np.full((len(dataset), rooms), math.nan)
        mode = np.zeros(len(dataset), dtype=np.int64)
        rows = {round(t / dataset.step_s): i for i, t in enumerate(dataset.time_s)}
        for k, time_s in enumerate(instants):
            row = rows.get(round(time_s / dataset.step_s))
            if row is not None:
                temperature[row] = self._true_temp[k]
                energy[row] = self._true_energy[k]
                mode[row] = self._true_mode[k]
        truth = replace(dataset, temperature_c=temperature, energy_j=energy, mode=mode)

        def stack(values: list[np.ndarray], shape: tuple[int, ...], dtype: Any) -> np.ndarray:
            return np.array(values, dtype=dtype).reshape(shape)

        raw = len(self._raw_time)
        count = len(instants)
        return FaultRecord(
            scenario=self.scenario,
            start_s=self.start_s,
            windows_s=list(self.windows),
            raw_time_s=np.array(self._raw_time, dtype=float),
            valves_commanded=stack(self._commanded, (raw, rooms), bool),
            valves_applied=stack(self._applied, (raw, rooms), bool),
            link_lost=np.array(self._lost, dtype=bool),
            decision_time_s=instants,
            controller_up=np.array(self._up, dtype=bool),
            fallback_started=np.array(self._started, dtype=bool),
            energy_mode=np.array(self._energy_mode, dtype=np.int64),
            recovered=np.array(self._recovered, dtype=bool),
            quality=stack(self._quality, (count, rooms), np.uint8),
            truth=truth,
            solar_gain_w=stack(self._solar, (count, rooms), float),
            dropped_readings=dict(self.dropped),
            log=list(self.log),
        )
