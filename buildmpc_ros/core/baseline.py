"""The hysteresis baseline with its set point source and mode selection, as one controller."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.hysteresis import Hysteresis
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_OFF, mode_from_name

SETPOINT_SOURCES = ("occupant", "schedule")


@dataclass
class BaselineController:
    """Hysteresis on each room, with the occupant's set point or the comfort schedule's.

    Parameters
    ----------
    config : LoopConfig
    band_k : float
        Hysteresis band, K.
    setpoint_source : {"occupant", "schedule"}
        "occupant": fixed set points (the building's baseline); "schedule": the set point that
        follows the MPC's comfort schedule (tells savings from prediction apart from savings
        from relaxed bounds).
    mode : {"auto", "heating", "cooling"}
        "auto" follows the mode reported by the heat meter.
    """

    config: LoopConfig
    band_k: float = 1.0
    setpoint_source: str = "occupant"
    mode: str = "auto"

    def __post_init__(self) -> None:
        if self.setpoint_source not in SETPOINT_SOURCES:
            raise ValueError(
                f"hysteresis.setpoint_source must be one of {SETPOINT_SOURCES}, "
                f"got {self.setpoint_source!r}"
            )
        if self.mode != "auto":
            self._fixed_mode = mode_from_name(self.mode)
        self.hysteresis = Hysteresis(self.config.room_names, MODE_HEATING, self.band_k)

    @classmethod
    def from_dict(cls, config: LoopConfig, params: dict[str, Any]) -> BaselineController:
        unknown = set(params) - {"band_k", "setpoint_source", "mode"}
        if unknown:
            raise ValueError(f"unknown parameter hysteresis.{sorted(unknown)[0]}")
        return cls(config, **params)

    @property
    def name(self) -> str:
        return "hysteresis" if self.setpoint_source == "occupant" else "hysteresis_schedule"

    def resolve_mode(self, reported_mode: int) -> int:
        if self.mode != "auto":
            return self._fixed_mode
        return reported_mode if reported_mode in (MODE_HEATING, MODE_COOLING) else MODE_OFF

    def setpoint_c(self, time_s: float, mode: int) -> float:
        if self.setpoint_source == "occupant":
            return self.config.setpoint.for_mode(mode)
        return float(self.config.comfort.setpoint(np.array([time_s]), mode, self.band_k)[0])

    def update(self, time_s: float, temperature_c: np.ndarray, reported_mode: int) -> np.ndarray:
        """Duty cycles (0 or 1) per room for the control step starting at ``time_s``."""
        mode = self.resolve_mode(reported_mode)
        if mode == MODE_OFF:
            return self.hysteresis.update(temperature_c, 0.0, MODE_OFF)
        return self.hysteresis.update(temperature_c, self.setpoint_c(time_s, mode), mode)

    def decide(self, context) -> np.ndarray:
        """The :class:`~buildmpc_ros.core.simulation.Controller` interface."""
        return self.update(context.time_s, context.temperature_c, context.mode)


__all__ = ["BaselineController", "MODE_COOLING", "MODE_HEATING", "SETPOINT_SOURCES"]
