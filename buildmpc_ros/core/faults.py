"""Faults injected into the core closed loop, and what the loop does about each of them.

A :class:`FaultScenario` is a list of :class:`Fault` objects. Each fault has a ``kind``, a
``start`` (ISO 8601 UTC, or hours after the start of the run), a ``duration_h``, a ``room``
for the faults of one sensor, and the parameters of its kind.
:func:`~buildmpc_ros.core.simulation.simulate` takes a scenario (``faults=``) and injects each
fault where it happens in the node graph, through a :class:`FaultInjector`; with an empty
scenario the run is bit for bit the run without one. The injector also records what the nodes
would show an operator (:class:`FaultRecord`: quality flags, fallback onsets and recoveries,
the nodes' log lines, the valve states really applied, the true temperatures and energies),
and :func:`run_checks` / :func:`fault_effect` turn a run into the checks and numbers of
``buildmpc faults``.

Where each kind is injected and what the nodes do, as they are written ("gate": the optional
:attr:`FaultScenario.unusable_quality`, which hands the controller NaN instead of the value
the sensor aggregation holds for the listed qualities):

================== ============================= ============================================
kind               injected at                   the nodes, and what the operator sees
================== ============================= ============================================
valve_link_lost    plant input: the plant keeps  plant_simulator counts a lost command per
                   the valves it last applied    raw step and holds the valves (warning "no
                                                 valve command ... valves hold"); valve_driver
                                                 and controller carry on unaware; the energy
                                                 estimator allocates with the held (reported)
                                                 states. No flag in DutyCycles / MpcPlan.
sensor_freeze      reading of ``room``: the      accepted; after ``freeze_after_s`` (6 h)
                   value of the first reading    RoomStates.quality FROZEN. The controller
                   in the window                 gets the frozen value (gate: NaN, fallback
                                                 "missing temperature").
sensor_drift       reading + ``rate_k_per_h``    nothing detects it: quality OK, the loop
                   · (t − start)                 regulates a wrong temperature.
sensor_nan         reading NaN                   dropped ("temperature not finite", warning),
                                                 last good value held; quality INVALID once
                                                 it is older than ``stale_after_s``. The
                                                 controller gets the held value (gate: NaN,
                                                 fallback until the model's lags are valid).
sensor_silent      no reading from ``room``      sensor_node closes the steps without the
                                                 room (warning "no reading from"), STALE,
                                                 value held; controller as for sensor_nan.
meter_stopped      no heat meter sample          no RoomEnergy (after more than 2 h the first
                                                 one after the meter returns is invalid: the
                                                 unmatched valve states overflowed). mpc_node
                                                 keeps the mode of the last RoomEnergy; the
                                                 missing energy rows make the ARMAX fall back
                                                 ("predictor raised ... actuator data") to
                                                 the hysteresis law in that mode until the
                                                 lags are valid again; log at onset and
                                                 recovery. The hysteresis node keeps the
                                                 last metered mode.
forecast_stopped   no new forecast; the          stale → MPC fallback "stale forecast" at the
                   controller keeps the last,    first instant without a fresh one
                   stamped when issued           (``max_input_age_s`` 600 s < step 1800 s);
                                                 log at onset and recovery, DutyCycles.
                                                 fallback, MpcPlan.fallback_reason (mpc_node
                                                 keeps the last forecast it got).
forecast_jump      ambient forecast              nothing detects it; the MPC plans on it.
                   + ``offset_k``
blinds_opened      plant: solar gains            nothing detects it; rooms warmer than the
                   × ``factor`` (``room`` or     model predicts, feedback corrects.
                   all rooms)
solver_time_limit  the MPC's solver gets         OSQP stops at the limit → fallback "solver
                   ``time_limit_s`` (1 µs)       status time_limit", MpcPlan.status
                                                 TIME_LIMIT; log at onset and recovery.
controller_restart controller down for           while down no DutyCycles: valve_driver waits
                   ``duration_h`` (0: instant),  ``duty_timeout_s`` and closes the valves
                   then rebuilt new: state and   (warning). Then: history empty, the ARMAX
                   history lost                  needs ``lags_required`` rows → fallback
                                                 "predictor raised ... history needs".
clock_jump_back    stamps of the readings        sensor_node drops readings stamped before
                   ``seconds`` in the past       its last closed step (warning); rooms STALE,
                                                 values held, no crash; gate as sensor_nan.
================== ============================= ============================================

The nodes play the same faults themselves (``faults.scenario_file``, through
:class:`FaultSchedule`): plant_simulator the valve link, sensors, reading stamps, heat meter
and blinds; forecast_node the forecasts; mpc_node the solver time limit. A
``controller_restart`` is a restart of the mpc_node process. ``test/tools/test_faults_graph.py``
shows the node graph under a scenario giving this loop's run, bit for bit.

The MPC's fallback is logged once at onset ("fallback to hysteresis: <reason>") and once at
recovery ("MPC recovered from fallback") from ``ControlDecision.fallback_started`` /
``recovered``; :attr:`FaultRecord.log` holds those lines and the other nodes' warnings (once
per episode; the nodes throttle theirs in wall time).
"""

