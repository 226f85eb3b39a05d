"""Raw room-temperature readings to one checked room state per control step.

Raw readings (every minute or so, per room) are checked one by one (known room, finite value,
plausible range, plausible stamp) and buffered; at each control sample instant the readings of
the step are averaged per room and every room gets a quality flag, with the codes of
``msg/RoomStates.msg``.

A step closing at ``t`` collects the readings stamped in ``(t - step_s - late_tolerance_s, t]``
that have not been used by an earlier step; readings stamped after ``t`` wait for the next step.
The tolerance lets a reading stamped just before the previous close, but delivered after it,
count in the next step instead of being lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

QUALITY_OK = 0
"""Valid, fresh, in range."""
QUALITY_STALE = 1
"""No fresh valid reading within the staleness limit; last good value held."""
QUALITY_OUT_OF_RANGE = 2
"""No fresh valid reading; readings outside the plausible range were dropped; last good held."""
QUALITY_INVALID = 3
"""No fresh valid reading; NaN or infinite readings were dropped; last good value held."""
QUALITY_MISSING = 4
"""No valid reading ever received; the temperature is NaN."""
QUALITY_FROZEN = 5
"""Fresh, but the reading has not changed for longer than the freeze limit."""

QUALITY_NAMES = {
    QUALITY_OK: "ok",
    QUALITY_STALE: "stale",
    QUALITY_OUT_OF_RANGE: "out_of_range",
    QUALITY_INVALID: "invalid",
    QUALITY_MISSING: "missing",
    QUALITY_FROZEN: "frozen",
}

# Reasons returned by RoomStateAggregator.add_reading for a dropped reading.
REASON_UNKNOWN_ROOM = "unknown room"
REASON_BAD_STAMP = "stamp not finite"
REASON_FUTURE = "stamp in the future"
REASON_LATE = "stamp too old"
REASON_NOT_FINITE = "temperature not finite"
REASON_OUT_OF_RANGE = "temperature out of range"


@dataclass
class RoomStateSample:
    """The room states of one control step.

    Attributes
    ----------
    time_s : float
        End of the step (the control sample instant), UNIX s.
    temperature_c : (R,) array
        Mean of the step's valid readings, °C; the last good reading when the step had none;
        NaN if no valid reading was ever received.
    last_temperature_c : (R,) array
        Last valid raw reading (in the step, else the one held), °C; NaN if none ever.
    quality : (R,) uint8 array
        ``QUALITY_*`` per room.
    sample_count : (R,) uint32 array
        Valid readings averaged per room.
    room_names : list of str, length R
    period_s : float
        Averaging period (the control step), s.
    """

    time_s: float
    temperature_c: np.ndarray
    last_temperature_c: np.ndarray
    quality: np.ndarray
    sample_count: np.ndarray
    room_names: list[str] = field(default_factory=list)
    period_s: float = math.nan

    @property
    def ok(self) -> np.ndarray:
        """(R,) bool array: True where the quality is ``QUALITY_OK``."""
        return self.quality == QUALITY_OK


def _non_negative(name: str, value: float) -> float:
    value = float(value)
    if math.isnan(value) or value < 0.0:
        raise ValueError(f"{name} must be non-negative, got {value}")
    return value


class RoomStateAggregator:
    """Check raw readings and aggregate them to one state per room and control step.

    Parameters
    ----------
    room_names : list of str, length R
    step_s : float
        Control step, s.
    min_c, max_c : float
        Plausible range of a reading, °C; readings outside are dropped.
    stale_after_s : float
        A room whose last valid reading is older than this at the close of a step is not fresh.
    freeze_after_s : float
        A fresh room whose reading has not changed (by more than ``freeze_tolerance_c``) for
        longer than this is flagged ``QUALITY_FROZEN``; ``math.inf`` disables the check.
    freeze_tolerance_c : float
        Change below which a reading counts as unchanged, °C.
    late_tolerance_s : float
        How far before the previous close a reading may be stamped and still be accepted
        (it counts in the next step).
    future_tolerance_s : float
        How far after ``now_s`` (see :meth:`add_reading`) a reading may be stamped.
    """

    def __init__(
        self,
        room_names: list[str],
        step_s: float,
        min_c: float = -10.0,
        max_c: float = 50.0,
        stale_after_s: float = 600.0,
        freeze_after_s: float = 6 * 3600.0,
        freeze_tolerance_c: float = 0.0,
        late_tolerance_s: float = 60.0,
        future_tolerance_s: float = 60.0,
    ) -> None:
        if not room_names:
            raise ValueError("room_names must not be empty")
        if len(set(room_names)) != len(room_names):
            raise ValueError(f"room_names must be unique, got {room_names}")
        step_s = float(step_s)
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise ValueError(f"step_s must be positive and finite, got {step_s}")
        min_c, max_c = float(min_c), float(max_c)
        if not (math.isfinite(min_c) and math.isfinite(max_c) and min_c < max_c):
            raise ValueError(f"need finite min_c < max_c, got {min_c}, {max_c}")
        stale_after_s = float(stale_after_s)
        if not stale_after_s > 0.0:
            raise ValueError(f"stale_after_s must be positive, got {stale_after_s}")
        freeze_after_s = float(freeze_after_s)
        if not freeze_after_s > 0.0:
            raise ValueError(f"freeze_after_s must be positive, got {freeze_after_s}")
        self.room_names = list(room_names)
        self.step_s = step_s
        self.min_c = min_c
        self.max_c = max_c
        self.stale_after_s = stale_after_s
        self.freeze_after_s = freeze_after_s
        self.freeze_tolerance_c = _non_negative("freeze_tolerance_c", freeze_tolerance_c)
        self.late_tolerance_s = _non_negative("late_tolerance_s", late_tolerance_s)
        self.future_tolerance_s = _non_negative("future_tolerance_s", future_tolerance_s)
        self._index = {name: i for i, name in enumerate(self.room_names)}
        rooms = len(self.room_names)
        # Buffered valid readings and dropped-reading events: lists of (stamp, value / kind).
        self._readings: list[list[tuple[float, float]]] = [[] for _ in range(rooms)]
        self._drops: list[list[tuple[float, int]]] = [[] for _ in range(rooms)]
        self._last_close_s: float | None = None
        self._last_stamp = np.full(rooms, math.nan)
        self._last_value = np.full(rooms, math.nan)
        self._run_value = np.full(rooms, math.nan)
        self._run_start = np.full(rooms, math.nan)

    def add_reading(
        self, room: str, time_s: float, temperature_c: float, now_s: float | None = None
    ) -> str | None:
        """Check and buffer one raw reading.

        Parameters
        ----------
        room : str
        time_s : float
            Stamp of the reading, UNIX s.
        temperature_c : float
            Reading, °C.
        now_s : float, optional
            The caller's current time; readings stamped more than ``future_tolerance_s``
            after it are dropped. Without it the future check is skipped.

        Returns
        -------
        str or None
            None if the reading was accepted, else one of the ``REASON_*`` strings.
        """
        index = self._index.get(room)
        if index is None:
            return REASON_UNKNOWN_ROOM
        stamp = float(time_s)
        if not math.isfinite(stamp):
            return REASON_BAD_STAMP
        if now_s is not None and stamp > float(now_s) + self.future_tolerance_s:
            return REASON_FUTURE
        if self._last_close_s is not None and stamp <= self._last_close_s - self.late_tolerance_s:
            return REASON_LATE
        value = float(temperature_c)
        if not math.isfinite(value):
            self._drops[index].append((stamp, QUALITY_INVALID))
            return REASON_NOT_FINITE
        if not self.min_c <= value <= self.max_c:
            self._drops[index].append((stamp, QUALITY_OUT_OF_RANGE))
            return REASON_OUT_OF_RANGE
        self._readings[index].append((stamp, value))
        return None

    def close_step(self, time_s: float) -> RoomStateSample:
        """Close the step ending at ``time_s`` and return its room states.

        Raises
        ------
        ValueError
            If ``time_s`` is not finite or lies before the previous close.
        """
        end = float(time_s)
        if not math.isfinite(end):
            raise ValueError(f"time_s must be finite, got {time_s}")
        if self._last_close_s is not None and end < self._last_close_s:
            raise ValueError(f"time_s {end} is before the previous close {self._last_close_s}")
        start = end - self.step_s - self.late_tolerance_s
        rooms = len(self.room_names)
        mean = np.full(rooms, math.nan)
        count = np.zeros(rooms, dtype=np.uint32)
        quality = np.zeros(rooms, dtype=np.uint8)
        for i in range(rooms):
            used = sorted(r for r in self._readings[i] if start < r[0] <= end)
            self._readings[i] = [r for r in self._readings[i] if r[0] > end]
            drops = {kind for stamp, kind in self._drops[i] if start < stamp <= end}
            self._drops[i] = [d for d in self._drops[i] if d[0] > end]
            for stamp, value in used:
                self._track(i, stamp, value)
            count[i] = len(used)
            if used:
                mean[i] = float(np.mean([v for _, v in used]))
            quality[i] = self._quality(i, end, drops)
        held = np.where(count > 0, mean, self._last_value)
        self._last_close_s = end
        return RoomStateSample(
            time_s=end,
            temperature_c=held,
            last_temperature_c=self._last_value.copy(),
            quality=quality,
            sample_count=count,
            room_names=list(self.room_names),
            period_s=self.step_s,
        )

    def _track(self, i: int, stamp: float, value: float) -> None:
        if math.isnan(self._last_stamp[i]) or stamp >= self._last_stamp[i]:
            self._last_stamp[i] = stamp
            self._last_value[i] = value
        if math.isnan(self._run_value[i]) or abs(value - self._run_value[i]) > (
            self.freeze_tolerance_c
        ):
            self._run_value[i] = value
            self._run_start[i] = stamp

    def _quality(self, i: int, end: float, drops: set[int]) -> int:
        if math.isnan(self._last_stamp[i]):
            return QUALITY_MISSING
        if self._last_stamp[i] < end - self.stale_after_s:
            # Report the cause when readings came but were unusable.
            if QUALITY_INVALID in drops:
                return QUALITY_INVALID
            if QUALITY_OUT_OF_RANGE in drops:
                return QUALITY_OUT_OF_RANGE
            return QUALITY_STALE
        if self._last_stamp[i] - self._run_start[i] > self.freeze_after_s:
            return QUALITY_FROZEN
        return QUALITY_OK
