"""Comfort bounds that follow a daily schedule, and the occupants' fixed set points.

The paper's experiments relax the comfort bounds during the day, while the occupants are
mostly away, and tighten them at 22:00 for the night. A schedule is a list of periods per mode,
each ``(start_hour, lower_c, upper_c)`` in local time; a period lasts until the next one starts,
and the last one wraps round midnight to the first, so the periods always cover the day.

Local time: the site is in central Europe (CET/CEST), so the default time zone is
``"Europe/Rome"`` (IANA name, daylight saving time included); a fixed ``utc_offset_h`` can be
given instead.
"""

from __future__ import annotations

import math
import zoneinfo
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np

from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_NAMES
from buildmpc_ros.core.units import DAY_S, HOUR_S

Period = tuple[float, float, float]
"""``(start_hour, lower_c, upper_c)``: from ``start_hour`` (local, 0 <= h < 24) on, °C."""

# Night 22:00-08:00 tight, day 08:00-22:00 relaxed, mostly on the side where relaxing saves
# energy (the lower bound when heating, the upper bound when cooling).
DEFAULT_HEATING: tuple[Period, ...] = ((8.0, 20.0, 25.0), (22.0, 21.0, 24.0))
DEFAULT_COOLING: tuple[Period, ...] = ((8.0, 21.0, 27.0), (22.0, 21.0, 25.0))
DEFAULT_TIMEZONE = "Europe/Rome"

_MODE_KEYS = {MODE_HEATING: "heating", MODE_COOLING: "cooling"}


def _check_periods(label: str, periods: Sequence[Sequence[float]]) -> tuple[Period, ...]:
    try:
        lengths = [len(p) for p in periods]
    except TypeError:
        raise ValueError(
            f"comfort schedule {label}: periods must be (start_hour, lower_c, upper_c) triples, "
            f"got {periods!r}"
        ) from None
    if not lengths:
        raise ValueError(f"comfort schedule {label}: at least one period is needed")
    if set(lengths) != {3}:
        raise ValueError(
            f"comfort schedule {label}: each period must have 3 entries "
            f"(start_hour, lower_c, upper_c), got {periods!r}"
        )
    try:
        rows = tuple((float(p[0]), float(p[1]), float(p[2])) for p in periods)
    except (TypeError, ValueError):
        raise ValueError(
            f"comfort schedule {label}: period entries must be numbers, got {periods!r}"
        ) from None
    for hour, lower, upper in rows:
        if not all(math.isfinite(v) for v in (hour, lower, upper)):
            raise ValueError(f"comfort schedule {label}: values must be finite, got {rows}")
        if not 0.0 <= hour < 24.0:
            raise ValueError(f"comfort schedule {label}: start hour {hour} is not in [0, 24)")
        if lower > upper:
            raise ValueError(
                f"comfort schedule {label}: lower bound {lower} °C is above upper bound "
                f"{upper} °C in the period starting at {hour} h"
            )
    hours = [r[0] for r in rows]
    if any(b <= a for a, b in zip(hours, hours[1:], strict=False)):
        raise ValueError(
            f"comfort schedule {label}: start hours must be strictly increasing, got {hours}"
        )
    return rows


def _periods_from_config(label: str, value: Any) -> tuple[Period, ...]:
    """Accept either triples or the flat form ``{start_hour: [...], lower_c: [...], ...}``.

    The flat form is what ROS 2 parameters can hold (arrays of numbers, no nested lists).
    """
    if isinstance(value, Mapping):
        keys = {"start_hour", "lower_c", "upper_c"}
        if set(value) != keys:
            raise ValueError(
                f"comfort schedule {label}: expected keys {sorted(keys)}, got {sorted(value)}"
            )
        columns = [list(value[k]) for k in ("start_hour", "lower_c", "upper_c")]
        if len({len(c) for c in columns}) != 1:
            raise ValueError(
                f"comfort schedule {label}: start_hour, lower_c and upper_c must have the same "
                f"length, got {[len(c) for c in columns]}"
            )
        return _check_periods(label, list(zip(*columns, strict=True)))
    return _check_periods(label, value)


