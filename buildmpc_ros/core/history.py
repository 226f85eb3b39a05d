"""Control-step data sets built from the loop's events, as they arrive.

The same builder turns a recorded bag into the training set, keeps the MPC's recent history,
and records the in-core simulation, so the three agree row for row (see :class:`Dataset` for
the alignment: row k holds the temperature of the step ending at ``time_s[k]`` and the
actuation of the step starting there).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.types import MODE_OFF, Dataset


@dataclass
class _Row:
    temperature_c: np.ndarray
    energy_j: np.ndarray
    duty: np.ndarray
    supply_c: float = math.nan
    mode: int = MODE_OFF


class DatasetBuilder:
    """Collect room states, weather observations and per-room energies into a Dataset.

    Parameters
    ----------
    room_names : list of str, length R
    step_s : float
        Control step Δt, s.
    neighbours : dict room -> list of rooms
    latitude_deg, longitude_deg, altitude_m : float
        Site, carried into the data set for solar features.
    max_rows : int, optional
        Keep only the most recent rows (the MPC's history); all rows if None.
    """

    def __init__(
        self,
        room_names: list[str],
        step_s: float,
        neighbours: dict[str, list[str]] | None = None,
        latitude_deg: float = 45.0,
        longitude_deg: float = 8.0,
        altitude_m: float = 250.0,
        max_rows: int | None = None,
    ) -> None:
        if not step_s > 0:
            raise ValueError(f"step_s must be positive, got {step_s}")
        if max_rows is not None and max_rows < 1:
            raise ValueError(f"max_rows must be >= 1, got {max_rows}")
        self.room_names = list(room_names)
        self.step_s = float(step_s)
        self.neighbours = {k: list(v) for k, v in (neighbours or {}).items()}
        self.site = (float(latitude_deg), float(longitude_deg), float(altitude_m))
        self.max_rows = max_rows
        self._rows: OrderedDict[int, _Row] = OrderedDict()
        # Weather sums per step, keyed by the index of the step's END instant.
        self._weather: dict[int, list[float]] = {}

    def _key(self, time_s: float) -> int:
        return int(round(time_s / self.step_s))

    def _row(self, key: int) -> _Row:
        row = self._rows.get(key)
        if row is None:
            rooms = len(self.room_names)
            nan = np.full(rooms, math.nan)
            row = _Row(temperature_c=nan.copy(), energy_j=nan.copy(), duty=nan.copy())
            self._rows[key] = row
            if len(self._rows) > 1 and key < next(reversed(self._rows)):
                self._rows = OrderedDict(sorted(self._rows.items()))
            self._trim()
        return row

    def _trim(self) -> None:
        if self.max_rows is None:
            return
        while len(self._rows) > self.max_rows + 1:
            oldest, _ = self._rows.popitem(last=False)
            for key in [k for k in self._weather if k <= oldest]:
                del self._weather[key]

    def add_weather(self, time_s: float, ambient_c: float, ghi_w_m2: float) -> None:
        """A weather observation at ``time_s``; it counts in the step (t_k - Δt, t_k]."""
        if not (math.isfinite(ambient_c) and math.isfinite(ghi_w_m2)):
            return
        key = math.ceil(time_s / self.step_s - 1e-9)
        sums = self._weather.setdefault(key, [0.0, 0.0, 0.0])
        sums[0] += ambient_c
        sums[1] += ghi_w_m2
        sums[2] += 1.0

    def add_room_states(self, time_s: float, temperature_c: np.ndarray) -> None:
        """The room temperatures of the step ending at ``time_s`` (NaN where not usable)."""
        self._row(self._key(time_s)).temperature_c = np.asarray(temperature_c, dtype=float).copy()

    def add_energy(
        self,
        period_start_s: float,
        energy_j: np.ndarray,
        duty: np.ndarray,
        supply_c: float,
        mode: int,
    ) -> None:
        """The per-room energy and valve duty of the step starting at ``period_start_s``."""
        row = self._row(self._key(period_start_s))
        row.energy_j = np.asarray(energy_j, dtype=float).copy()
        row.duty = np.asarray(duty, dtype=float).copy()
        row.supply_c = float(supply_c)
        row.mode = int(mode)

    def __len__(self) -> int:
        return len(self._rows)

    def dataset(self, until_s: float | None = None, rows: int | None = None) -> Dataset:
        """The rows collected so far (up to ``until_s``, the last ``rows`` of them).

        Rows are the control instants seen; a missing piece of a row is NaN.
        """
        keys = list(self._rows)
        if until_s is not None:
            keys = [k for k in keys if k <= self._key(until_s)]
        if rows is not None:
            keys = keys[-rows:]
        rooms = len(self.room_names)
        count = len(keys)
        temperature = np.full((count, rooms), math.nan)
        energy = np.full((count, rooms), math.nan)
        duty = np.full((count, rooms), math.nan)
        supply = np.full(count, math.nan)
        mode = np.zeros(count, dtype=np.int64)
        ambient = np.full(count, math.nan)
        ghi = np.full(count, math.nan)
        for index, key in enumerate(keys):
            row = self._rows[key]
            temperature[index] = row.temperature_c
            energy[index] = row.energy_j
            duty[index] = row.duty
            supply[index] = row.supply_c
            mode[index] = row.mode
            sums = self._weather.get(key)
            if sums is not None and sums[2] > 0:
                ambient[index] = sums[0] / sums[2]
                ghi[index] = sums[1] / sums[2]
        latitude, longitude, altitude = self.site
        return Dataset(
            room_names=list(self.room_names),
            step_s=self.step_s,
            time_s=np.array(keys, dtype=float) * self.step_s,
            temperature_c=temperature,
            ambient_c=ambient,
            ghi_w_m2=ghi,
            energy_j=energy,
            duty=duty,
            supply_c=supply,
            mode=mode,
            neighbours=self.neighbours,
            latitude_deg=latitude,
            longitude_deg=longitude,
            altitude_m=altitude,
        )