from __future__ import annotations

import copy
import math
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig, format_time, parse_time
from buildmpc_ros.core.metrics import (
    J_PER_KWH,
    comfort_violation_kh,
    sample_weights_s,
    violation_k,
)
from buildmpc_ros.core.mpc.controller import MpcController
from buildmpc_ros.core.mpc.policy import MpcPolicy, forecast_at
from buildmpc_ros.core.sensing import QUALITY_NAMES, QUALITY_OK
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, Dataset

if TYPE_CHECKING:
    from buildmpc_ros.core.plant import PlantStep, ThermalPlant
    from buildmpc_ros.core.sensing import RoomStateAggregator, RoomStateSample
    from buildmpc_ros.core.simulation import SimulationResult

__all__ = [
    "FAULT_KINDS",
    "NODE_BEHAVIOUR",
    "Check",
    "Fault",
    "FaultEffect",
    "FaultInjector",
    "FaultRecord",
    "FaultScenario",
    "FaultSchedule",
    "SENSOR_KINDS",
    "SolverTimeLimit",
    "TruthKpis",
    "fault_effect",
    "fallback_flags",
    "run_checks",
]

#: Unmatched valve-state messages the energy_estimator keeps (``_MAX_PENDING``); beyond,
#: it drops the oldest and marks its next RoomEnergy invalid.
ESTIMATOR_MAX_PENDING = 120
#: Qualities a gate may list: every flag but ok.
GATE_ALL = tuple(code for code in QUALITY_NAMES if code != QUALITY_OK)
SENSOR_KINDS = ("sensor_freeze", "sensor_drift", "sensor_nan", "sensor_silent")


@dataclass(frozen=True)
class _Parameter:
    default: float | None  # None: required
    low: float  # allowed range, inclusive unless noted
    low_open: bool
    unit: str


@dataclass(frozen=True)
class _Kind:
    room: str  # "required", "optional" or "none"
    parameters: dict[str, _Parameter]
    instant: bool  # duration_h may be 0
    summary: str


def _param(default: float | None, low: float = -math.inf, low_open: bool = False, unit: str = ""):
    return _Parameter(default, low, low_open, unit)


FAULT_KINDS: dict[str, _Kind] = {
    "valve_link_lost": _Kind("none", {}, False, "the plant holds its valves"),
    "sensor_freeze": _Kind("required", {}, False, "reading stays at its value at onset"),
    "sensor_drift": _Kind(
        "required", {"rate_k_per_h": _param(None, unit="K/h")}, False, "reading drifts"
    ),
    "sensor_nan": _Kind("required", {}, False, "readings are NaN"),
    "sensor_silent": _Kind("required", {}, False, "no readings"),
    "meter_stopped": _Kind("none", {}, False, "no heat meter samples"),
    "forecast_stopped": _Kind("none", {}, False, "no new forecasts"),
    "forecast_jump": _Kind(
        "none", {"offset_k": _param(None, unit="K")}, False, "ambient forecast offset"
    ),
    "blinds_opened": _Kind(
        "optional", {"factor": _param(3.0, low=0.0)}, False, "solar gains multiplied"
    ),
    "solver_time_limit": _Kind(
        "none",
        {"time_limit_s": _param(1e-6, low=0.0, low_open=True, unit="s")},
        False,
        "tiny solver time limit",
    ),
    "controller_restart": _Kind("none", {}, True, "controller down, then rebuilt empty"),
    "clock_jump_back": _Kind(
        "none",
        {"seconds": _param(3600.0, low=0.0, low_open=True, unit="s")},
        False,
        "reading stamps jump back",
    ),
}
_FIELDS = ("kind", "start", "duration_h", "room")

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


