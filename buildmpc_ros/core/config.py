"""The configuration every node of one building shares, parsed from nested parameters.

A params file holds it under ``/**: ros__parameters:`` so every node sees the same building::

    building: {...}        # BuildingConfig.to_dict()
    control: {step_s: 1800.0, horizon_steps: 12}
    comfort: {...}         # ComfortSchedule.to_dict()
    setpoint: {heating_c: 22.0, cooling_c: 24.0}
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass, field
from typing import Any

from buildmpc_ros.core.building import BuildingConfig, default_building
from buildmpc_ros.core.comfort import ComfortSchedule, OccupantSetpoint, default_comfort


@dataclass(frozen=True)
class LoopConfig:
    """Building, control step, horizon, comfort schedule and occupant set points.

    Attributes
    ----------
    building : BuildingConfig
    step_s : float
        Control step Δt, s; a whole multiple of the raw step.
    horizon_steps : int
        MPC / forecast horizon N in control steps.
    comfort : ComfortSchedule
    setpoint : OccupantSetpoint
    """

    building: BuildingConfig = field(default_factory=default_building)
    step_s: float = 1800.0
    horizon_steps: int = 12
    comfort: ComfortSchedule = field(default_factory=default_comfort)
    setpoint: OccupantSetpoint = field(default_factory=OccupantSetpoint)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_s) and self.step_s > 0):
            raise ValueError(f"control.step_s must be > 0, got {self.step_s}")
        ratio = self.step_s / self.raw_step_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control.step_s ({self.step_s}) must be a whole multiple of "
                f"building.raw_step_s ({self.raw_step_s})"
            )
        if int(self.horizon_steps) != self.horizon_steps or not 1 <= self.horizon_steps <= 1000:
            raise ValueError(
                f"control.horizon_steps must be an integer in [1, 1000], got {self.horizon_steps}"
            )

    @property
    def raw_step_s(self) -> float:
        return float(self.building.raw_step_s)

    @property
    def room_names(self) -> list[str]:
        return list(self.building.room_names)

    @property
    def weather_file(self) -> str:
        """The site's weather file (``building.weather_file``; empty: the packaged year)."""
        return self.building.weather_file

    def weather(self, override: str = ""):
        """The weather series of ``override`` or else of ``building.weather_file``.

        Raises
        ------
        FileNotFoundError, ValueError
            One line naming the file and the problem.
        """
        from buildmpc_ros.core.weather import weather_for

        return weather_for(override or self.weather_file)

    def is_control_instant(self, time_s: float) -> bool:
        """True if ``time_s`` is a control sample instant (a whole multiple of ``step_s``)."""
        ratio = time_s / self.step_s
        return abs(ratio - round(ratio)) * self.step_s < 1e-3

    @classmethod
    def from_dict(cls, params: dict[str, Any]) -> LoopConfig:
        """Parse the shared sections of a node's nested parameters; missing ones take defaults.

        Raises
        ------
        ValueError
            Naming the parameter and the allowed range.
        """
        control = params.get("control", {}) or {}
        unknown = set(control) - {"step_s", "horizon_steps"}
        if unknown:
            raise ValueError(f"unknown parameters control.{sorted(unknown)[0]}")
        kwargs: dict[str, Any] = {}
        for section, parse in (
            ("building", BuildingConfig.from_dict),
            ("comfort", ComfortSchedule.from_dict),
            ("setpoint", OccupantSetpoint.from_dict),
        ):
            if section in params:
                try:
                    kwargs[section] = parse(params[section])
                except (ValueError, TypeError) as error:
                    text = str(error)
                    raise ValueError(
                        text if text.startswith(section) else f"{section}: {text}"
                    ) from None
        if "step_s" in control:
            kwargs["step_s"] = _number("control.step_s", control["step_s"])
        if "horizon_steps" in control:
            kwargs["horizon_steps"] = control["horizon_steps"]
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        return {
            "building": self.building.to_dict(),
            "control": {"step_s": self.step_s, "horizon_steps": self.horizon_steps},
            "comfort": self.comfort.to_dict(),
            "setpoint": self.setpoint.to_dict(),
        }


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def parse_time(text: str) -> float:
    """ISO 8601 date or date-time (UTC unless an offset is given) → UNIX seconds.

    Raises
    ------
    ValueError
        If ``text`` is not an ISO 8601 date or date-time.
    """
    try:
        moment = dt.datetime.fromisoformat(str(text).replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"not an ISO 8601 date or time: {text!r}") from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=dt.UTC)
    return moment.timestamp()


def format_time(time_s: float) -> str:
    """UNIX seconds → ``YYYY-MM-DDTHH:MM:SSZ``."""
    return dt.datetime.fromtimestamp(time_s, dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