def local_hour(
    time_s: np.ndarray, timezone: str = DEFAULT_TIMEZONE, utc_offset_h: float | None = None
) -> np.ndarray:
    """Local time of day in hours, [0, 24), at the UNIX instants ``time_s`` (any shape).

    ``utc_offset_h``, when given, is a fixed offset east of UTC and overrides ``timezone``.
    """
    time = np.asarray(time_s, dtype=float)
    if not np.isfinite(time).all():
        raise ValueError("time_s must be finite")
    flat = time.ravel()
    if utc_offset_h is not None:
        offset_s = np.full(flat.shape, float(utc_offset_h) * HOUR_S)
    else:
        offset_s = utc_offsets_s(flat, timezone)
    return (np.mod(flat + offset_s, DAY_S) / HOUR_S).reshape(time.shape)


#: Time-zone offsets change only at whole quarter hours (UTC), so one look-up per quarter
#: hour gives every instant's offset.
_OFFSET_GRANULE_S = 900.0


def utc_offsets_s(time_s: np.ndarray, timezone: str) -> np.ndarray:
    """Offset of local time east of UTC, s, at each UNIX instant of the 1-D ``time_s``.

    From the IANA database through :mod:`zoneinfo` (the standard library: a controller needs
    no pandas for its comfort bounds).
    """
    zone = zoneinfo.ZoneInfo(timezone)
    granules, inverse = np.unique(np.floor(time_s / _OFFSET_GRANULE_S), return_inverse=True)
    offsets = np.array(
        [
            datetime.fromtimestamp(g * _OFFSET_GRANULE_S, tz=zone).utcoffset().total_seconds()
            for g in granules
        ]
    )
    return offsets[inverse.reshape(-1)]


@dataclass(frozen=True)
class ComfortSchedule:
    """Daily comfort bounds per mode, in local time.

    Attributes
    ----------
    heating, cooling : tuple of (start_hour, lower_c, upper_c)
        Periods of the day, start hours strictly increasing in [0, 24); each period holds
        until the next one starts, the last one wraps round midnight.
    timezone : str
        IANA time zone name of the site.
    utc_offset_h : float or None
        Fixed offset east of UTC, h; overrides ``timezone`` when given.
    """

    heating: tuple[Period, ...] = DEFAULT_HEATING
    cooling: tuple[Period, ...] = DEFAULT_COOLING
    timezone: str = DEFAULT_TIMEZONE
    utc_offset_h: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "heating", _check_periods("heating", self.heating))
        object.__setattr__(self, "cooling", _check_periods("cooling", self.cooling))
        if self.utc_offset_h is not None:
            offset = float(self.utc_offset_h)
            if not (math.isfinite(offset) and -14.0 <= offset <= 14.0):
                raise ValueError(f"utc_offset_h must be in [-14, 14], got {self.utc_offset_h}")
            object.__setattr__(self, "utc_offset_h", offset)
        try:
            zoneinfo.ZoneInfo(self.timezone)
        except (zoneinfo.ZoneInfoNotFoundError, ValueError, TypeError):
            raise ValueError(f"unknown time zone {self.timezone!r}") from None

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ComfortSchedule:
        """Build from a configuration mapping; missing keys take the defaults.

        Keys: ``timezone`` (str), ``utc_offset_h`` (float, optional), ``heating`` and
        ``cooling``, each either a list of ``[start_hour, lower_c, upper_c]`` or a mapping
        ``{"start_hour": [...], "lower_c": [...], "upper_c": [...]}``.
        """
        allowed = {"heating", "cooling", "timezone", "utc_offset_h"}
        unknown = set(d) - allowed
        if unknown:
            raise ValueError(
                f"comfort schedule: unknown keys {sorted(unknown)}; allowed {sorted(allowed)}"
            )
        kwargs: dict[str, Any] = {}
        for key in ("heating", "cooling"):
            if key in d:
                kwargs[key] = _periods_from_config(key, d[key])
        if "timezone" in d:
            kwargs["timezone"] = str(d["timezone"])
        if d.get("utc_offset_h") is not None:
            kwargs["utc_offset_h"] = float(d["utc_offset_h"])
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """The flat, ROS-parameter-friendly form read back by :meth:`from_dict`."""
        out: dict[str, Any] = {"timezone": self.timezone}
        if self.utc_offset_h is not None:
            out["utc_offset_h"] = self.utc_offset_h
        for mode, key in _MODE_KEYS.items():
            periods = self.periods(mode)
            out[key] = {
                "start_hour": [p[0] for p in periods],
                "lower_c": [p[1] for p in periods],
                "upper_c": [p[2] for p in periods],
            }
        return out

    def periods(self, mode: int) -> tuple[Period, ...]:
        """The periods of ``mode`` (``MODE_HEATING`` or ``MODE_COOLING``)."""
        if mode == MODE_HEATING:
            return self.heating
        if mode == MODE_COOLING:
            return self.cooling
        raise ValueError(
            f"comfort bounds are defined for heating and cooling only, got mode "
            f"{MODE_NAMES.get(mode, mode)!r}"
        )

    def local_hour(self, time_s: np.ndarray) -> np.ndarray:
        """Local time of day in hours at ``time_s`` (see :func:`local_hour`)."""
        return local_hour(time_s, self.timezone, self.utc_offset_h)

    def bounds(self, time_s: np.ndarray, mode: int) -> tuple[np.ndarray, np.ndarray]:
        """Comfort bounds at the instants ``time_s``.

        Parameters
        ----------
        time_s : array, any shape
            UNIX seconds (UTC).
        mode : int
            ``MODE_HEATING`` or ``MODE_COOLING``.

        Returns
        -------
        lower_c, upper_c : arrays of the shape of ``time_s``, °C
        """
        table = np.asarray(self.periods(mode))
        hour = self.local_hour(time_s)
        # Index -1 (before the first start) is the last period, wrapping round midnight.
        index = np.searchsorted(table[:, 0], hour, side="right") - 1
        return table[index, 1], table[index, 2]

    def setpoint(self, time_s: np.ndarray, mode: int, band_k: float = 1.0) -> np.ndarray:
        """Hysteresis set point that keeps the baseline inside the scheduled bounds.

        Heating regulates between the set point and ``band_k`` below it, so the set point is
        ``lower + band_k``; cooling regulates between the set point and ``band_k`` above it,
        so the set point is ``upper - band_k``.

        Returns
        -------
        array of the shape of ``time_s``, °C

        Raises
        ------
        ValueError
            If a period of ``mode`` is narrower than ``band_k``.
        """
        narrow = [p for p in self.periods(mode) if p[2] - p[1] < band_k]
        if narrow:
            raise ValueError(
                f"the hysteresis band of {band_k} K does not fit into the comfort periods {narrow}"
            )
        lower, upper = self.bounds(time_s, mode)
        return lower + band_k if mode == MODE_HEATING else upper - band_k


