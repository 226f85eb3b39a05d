"""The fault kinds: their fields and parameters, and what the nodes do about each.

:data:`FAULT_KINDS` is what a scenario is validated against (:mod:`.scenario`);
:data:`NODE_BEHAVIOUR` is the package's table in short, for ``buildmpc faults``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from buildmpc_ros.core.sensing import QUALITY_NAMES, QUALITY_OK

#: Qualities a gate may list: every flag but ok.
GATE_ALL = tuple(code for code in QUALITY_NAMES if code != QUALITY_OK)
SENSOR_KINDS = ("sensor_freeze", "sensor_drift", "sensor_nan", "sensor_silent")


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of a fault kind: its default and the lowest value allowed."""

    default: float | None  # None: required
    low: float  # allowed range, inclusive unless noted
    low_open: bool
    unit: str


@dataclass(frozen=True)
class KindSpec:
    """One fault kind: whether it takes a room, its parameters, and whether it may last 0 h."""

    room: str  # "required", "optional" or "none"
    parameters: dict[str, ParameterSpec]
    instant: bool  # duration_h may be 0
    summary: str


def _param(
    default: float | None, low: float = -math.inf, low_open: bool = False, unit: str = ""
) -> ParameterSpec:
    return ParameterSpec(default, low, low_open, unit)


FAULT_KINDS: dict[str, KindSpec] = {
    "valve_link_lost": KindSpec("none", {}, False, "the plant holds its valves"),
    "sensor_freeze": KindSpec("required", {}, False, "reading stays at its value at onset"),
    "sensor_drift": KindSpec(
        "required", {"rate_k_per_h": _param(None, unit="K/h")}, False, "reading drifts"
    ),
    "sensor_nan": KindSpec("required", {}, False, "readings are NaN"),
    "sensor_silent": KindSpec("required", {}, False, "no readings"),
    "meter_stopped": KindSpec("none", {}, False, "no heat meter samples"),
    "forecast_stopped": KindSpec("none", {}, False, "no new forecasts"),
    "forecast_jump": KindSpec(
        "none", {"offset_k": _param(None, unit="K")}, False, "ambient forecast offset"
    ),
    "blinds_opened": KindSpec(
        "optional", {"factor": _param(3.0, low=0.0)}, False, "solar gains multiplied"
    ),
    "solver_time_limit": KindSpec(
        "none",
        {"time_limit_s": _param(1e-6, low=0.0, low_open=True, unit="s")},
        False,
        "tiny solver time limit",
    ),
    "controller_restart": KindSpec("none", {}, True, "controller down, then rebuilt empty"),
    "clock_jump_back": KindSpec(
        "none",
        {"seconds": _param(3600.0, low=0.0, low_open=True, unit="s")},
        False,
        "reading stamps jump back",
    ),
}
#: Per kind: (what the nodes do, what the operator sees); the module table in short.
NODE_BEHAVIOUR: dict[str, tuple[str, str]] = {
    "valve_link_lost": (
        "plant_simulator holds the valves it last applied; valve_driver and controller carry "
        "on; energy_estimator books the held states",
        "plant_simulator warning (lost commands); no flag in DutyCycles / MpcPlan",
    ),
    "sensor_freeze": (
        "sensor_node accepts the readings; the controller gets the frozen value",
        "RoomStates.quality frozen after freeze_after_s (6 h); no log line",
    ),
    "sensor_drift": (
        "nothing detects it; the loop regulates the drifted reading",
        "nothing",
    ),
    "sensor_nan": (
        "aggregator drops the NaN, holds the last good value; the controller gets it "
        "(gate: NaN → MPC fallback)",
        "sensor_node warning; RoomStates.quality invalid",
    ),
    "sensor_silent": (
        "sensor_node closes the steps without the room, value held; the controller gets it "
        "(gate: NaN → MPC fallback)",
        "sensor_node warning; RoomStates.quality stale",
    ),
    "meter_stopped": (
        "no RoomEnergy; mpc_node keeps the last metered mode and, without the energy rows, "
        "falls back to the hysteresis law until the model's lags are valid again",
        "energy_estimator warning; fallback / recovery log lines; DutyCycles.fallback",
    ),
    "forecast_stopped": (
        "the MPC's last forecast is stale (max_input_age_s < step) → hysteresis fallback",
        "fallback / recovery log lines; DutyCycles.fallback; MpcPlan.fallback_reason",
    ),
    "forecast_jump": ("nothing detects it; the MPC plans on the wrong ambient", "nothing"),
    "blinds_opened": (
        "nothing detects it; feedback corrects what the actuators can",
        "nothing (rooms warmer)",
    ),
    "solver_time_limit": (
        "OSQP stops at the limit → hysteresis fallback",
        "fallback / recovery log lines; MpcPlan.status time_limit",
    ),
    "controller_restart": (
        "while down valve_driver closes the valves; restarted, the ARMAX waits for "
        "lags_required rows (fallback)",
        "valve_driver warning; fallback / recovery log lines",
    ),
    "clock_jump_back": (
        "sensor_node drops readings stamped before its last closed step; values held "
        "(gate: NaN → MPC fallback)",
        "sensor_node warning; RoomStates.quality stale",
    ),
}
