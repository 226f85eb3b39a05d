"""A fault scenario: its faults, parsed from YAML or a mapping and validated field by field.

A bad field is refused with a :class:`ValueError` naming it (``faults[2].duration_h``) and
the values allowed, so the tools can print one line for it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults.kinds import FAULT_KINDS, GATE_ALL, SENSOR_KINDS
from buildmpc_ros.core.sensing import QUALITY_NAMES, QUALITY_OK
from buildmpc_ros.core.units import HOUR_S

if TYPE_CHECKING:
    from buildmpc_ros.core.faults.injector import FaultInjector
    from buildmpc_ros.core.loop_hooks import Controller
    from buildmpc_ros.core.plant import ThermalPlant

#: The fields of a fault entry that are not parameters of its kind.
_FIELDS = ("kind", "start", "duration_h", "room")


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
            begin = float(run_start_s) + HOUR_S * float(self.start)
        return begin, begin + HOUR_S * self.duration_h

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
    def from_dict(cls, document: Mapping[str, Any] | Sequence[Any]) -> FaultScenario:
        """Parse ``{faults: [...], unusable_quality: [...]}`` (or just the list of faults).

        Raises
        ------
        ValueError
            Naming the field (``faults[2].duration_h``) and the allowed values.
        """
        if isinstance(document, Mapping):
            unknown = sorted(set(document) - {"faults", "unusable_quality"})
            if unknown:
                raise ValueError(
                    f"{unknown[0]}: unknown scenario key (keys: faults, unusable_quality)"
                )
            entries = document.get("faults", [])
            gate = document.get("unusable_quality", []) or []
        elif isinstance(document, Sequence) and not isinstance(document, str):
            entries, gate = document, []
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
        self, config: LoopConfig, plant: ThermalPlant, start_s: float, controller: Controller
    ) -> FaultInjector:
        """The :class:`~buildmpc_ros.core.loop_hooks.LoopHooks` that play this scenario in
        :func:`~buildmpc_ros.core.simulation.simulate`."""
        # Imported here: the injector builds on this module, not the other way round.
        from buildmpc_ros.core.faults.injector import FaultInjector

        return FaultInjector(self, config, plant, start_s, controller)