def default_comfort() -> ComfortSchedule:
    """The default schedule: 22:00-08:00 tight, 08:00-22:00 relaxed, in Europe/Rome time.

    Heating: 21-24 °C at night, 20-25 °C by day. Cooling: 21-25 °C at night, 21-27 °C by day.
    """
    return ComfortSchedule()


@dataclass(frozen=True)
class OccupantSetpoint:
    """The occupants' fixed set points, used by the plain hysteresis baseline.

    Attributes
    ----------
    heating_c : float
        Heating set point, °C; the baseline keeps the room between it and 1 K below.
    cooling_c : float
        Cooling set point, °C; the baseline keeps the room between it and 1 K above.
    """

    heating_c: float = 22.0
    cooling_c: float = 24.0

    def __post_init__(self) -> None:
        for name in ("heating_c", "cooling_c"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
            object.__setattr__(self, name, value)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> OccupantSetpoint:
        unknown = set(d) - {"heating_c", "cooling_c"}
        if unknown:
            raise ValueError(f"occupant set point: unknown keys {sorted(unknown)}")
        return cls(**{k: float(v) for k, v in d.items()})

    def to_dict(self) -> dict[str, float]:
        return {"heating_c": self.heating_c, "cooling_c": self.cooling_c}

    def for_mode(self, mode: int) -> float:
        """The set point of ``mode``, °C."""
        if mode == MODE_HEATING:
            return self.heating_c
        if mode == MODE_COOLING:
            return self.cooling_c
        raise ValueError(f"set points exist for heating and cooling only, got mode {mode}")

    def setpoint(self, time_s: np.ndarray, mode: int) -> np.ndarray:
        """The constant set point at ``time_s`` (same call as :meth:`ComfortSchedule.setpoint`)."""
        return np.full(np.shape(time_s), self.for_mode(mode))
