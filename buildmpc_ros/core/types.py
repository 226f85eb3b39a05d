"""Data types shared by the domain core: data sets, forecasts, affine predictions.

Conventions used throughout the core:

- time is UNIX time in seconds (UTC), ``float``; arrays of times are named ``time_s``;
- temperatures are in degrees Celsius (``*_c``), energies in joules (``*_j``), powers in watts
  (``*_w``), irradiance in W/m² (``*_w_m2``), durations in seconds (``*_s``);
- per-room arrays have the rooms on the last axis, in the order of ``room_names``;
- the control mode is ``MODE_HEATING`` (1) or ``MODE_COOLING`` (2); ``MODE_OFF`` is 0.

Nothing here imports ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MODE_OFF = 0
MODE_HEATING = 1
MODE_COOLING = 2
MODE_NAMES = {MODE_OFF: "off", MODE_HEATING: "heating", MODE_COOLING: "cooling"}


def mode_from_name(name: str) -> int:
    """Return the mode constant for ``"off"``, ``"heating"`` or ``"cooling"``."""
    for value, text in MODE_NAMES.items():
        if text == name:
            return value
    raise ValueError(f"mode must be one of {sorted(MODE_NAMES.values())}, got {name!r}")


def _as_2d(name: str, array: np.ndarray, rows: int, cols: int) -> np.ndarray:
    array = np.asarray(array, dtype=float)
    if array.shape != (rows, cols):
        raise ValueError(f"{name} must have shape ({rows}, {cols}), got {array.shape}")
    return array


def _as_1d(name: str, array: np.ndarray, rows: int) -> np.ndarray:
    array = np.asarray(array, dtype=float)
    if array.shape != (rows,):
        raise ValueError(f"{name} must have shape ({rows},), got {array.shape}")
    return array


@dataclass
class Dataset:
    """Measurements aligned on the control step, the training set of model identification.

    Row ``k`` holds what was known at the sample instant ``time_s[k]`` (the end of control
    step ``k-1``) and what was applied during the following step ``[time_s[k], time_s[k+1])``.

    Attributes
    ----------
    room_names : list of str, length R
    step_s : float
        Control step Δt in seconds; ``time_s`` is spaced by it (gaps are allowed and break
        the lag structure: rows whose lags cross a gap are dropped by feature builders).
    time_s : (K,) array
        Sample instants, UNIX seconds (UTC).
    temperature_c : (K, R) array
        Room temperature, mean over the step ending at ``time_s[k]``, °C.
    ambient_c : (K,) array
        Ambient temperature at ``time_s[k]`` (mean over the step ending there), °C.
    ghi_w_m2 : (K,) array
        Global horizontal irradiance, mean over the step ending at ``time_s[k]``, W/m².
    energy_j : (K, R) array
        Estimated thermal energy delivered to each room during ``[time_s[k], time_s[k+1])``
        (positive heats, negative cools), J.
    duty : (K, R) array
        Realised valve open fraction during ``[time_s[k], time_s[k+1])``, 0..1.
    supply_c : (K,) array
        Supply water temperature, mean over ``[time_s[k], time_s[k+1])``, °C.
    mode : (K,) int array
        ``MODE_HEATING`` or ``MODE_COOLING`` (``MODE_OFF`` when neither).
    neighbours : dict room -> list of rooms
        Measured rooms that share a wall with each room.
    latitude_deg, longitude_deg, altitude_m : float
        Site, for solar features.
    """

    room_names: list[str]
    step_s: float
    time_s: np.ndarray
    temperature_c: np.ndarray
    ambient_c: np.ndarray
    ghi_w_m2: np.ndarray
    energy_j: np.ndarray
    duty: np.ndarray
    supply_c: np.ndarray
    mode: np.ndarray
    neighbours: dict[str, list[str]] = field(default_factory=dict)
    latitude_deg: float = 45.0
    longitude_deg: float = 8.0
    altitude_m: float = 250.0

    def __post_init__(self) -> None:
        if not self.room_names:
            raise ValueError("room_names must not be empty")
        if len(set(self.room_names)) != len(self.room_names):
            raise ValueError(f"room_names must be unique, got {self.room_names}")
        if not self.step_s > 0:
            raise ValueError(f"step_s must be positive, got {self.step_s}")
        self.time_s = np.asarray(self.time_s, dtype=float)
        if self.time_s.ndim != 1:
            raise ValueError(f"time_s must be 1-D, got shape {self.time_s.shape}")
        rows, cols = self.time_s.shape[0], len(self.room_names)
        self.temperature_c = _as_2d("temperature_c", self.temperature_c, rows, cols)
        self.energy_j = _as_2d("energy_j", self.energy_j, rows, cols)
        self.duty = _as_2d("duty", self.duty, rows, cols)
        self.ambient_c = _as_1d("ambient_c", self.ambient_c, rows)
        self.ghi_w_m2 = _as_1d("ghi_w_m2", self.ghi_w_m2, rows)
        self.supply_c = _as_1d("supply_c", self.supply_c, rows)
        self.mode = np.asarray(self.mode, dtype=np.int64)
        if self.mode.shape != (rows,):
            raise ValueError(f"mode must have shape ({rows},), got {self.mode.shape}")
        for room, others in self.neighbours.items():
            unknown = [r for r in [room, *others] if r not in self.room_names]
            if unknown:
                raise ValueError(f"neighbours name unknown rooms {unknown}")

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def room_index(self, room: str) -> int:
        try:
            return self.room_names.index(room)
        except ValueError:
            raise ValueError(f"unknown room {room!r}; rooms are {self.room_names}") from None

    def select(self, rows: np.ndarray | slice) -> Dataset:
        """Return the rows ``rows`` (a slice, an index array or a boolean mask) as a data set."""
        return Dataset(
            room_names=list(self.room_names),
            step_s=self.step_s,
            time_s=self.time_s[rows],
            temperature_c=self.temperature_c[rows],
            ambient_c=self.ambient_c[rows],
            ghi_w_m2=self.ghi_w_m2[rows],
            energy_j=self.energy_j[rows],
            duty=self.duty[rows],
            supply_c=self.supply_c[rows],
            mode=self.mode[rows],
            neighbours={k: list(v) for k, v in self.neighbours.items()},
            latitude_deg=self.latitude_deg,
            longitude_deg=self.longitude_deg,
            altitude_m=self.altitude_m,
        )

    ARRAY_FIELDS = (
        "time_s",
        "temperature_c",
        "ambient_c",
        "ghi_w_m2",
        "energy_j",
        "duty",
        "supply_c",
        "mode",
    )


@dataclass
class Forecast:
    """Disturbance forecast over the control horizon.

    Attributes
    ----------
    time_s : (N,) array
        Start of each horizon step k = 0..N-1, UNIX seconds (UTC); ``time_s[0]`` is now.
    step_s : float
        Horizon step Δt, s.
    ambient_c : (N,) array
        Mean ambient temperature over each step, °C.
    ghi_w_m2 : (N,) array
        Mean global horizontal irradiance over each step, W/m².
    supply_c : float
        Supply temperature expected over the horizon (last measured value), °C.
    mode : int
        ``MODE_HEATING`` or ``MODE_COOLING``.
    """

    time_s: np.ndarray
    step_s: float
    ambient_c: np.ndarray
    ghi_w_m2: np.ndarray
    supply_c: float
    mode: int

    def __post_init__(self) -> None:
        self.time_s = np.asarray(self.time_s, dtype=float)
        n = self.time_s.shape[0]
        self.ambient_c = _as_1d("ambient_c", self.ambient_c, n)
        self.ghi_w_m2 = _as_1d("ghi_w_m2", self.ghi_w_m2, n)
        if not self.step_s > 0:
            raise ValueError(f"step_s must be positive, got {self.step_s}")

    @property
    def horizon(self) -> int:
        return int(self.time_s.shape[0])


@dataclass
class AffinePrediction:
    """Predicted room temperatures as an affine function of the planned duty cycles.

    ``temperature_c[k, i] = offset_c[k, i] + sum_{j, m} gain_c[k, i, j, m] * duty[j, m]``
    for horizon steps k = 0..N-1 (the temperature at the *end* of step k) and rooms i;
    ``duty[j, m]`` is the duty cycle of room m in step j (only j <= k has an effect).

    Attributes
    ----------
    offset_c : (N, R) array, °C
    gain_c : (N, R, N, R) array, °C per unit duty
    """

    offset_c: np.ndarray
    gain_c: np.ndarray

    def __post_init__(self) -> None:
        self.offset_c = np.asarray(self.offset_c, dtype=float)
        if self.offset_c.ndim != 2:
            raise ValueError(f"offset_c must be (N, R), got shape {self.offset_c.shape}")
        n, r = self.offset_c.shape
        self.gain_c = _as_4d(self.gain_c, (n, r, n, r))

    @property
    def horizon(self) -> int:
        return int(self.offset_c.shape[0])

    @property
    def rooms(self) -> int:
        return int(self.offset_c.shape[1])

    def temperatures(self, duty: np.ndarray) -> np.ndarray:
        """Evaluate the prediction for ``duty`` of shape (N, R); returns (N, R) °C."""
        duty = np.asarray(duty, dtype=float)
        if duty.shape != self.offset_c.shape:
            raise ValueError(f"duty must have shape {self.offset_c.shape}, got {duty.shape}")
        return self.offset_c + np.einsum("kijm,jm->ki", self.gain_c, duty)


def _as_4d(array: np.ndarray, shape: tuple[int, int, int, int]) -> np.ndarray:
    array = np.asarray(array, dtype=float)
    if array.shape != shape:
        raise ValueError(f"gain_c must have shape {shape}, got {array.shape}")
    return array