@dataclass(frozen=True)
class Fault:
    """One fault.

    Attributes
    ----------
    kind : str
        One of :data:`FAULT_KINDS`.
    start : float or str
        Hours after the start of the run (a number >= 0) or an ISO 8601 date-time (UTC
        unless it carries an offset).
    duration_h : float
        Length of the fault, h (> 0; ``controller_restart`` also takes 0: its downtime).
    room : str or None
        The room of a sensor fault (required), or of ``blinds_opened`` (optional: all rooms).
    params : mapping of str to float
        The kind's parameters (defaults filled in): ``rate_k_per_h`` (sensor_drift, K/h),
        ``offset_k`` (forecast_jump, K), ``factor`` (blinds_opened, 3), ``time_limit_s``
        (solver_time_limit, 1e-6 s), ``seconds`` (clock_jump_back, 3600 s).
    """

    kind: str
    start: float | str
    duration_h: float
    room: str | None = None
    params: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._validate("fault")

    def _validate(self, where: str) -> None:
        spec = FAULT_KINDS.get(self.kind) if isinstance(self.kind, str) else None
        if spec is None:
            raise ValueError(
                f"{where}.kind: unknown fault kind {self.kind!r}; allowed: "
                f"{', '.join(sorted(FAULT_KINDS))}"
            )
        start = self.start
        if isinstance(start, str):
            try:
                parse_time(start)
            except ValueError:
                raise ValueError(
                    f"{where}.start: {start!r} is neither an ISO 8601 date-time nor a number "
                    "of hours after the run start"
                ) from None
        elif isinstance(start, bool) or not isinstance(start, (int, float)):
            raise ValueError(
                f"{where}.start must be hours after the run start (a number) or an ISO 8601 "
                f"date-time, got {start!r}"
            )
        elif not (math.isfinite(start) and start >= 0.0):
            raise ValueError(f"{where}.start must be >= 0 hours after the run start, got {start}")
        else:
            object.__setattr__(self, "start", float(start))
        duration = self.duration_h
        if isinstance(duration, bool) or not isinstance(duration, (int, float)):
            raise ValueError(f"{where}.duration_h must be a number of hours, got {duration!r}")
        low_ok = duration >= 0.0 if spec.instant else duration > 0.0
        if not (math.isfinite(duration) and low_ok):
            bound = ">= 0" if spec.instant else "> 0"
            raise ValueError(f"{where}.duration_h must be {bound} for {self.kind}, got {duration}")
        object.__setattr__(self, "duration_h", float(duration))
        if spec.room == "required" and not self.room:
            raise ValueError(f"{where}.room is required for {self.kind}")
        if spec.room == "none" and self.room is not None:
            raise ValueError(f"{where}.room: {self.kind} does not take a room")
        if self.room is not None and not isinstance(self.room, str):
            raise ValueError(f"{where}.room must be a room name, got {self.room!r}")
        params = dict(self.params or {})
        unknown = sorted(set(params) - set(spec.parameters))
        if unknown:
            allowed = ", ".join(sorted(spec.parameters)) or "none"
            raise ValueError(
                f"{where}.{unknown[0]}: not a parameter of {self.kind} (parameters: {allowed})"
            )
        checked: dict[str, float] = {}
        for name, rule in spec.parameters.items():
            value = params.get(name, rule.default)
            if value is None:
                raise ValueError(f"{where}.{name} is required for {self.kind} ({rule.unit})")
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{where}.{name} must be a number, got {value!r}")
            value = float(value)
            too_low = value <= rule.low if rule.low_open else value < rule.low
            if not math.isfinite(value) or too_low:
                relation = ">" if rule.low_open else ">="
                limit = "" if rule.low == -math.inf else f" and {relation} {rule.low:g}"
                raise ValueError(f"{where}.{name} must be finite{limit}, got {value}")
            checked[name] = value
        object.__setattr__(self, "params", checked)

    @classmethod
    def from_dict(cls, entry: Mapping[str, Any], where: str = "fault") -> Fault:
        """Parse one fault: ``{kind, start, duration_h, room?, <parameters>...}``."""
        if not isinstance(entry, Mapping):
            raise ValueError(f"{where} must be a mapping with kind, start, duration_h")
        for name in ("kind", "start", "duration_h"):
            if name not in entry:
                raise ValueError(f"{where}.{name} is required")
        params = {k: v for k, v in entry.items() if k not in _FIELDS}
        try:
            return cls(
                entry["kind"], entry["start"], entry["duration_h"], entry.get("room"), params
            )
        except ValueError as error:
            text = str(error)
            raise ValueError(
                f"{where}{text[len('fault') :]}" if text.startswith("fault.") else text
            ) from None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "start": self.start}
        out["duration_h"] = self.duration_h
        if self.room is not None:
            out["room"] = self.room
        out.update(self.params)
        return out

    def window_s(self, run_start_s: float) -> tuple[float, float]:
        """``(start, end)`` of the fault, UNIX s, for a run starting at ``run_start_s``."""
        if isinstance(self.start, str):
            begin = parse_time(self.start)
        else:
            begin = float(run_start_s) + 3600.0 * float(self.start)
        return begin, begin + 3600.0 * self.duration_h

    @property
    def label(self) -> str:
        """Short name: ``kind``, ``kind(room)``, with the main parameter."""
        bits = [self.room] if self.room else []
        bits += [f"{k}={v:g}" for k, v in self.params.items()]
        return f"{self.kind}({', '.join(bits)})" if bits else self.kind


