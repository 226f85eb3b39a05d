"""The building's baseline controller: a per-room hysteresis (two-point) controller.

In standard operation the test bed regulates each room between an occupant-decided set point
and 1 °C below it when heating (above it when cooling), switching the valve fully on or off.
"""

from __future__ import annotations

import math

import numpy as np

from buildmpc_ros.core.types import MODE_HEATING, MODE_NAMES, MODE_OFF


def _check_mode(mode: int) -> int:
    if int(mode) not in MODE_NAMES:
        raise ValueError(f"mode must be one of {sorted(MODE_NAMES)}, got {mode}")
    return int(mode)


class Hysteresis:
    """Per-room hysteresis controller producing duty cycles 0.0 or 1.0.

    Heating: the valve opens when ``T < setpoint - band_k`` and closes when ``T > setpoint``;
    in between (edges included) it keeps its state. Cooling: the valve opens when
    ``T > setpoint + band_k`` and closes when ``T < setpoint``; in between it keeps its state.
    ``MODE_OFF`` keeps every valve closed. A change of mode resets every room to closed. A NaN
    (or infinite) temperature closes that room's valve for the step without changing its state,
    so the room resumes where it was once readings return.

    Parameters
    ----------
    room_names : list of str, length R
    mode : int
        ``MODE_HEATING``, ``MODE_COOLING`` or ``MODE_OFF``.
    band_k : float
        Width of the hysteresis band, K (positive).
    """

    def __init__(self, room_names: list[str], mode: int, band_k: float = 1.0) -> None:
        if not room_names:
            raise ValueError("room_names must not be empty")
        if len(set(room_names)) != len(room_names):
            raise ValueError(f"room_names must be unique, got {room_names}")
        band_k = float(band_k)
        if not (math.isfinite(band_k) and band_k > 0.0):
            raise ValueError(f"band_k must be positive and finite, got {band_k}")
        self.room_names = list(room_names)
        self.band_k = band_k
        self.mode = _check_mode(mode)
        self._on = np.zeros(len(self.room_names), dtype=bool)

    @property
    def state(self) -> np.ndarray:
        """(R,) bool array: the latched valve state of each room."""
        return self._on.copy()

    @state.setter
    def state(self, on: np.ndarray) -> None:
        on = np.asarray(on, dtype=bool)
        if on.shape != self._on.shape:
            raise ValueError(f"state must have shape {self._on.shape}, got {on.shape}")
        self._on = on.copy()

    def reset(self) -> None:
        """Close every valve (forget the latched states)."""
        self._on[:] = False

    def update(self, temperature_c: np.ndarray, setpoint_c: np.ndarray, mode: int) -> np.ndarray:
        """Advance the controller by one step.

        Parameters
        ----------
        temperature_c : (R,) array
            Room temperatures, °C (NaN allowed: that room's valve is closed for the step).
        setpoint_c : float or (R,) array
            Set points, °C (finite).
        mode : int
            Current ``MODE_*``; a change from the previous call resets the states.

        Returns
        -------
        (R,) float array
            Duty cycle per room, 0.0 or 1.0.
        """
        rooms = len(self.room_names)
        temperature = np.asarray(temperature_c, dtype=float)
        if temperature.shape != (rooms,):
            raise ValueError(f"temperature_c must have shape ({rooms},), got {temperature.shape}")
        setpoint = np.asarray(setpoint_c, dtype=float)
        if setpoint.shape not in ((), (rooms,)):
            raise ValueError(
                f"setpoint_c must be a scalar or shape ({rooms},), got {setpoint.shape}"
            )
        setpoint = np.broadcast_to(setpoint, (rooms,))
        if not np.isfinite(setpoint).all():
            raise ValueError(f"setpoint_c must be finite, got {setpoint_c}")
        mode = _check_mode(mode)
        if mode != self.mode:
            self.mode = mode
            self.reset()
        if mode == MODE_OFF:
            return np.zeros(rooms)

        valid = np.isfinite(temperature)
        # NaN compares False, so invalid rooms neither switch on nor off here.
        with np.errstate(invalid="ignore"):
            if mode == MODE_HEATING:
                switch_on = temperature < setpoint - self.band_k
                switch_off = temperature > setpoint
            else:  # MODE_COOLING
                switch_on = temperature > setpoint + self.band_k
                switch_off = temperature < setpoint
        self._on = np.where(switch_on & valid, True, np.where(switch_off & valid, False, self._on))
        return np.where(self._on & valid, 1.0, 0.0)
