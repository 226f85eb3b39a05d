"""The faults of a scenario by sim time, as the nodes and the core loop play them.

:class:`FaultSchedule` answers "what does this fault do at ``t``" for every part of the loop;
:class:`SolverTimeLimit` swaps a fault's solver time limit into an MPC and back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from buildmpc_ros.core.faults.kinds import SENSOR_KINDS
from buildmpc_ros.core.faults.scenario import Fault, FaultScenario
from buildmpc_ros.core.mpc.controller import MpcController
from buildmpc_ros.core.units import HOUR_S


class FaultSchedule:
    """The faults of a scenario as the parts of the loop play them, by sim time.

    ROS-free; used by the nodes (``faults.scenario_file``: plant_simulator plays the valve
    link, the sensors, the clock stamps of the readings, the heat meter and the blinds;
    forecast_node the forecasts; mpc_node the solver time limit) and by the core loop's
    :class:`~buildmpc_ros.core.faults.injector.FaultInjector`, so both inject the same faults
    the same way.

    Parameters
    ----------
    scenario : FaultScenario
    room_names : sequence of str
    run_start_s : float
        Start of the run, UNIX s: the origin of starts given in hours.
    """

    #: Kinds a node plays; ``controller_restart`` is played by restarting the mpc_node process.
    NODE_KINDS = {
        "plant_simulator": (
            "valve_link_lost",
            *SENSOR_KINDS,
            "clock_jump_back",
            "meter_stopped",
            "blinds_opened",
        ),
        "forecast_node": ("forecast_stopped", "forecast_jump"),
        "mpc_node": ("solver_time_limit",),
    }

    def __init__(
        self, scenario: FaultScenario, room_names: Sequence[str], run_start_s: float
    ) -> None:
        scenario.check(room_names, run_start_s)
        self.scenario = scenario
        self.rooms = list(room_names)
        self.windows = [fault.window_s(run_start_s) for fault in scenario.faults]
        self._frozen: dict[int, float] = {}

    def active(self, kind: str, time_s: float, room: str | None = None) -> list[Fault]:
        """The faults of ``kind`` (on ``room``, if given) whose window holds ``time_s``."""
        return [
            fault
            for fault, (begin, end) in zip(self.scenario.faults, self.windows, strict=True)
            if fault.kind == kind and begin <= time_s < end and (room is None or fault.room == room)
        ]

    def reported_temperature_c(self, room: str, time_s: float, measured_c: float) -> float | None:
        """The temperature the sensor of ``room`` reports at ``time_s``, °C.

        ``measured_c`` when the sensor is healthy; frozen, drifted or NaN under a sensor fault;
        None while it is silent (no reading at all).
        """
        value = measured_c
        for kind in SENSOR_KINDS:
            for fault in self.active(kind, time_s, room):
                index = self.scenario.faults.index(fault)
                if kind == "sensor_silent":
                    return None
                if kind == "sensor_nan":
                    value = math.nan
                elif kind == "sensor_freeze":
                    value = self._frozen.setdefault(index, value)
                else:  # sensor_drift
                    begin = self.windows[index][0]
                    value += fault.params["rate_k_per_h"] * (time_s - begin) / HOUR_S
        return value

    def reported_stamp_s(self, time_s: float) -> float:
        """The time stamp the sensor readings taken at ``time_s`` carry, UNIX s.

        ``time_s`` itself, earlier by the jump during a ``clock_jump_back``.
        """
        return time_s - sum(f.params["seconds"] for f in self.active("clock_jump_back", time_s))

    def link_lost(self, time_s: float) -> bool:
        return bool(self.active("valve_link_lost", time_s))

    def meter_stopped(self, time_s: float) -> bool:
        return bool(self.active("meter_stopped", time_s))

    def solar_factor(self, time_s: float) -> np.ndarray:
        """Factor (R,) on each room's solar gains in the raw step from ``time_s``."""
        factor = np.ones(len(self.rooms))
        for fault in self.active("blinds_opened", time_s):
            if fault.room is None:
                factor *= fault.params["factor"]
            else:
                factor[self.rooms.index(fault.room)] *= fault.params["factor"]
        return factor

    def forecast_stopped(self, time_s: float) -> bool:
        return bool(self.active("forecast_stopped", time_s))

    def forecast_offset_k(self, time_s: float) -> float:
        return sum(f.params["offset_k"] for f in self.active("forecast_jump", time_s))

    def solver_time_limit_s(self, time_s: float) -> float | None:
        """The solver time limit a fault imposes at ``time_s``, s (None: none)."""
        active = self.active("solver_time_limit", time_s)
        return active[0].params["time_limit_s"] if active else None


class SolverTimeLimit:
    """Swaps a fault's time limit into an :class:`MpcController`'s solvers, and back."""

    def __init__(self) -> None:
        self._saved: tuple[Any, Any, Any, Any] | None = None

    def apply(self, mpc: Any, limit_s: float | None) -> None:
        """Impose ``limit_s`` on ``mpc`` (None: restore what it had)."""
        if not isinstance(mpc, MpcController):
            return
        if limit_s is not None and self._saved is None:
            # MpcController builds its solvers lazily from its config: swap in fresh ones
            # with the tiny limit and keep the originals (and their warm starts) for later.
            self._saved = (mpc, mpc.config, mpc._affine_solver, mpc._convex_solver)
            mpc.config = replace(mpc.config, time_limit_s=limit_s)
            mpc._affine_solver = None
            mpc._convex_solver = None
        elif limit_s is None and self._saved is not None:
            owner, config, affine, convex = self._saved
            owner.config, owner._affine_solver, owner._convex_solver = config, affine, convex
            self._saved = None

    def forget(self) -> None:
        """The controller was replaced: nothing to restore."""
        self._saved = None