def _quality_code(value: Any, where: str) -> int:
    names = {name: code for code, name in QUALITY_NAMES.items()}
    if isinstance(value, str) and value in names:
        return names[value]
    if isinstance(value, int) and not isinstance(value, bool) and value in QUALITY_NAMES:
        return value
    raise ValueError(f"{where}: unknown quality {value!r}; allowed: {', '.join(names)}")


@dataclass(frozen=True)
class FaultScenario:
    """Faults of one run, and how the controller treats flagged room states.

    Attributes
    ----------
    faults : tuple of Fault
    unusable_quality : tuple of int
        ``QUALITY_*`` codes for which the controller gets NaN instead of the value the sensor
        aggregation holds (empty: as the nodes do now, any finite value is passed on).
    """

    faults: tuple[Fault, ...] = ()
    unusable_quality: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        faults = tuple(self.faults)
        for index, fault in enumerate(faults):
            if not isinstance(fault, Fault):
                raise ValueError(f"faults[{index}] must be a Fault, got {type(fault).__name__}")
        object.__setattr__(self, "faults", faults)
        gate = tuple(sorted({_quality_code(q, "unusable_quality") for q in self.unusable_quality}))
        if QUALITY_OK in gate:
            raise ValueError("unusable_quality must not list ok")
        object.__setattr__(self, "unusable_quality", gate)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Sequence[Any]) -> FaultScenario:
        """Parse ``{faults: [...], unusable_quality: [...]}`` (or just the list of faults).

        Raises
        ------
        ValueError
            Naming the field (``faults[2].duration_h``) and the allowed values.
        """
        if isinstance(data, Mapping):
            unknown = sorted(set(data) - {"faults", "unusable_quality"})
            if unknown:
                raise ValueError(
                    f"{unknown[0]}: unknown scenario key (keys: faults, unusable_quality)"
                )
            entries = data.get("faults", [])
            gate = data.get("unusable_quality", []) or []
        elif isinstance(data, Sequence) and not isinstance(data, str):
            entries, gate = data, []
        else:
            raise ValueError("a fault scenario must be a mapping with 'faults' or a list")
        if not isinstance(entries, Sequence) or isinstance(entries, str):
            raise ValueError("faults must be a list of faults")
        if not isinstance(gate, Sequence) or isinstance(gate, str):
            raise ValueError("unusable_quality must be a list of quality names")
        faults = tuple(
            Fault.from_dict(entry, f"faults[{index}]") for index, entry in enumerate(entries)
        )
        codes = tuple(
            _quality_code(q, f"unusable_quality[{index}]") for index, q in enumerate(gate)
        )
        return cls(faults, codes)

    @classmethod
    def from_yaml(cls, source: str | Path) -> FaultScenario:
        """Parse a YAML file (a path) or YAML text (a ``str`` holding a newline)."""
        import yaml

        text = source if isinstance(source, str) and "\n" in source else None
        if text is None:
            path = Path(source)
            if not path.is_file():
                raise ValueError(f"scenario file not found: {path}")
            text = path.read_text()
        try:
            document = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"scenario is not valid YAML: {error}") from None
        return cls.from_dict(document if document is not None else {})

    def to_dict(self) -> dict[str, Any]:
        return {
            "faults": [fault.to_dict() for fault in self.faults],
            "unusable_quality": [QUALITY_NAMES[q] for q in self.unusable_quality],
        }

    def with_gate(self, qualities: Sequence[int] = GATE_ALL) -> FaultScenario:
        return replace(self, unusable_quality=tuple(qualities))

    def check(self, room_names: Sequence[str], run_start_s: float) -> None:
        """Check the rooms and that no two faults act on one target at once.

        Raises
        ------
        ValueError
            For an unknown room, or overlapping faults on one sensor (or of one kind).
        """
        rooms = list(room_names)
        targets = []
        for index, fault in enumerate(self.faults):
            if fault.room is not None and fault.room not in rooms:
                raise ValueError(
                    f"faults[{index}].room: {fault.room!r} is not a room of the building "
                    f"({', '.join(rooms)})"
                )
            target = ("sensor", fault.room) if fault.kind in SENSOR_KINDS else (fault.kind,)
            if fault.kind == "blinds_opened":
                continue  # factors of overlapping blinds faults multiply
            begin, end = fault.window_s(run_start_s)
            for other, (o_target, o_begin, o_end) in targets:
                if o_target == target and begin < o_end and o_begin < max(end, begin + 1e-6):
                    raise ValueError(
                        f"faults[{other}] and faults[{index}] act on the same "
                        f"{'sensor' if target[0] == 'sensor' else 'part'} at the same time"
                    )
            targets.append((index, (target, begin, end)))

    def injector(
        self, config: LoopConfig, plant: ThermalPlant, start_s: float, controller: Any
    ) -> FaultInjector:
        return FaultInjector(self, config, plant, start_s, controller)


class FaultSchedule:
    """The faults of a scenario as the parts of the loop play them, by sim time.

    ROS-free; used by the nodes (``faults.scenario_file``: plant_simulator plays the valve
    link, the sensors, the clock stamps of the readings, the heat meter and the blinds;
    forecast_node the forecasts; mpc_node the solver time limit) and by the core loop's
    :class:`FaultInjector`, so both inject the same faults the same way.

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

    def reading(self, room: str, time_s: float, value: float) -> float | None:
        """The raw reading of ``room`` at ``time_s`` (``value`` if healthy); None: silent."""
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
                    value += fault.params["rate_k_per_h"] * (time_s - begin) / 3600.0
        return value

    def reading_stamp_s(self, time_s: float) -> float:
        """The stamp the readings of ``time_s`` carry (earlier during a clock jump)."""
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


@dataclass
class FaultRecord:
    """What a run with faults showed, beyond its data set.

    Attributes
    ----------
    scenario : FaultScenario
    start_s : float
        Start of the run, UNIX s.
    windows_s : list of (float, float)
        ``(start, end)`` of each fault, UNIX s.
    raw_time_s : (S,) array
        Start of each raw step, UNIX s.
    valves_commanded, valves_applied : (S, R) bool arrays
        What the valve driver commanded and what the plant applied in each raw step.
    link_lost : (S,) bool array
        True in the raw steps whose command did not reach the plant.
    decision_time_s : (K,) array
        The control instants, UNIX s.
    controller_up : (K,) bool array
        False where no controller answered (it was down; the valve driver closed the valves).
    fallback_started, recovered : (K,) bool arrays
        The MPC's transitions (all False for controllers without a fallback).
    energy_mode : (K,) int array
        The mode of the RoomEnergy the controller got (the MPC decides for it; ``MODE_OFF``
        when there was none).
    quality : (K, R) uint8 array
        The room-state quality flags (``QUALITY_*``).
    truth : Dataset
        The run's data set with the true values: ``temperature_c`` the mean true air
        temperature over each step (ending at ``time_s[k]``), ``energy_j`` the true hydronic
        energy of the step starting there (the run's remainder in the last row), ``mode``
        the plant's mode of that step.
    solar_gain_w : (K, R) array
        Mean solar gain over the step starting at ``time_s[k]``, W.
    dropped_readings : dict of str to int
        Raw readings dropped by the sensor aggregation, per reason.
    log : list of (float, str, str, str)
        ``(time_s, level, node, text)``: the lines the nodes would log, once per episode.
    """

    scenario: FaultScenario
    start_s: float
    windows_s: list[tuple[float, float]]
    raw_time_s: np.ndarray
    valves_commanded: np.ndarray
    valves_applied: np.ndarray
    link_lost: np.ndarray
    decision_time_s: np.ndarray
    controller_up: np.ndarray
    fallback_started: np.ndarray
    recovered: np.ndarray
    energy_mode: np.ndarray
    quality: np.ndarray
    truth: Dataset
    solar_gain_w: np.ndarray
    dropped_readings: dict[str, int]
    log: list[tuple[float, str, str, str]]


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

    ``simulate`` calls, per raw step: :meth:`feed_sensors`, :meth:`meter_works`,
    :meth:`observe` (after the plant step) and :meth:`valves` / :meth:`before_step` (before
    it); per control instant: :meth:`room_states`, :meth:`energy_valid`, :meth:`forecast`,
    :meth:`decide`; at the end :meth:`finish`.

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
        controller: Any,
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
        self, aggregator: RoomStateAggregator, time_s: float, measured: np.ndarray
    ) -> None:
        """The sensor_node: raw readings (faulted) into the aggregator."""
        stamp = self.schedule.reading_stamp_s(time_s)
        for i, room in enumerate(self.rooms):
            reading = self.schedule.reading(room, time_s, float(measured[i]))
            silent = reading is None
            value = math.nan if silent else reading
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

    def meter_works(self, time_s: float) -> bool:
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

    def valves(self, time_s: float, commanded: np.ndarray) -> np.ndarray:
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

    def before_step(self, time_s: float) -> None:
        """Set the plant's solar gain factor for the raw step from ``time_s``."""
        factor = self.schedule.solar_factor(time_s)
        if not np.array_equal(factor, self._solar_factor):
            self._solar_factor = factor
            self.plant.solar_gain_factor = 1.0 if np.all(factor == 1.0) else factor

    def observe(self, step: PlantStep) -> None:
        """Accumulate the true values of a plant step."""
        self._sum_temp += step.air_temperature_c
        self._sum_energy += step.hydronic_power_w * self.plant.step_s
        self._sum_solar += step.solar_gain_w
        self._count += 1

    # -- control instant -------------------------------------------------------------------
    def room_states(
        self, time_s: float, sample: RoomStateSample, temperature: np.ndarray
    ) -> np.ndarray:
        """Record the step's quality and truth; return what the controller gets."""
        self._close_truth(time_s)
        self._last_closed_s = time_s
        self._quality.append(np.asarray(sample.quality, dtype=np.uint8).copy())
        gate = self.scenario.unusable_quality
        if gate:
            temperature = np.where(np.isin(sample.quality, gate), math.nan, temperature)
        return temperature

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

    def forecast(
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

    def decide(self, context: Any, issued_s: float) -> tuple[np.ndarray, dict, bool]:
        """The controller's decision at ``context.time_s``.

        Returns
        -------
        duty : (R,) array
        report : dict
            The controller's ``last_report`` (or the valve driver's default when down).
        up : bool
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


# ---------------------------------------------------------------------------- analysis
@dataclass(frozen=True)
class Check:
    """One property a run must have."""

    name: str
    passed: bool
    detail: str


def control_instants(config: LoopConfig, start_s: float, end_s: float) -> np.ndarray:
    """The control instants in ``[start_s, end_s)`` on the raw grid from ``start_s``, UNIX s."""
    raw = np.arange(start_s, end_s - 1e-6, config.raw_step_s)
    return np.array([t for t in raw if config.is_control_instant(float(t))], dtype=float)


def expected_valves(
    config: LoopConfig,
    raw_time_s: np.ndarray,
    decision_time_s: np.ndarray,
    duty: np.ndarray,
    controller_up: np.ndarray,
) -> np.ndarray:
    """Valve states the PWM of the commanded duties gives in each raw step, (S, R) bool.

    Within the period of a decision at ``d`` the valve is open for the first
    ``round(duty · steps)`` raw steps (halves up); without a decision covering a raw step
    (before the first, or while no controller answered) every valve is closed.
    """
    steps = int(round(config.step_s / config.raw_step_s))
    on_steps = np.floor(np.asarray(duty, float) * steps + 0.5)
    out = np.zeros((len(raw_time_s), on_steps.shape[1] if on_steps.ndim == 2 else 0), bool)
    index = np.searchsorted(decision_time_s, raw_time_s + 1e-6, side="right") - 1
    for s, (time_s, k) in enumerate(zip(raw_time_s, index, strict=True)):
        if k < 0 or not controller_up[k]:
            continue
        offset = int(round((time_s - decision_time_s[k]) / config.raw_step_s))
        if offset < steps:
            out[s] = offset < on_steps[k]
    return out


def run_checks(result: SimulationResult, config: LoopConfig, end_s: float) -> list[Check]:
    """The properties every run must keep, whatever the fault.

    - every commanded duty cycle finite and in [0, 1];
    - a decision at every control instant (by the controller, or the valve driver's closed
      valves while it is down), each for every room;
    - one data row per control instant (its parts NaN where a fault lost them);
    - the valves applied in every raw step are the PWM of the commanded duty, or the held
      state while the valve link is lost.
    """
    record = result.faults
    if record is None:
        raise ValueError("run_checks needs a run simulated with a fault scenario")
    rooms = len(config.room_names)
    duty = np.asarray(result.duty_commanded, dtype=float)
    checks = []
    bad = ~np.isfinite(duty) | (duty < 0.0) | (duty > 1.0)
    checks.append(
        Check(
            "duty finite and in [0, 1]",
            duty.ndim == 2 and not bad.any(),
            f"{int(bad.sum())} bad values in {duty.size}",
        )
    )
    instants = control_instants(config, record.start_s, end_s)
    same = len(record.decision_time_s) == len(instants) and np.allclose(
        record.decision_time_s, instants, atol=1e-3
    )
    decided = (
        same and duty.shape == (len(instants), rooms) and len(result.decisions) == len(instants)
    )
    down = int((~record.controller_up).sum())
    checks.append(
        Check(
            "a decision at every control instant",
            bool(decided),
            f"{len(result.decisions)} decisions for {len(instants)} instants"
            + (f" ({down} by the valve driver: controller down)" if down else ""),
        )
    )
    data = result.dataset
    rows_ok = len(data) == len(instants) and np.allclose(data.time_s, instants, atol=1e-3)
    checks.append(
        Check(
            "one data row per control instant",
            bool(rows_ok),
            f"{len(data)} rows for {len(instants)} instants",
        )
    )
    expected = expected_valves(
        config, record.raw_time_s, record.decision_time_s, duty, record.controller_up
    )
    applied = record.valves_applied
    ok_steps = np.all(applied == expected, axis=1)
    held_ok = np.ones(len(applied), dtype=bool)
    lost = record.link_lost
    for s in np.flatnonzero(lost):
        held = applied[s - 1] if s > 0 else np.zeros(rooms, dtype=bool)
        held_ok[s] = np.array_equal(applied[s], held)
    valves_ok = np.where(lost, held_ok, ok_steps)
    checks.append(
        Check(
            "valves follow the commanded PWM (held while the link is lost)",
            bool(valves_ok.all()),
            f"{int((~valves_ok).sum())} of {len(applied)} raw steps differ"
            + (f"; {int(lost.sum())} raw steps held" if lost.any() else ""),
        )
    )
    return checks


@dataclass(frozen=True)
class TruthKpis:
    """Comfort and energy of the true values of a run (all rooms summed).

    Attributes
    ----------
    violation_kh, below_kh, above_kh : float
        Comfort violation of the true temperatures against the schedule's bounds for the
        plant's mode, K·h: total, below the lower bound, above the upper bound.
    energy_kwh : float
        True hydronic heating plus cooling energy, kWh.
    pointwise_k : (K, R) array
        Violation at each control instant, K.
    """

    violation_kh: float
    below_kh: float
    above_kh: float
    energy_kwh: float
    pointwise_k: np.ndarray


def truth_kpis(record: FaultRecord, config: LoopConfig) -> TruthKpis:
    """The :class:`TruthKpis` of a run recorded with a fault scenario."""
    truth = record.truth
    lower = np.full(len(truth), math.nan)
    upper = np.full(len(truth), math.nan)
    # The plant is always heating or cooling; any other mode is judged as heating.
    heating = truth.mode != MODE_COOLING
    for mode, rows in ((MODE_HEATING, heating), (MODE_COOLING, ~heating)):
        if rows.any():
            lower[rows], upper[rows] = config.comfort.bounds(truth.time_s[rows], mode)
    temperature = truth.temperature_c
    violation = comfort_violation_kh(truth.time_s, temperature, lower, upper, step_s=truth.step_s)
    weights = sample_weights_s(truth.time_s, truth.step_s) / 3600.0
    below = np.nan_to_num(np.maximum(lower[:, None] - temperature, 0.0))
    above = np.nan_to_num(np.maximum(temperature - upper[:, None], 0.0))
    return TruthKpis(
        violation_kh=float(np.sum(violation)),
        below_kh=float(np.sum(weights @ below)),
        above_kh=float(np.sum(weights @ above)),
        energy_kwh=float(np.nansum(np.abs(truth.energy_j))) / J_PER_KWH,
        pointwise_k=np.nan_to_num(violation_k(temperature, lower[:, None], upper[:, None])),
    )


@dataclass
class FaultEffect:
    """What one fault did, against the fault-free run.

    Attributes
    ----------
    label : str
    window : (str, str)
        Start and end, ISO 8601 UTC.
    kpis, reference : TruthKpis
        Of the run and of the fault-free run.
    recovery_h : float or None
        Hours from the end of the fault to the first control instant at which the controller
        is out of fallback and every room's true temperature is within the bounds (or no
        further out than in the fault-free run, + 0.1 K); None if that never happens.
    fallback_steps : int
        Control instants in fallback from the fault's start on at which the fault-free run
        was not in fallback.
    reasons : list of (str, int)
        Their fallback reasons (numbers replaced by N) and counts, most frequent first.
    episodes, recoveries : int
        Fallback onsets ("fallback to hysteresis" log lines) and recoveries ("MPC recovered
        from fallback") from the fault's start on that the fault-free run does not have.
    qualities : dict of str to int
        Room-steps flagged per quality from the fault's start to its end + one step.
    lost_commands : int
        Raw steps whose valve command did not reach the plant.
    dropped_readings : dict of str to int
    log : list of str
        The log lines from the fault's start on that the fault-free run does not have.
    """

    label: str
    window: tuple[str, str]
    kpis: TruthKpis
    reference: TruthKpis
    recovery_h: float | None
    fallback_steps: int
    reasons: list[tuple[str, int]]
    episodes: int
    recoveries: int
    qualities: dict[str, int]
    lost_commands: int
    dropped_readings: dict[str, int]
    log: list[str]

    @property
    def violation_delta_kh(self) -> float:
        return self.kpis.violation_kh - self.reference.violation_kh

    @property
    def below_delta_kh(self) -> float:
        return self.kpis.below_kh - self.reference.below_kh

    @property
    def above_delta_kh(self) -> float:
        return self.kpis.above_kh - self.reference.above_kh

    @property
    def energy_delta_kwh(self) -> float:
        return self.kpis.energy_kwh - self.reference.energy_kwh


_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def fallback_flags(result: SimulationResult) -> np.ndarray:
    """(K,) bool: the control instants decided by a fallback."""
    return np.array([bool(d.get("fallback", False)) for d in result.decisions], dtype=bool)


def fault_effect(
    index: int,
    result: SimulationResult,
    reference: SimulationResult,
    config: LoopConfig,
    tolerance_k: float = 0.1,
) -> FaultEffect:
    """The numbers of fault ``index`` of ``result``'s scenario against ``reference``."""
    record, ref = result.faults, reference.faults
    if record is None or ref is None:
        raise ValueError("fault_effect needs runs simulated with a fault scenario")
    if not np.array_equal(record.decision_time_s, ref.decision_time_s):
        raise ValueError("the run and the reference must cover the same control instants")
    fault = record.scenario.faults[index]
    begin, end = record.windows_s[index]
    kpis, ref_kpis = truth_kpis(record, config), truth_kpis(ref, config)
    times = record.decision_time_s
    fallback, ref_fallback = fallback_flags(result), fallback_flags(reference)
    after = times >= begin - 1e-6
    caused = fallback & ~ref_fallback & after
    reasons = Counter(
        _NUMBER.sub("N", str(result.decisions[k].get("fallback_reason", "")))
        for k in np.flatnonzero(caused)
    )
    worse = np.any(kpis.pointwise_k > ref_kpis.pointwise_k + tolerance_k, axis=1)
    ok = ~fallback & ~worse & record.controller_up
    candidates = np.flatnonzero((times >= end - 1e-6) & ok)
    recovery = float((times[candidates[0]] - end) / 3600.0) if candidates.size else None
    span = (times >= begin - 1e-6) & (times <= end + config.step_s + 1e-6)
    flags = record.quality[span]
    qualities = {
        QUALITY_NAMES[int(code)]: int(np.sum(flags == code))
        for code in np.unique(flags)
        if code != QUALITY_OK
    }
    ref_log = set(ref.log)
    log = [
        f"{format_time(t)} {level} [{node}] {text}"
        for t, level, node, text in record.log
        if t >= begin - 1e-6 and (t, level, node, text) not in ref_log
    ]
    return FaultEffect(
        label=fault.label,
        window=(format_time(begin), format_time(end)),
        kpis=kpis,
        reference=ref_kpis,
        recovery_h=recovery,
        fallback_steps=int(caused.sum()),
        reasons=reasons.most_common(),
        episodes=int(np.sum(record.fallback_started & ~ref.fallback_started & after)),
        recoveries=int(np.sum(record.recovered & ~ref.recovered & after)),
        qualities=qualities,
        lost_commands=int(record.link_lost.sum()),
        dropped_readings=dict(record.dropped_readings),
        log=log,
    )
