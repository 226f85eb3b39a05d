"""Readers of EPW and TMY3 weather files (pvlib.iotools) onto the typical year.

Both formats give hourly records in local standard time, stamped at the end of the hour they
describe: the temperature is the value at the stamp, the irradiance the mean over the hour
ending at it (so its sample instant is half an hour before the stamp). The records are
converted to UTC with the file's time zone and laid onto the canonical year of
:mod:`buildmpc_ros.core.weather` by their month, day and hour (the year of each month of a
typical year differs); the last hours of 31 December in local time fall on 1 January in UTC
and wrap round to the start of the typical year.

PVGIS files are read by :func:`buildmpc_ros.core.weather.load_pvgis_tmy`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from buildmpc_ros.core.units import DAY_S, HOUR_S, YEAR_S
from buildmpc_ros.core.weather import (
    CANONICAL_START_S,
    WeatherSeries,
    sky_temperature_c,
)

_DAYS_BEFORE_MONTH = np.cumsum([0, 31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30])

# EPW marks missing values with these (EnergyPlus Auxiliary Programs, "Data Field Descriptions").
_EPW_MISSING = {"temp_air": 99.9, "ghi": 9999.0, "dni": 9999.0, "dhi": 9999.0}


def detect_format(path: Path) -> str:
    """``"epw"``, ``"tmy3"`` or ``"pvgis"`` from the first line of ``path``.

    Raises
    ------
    ValueError
        If the first line matches none of them.
    """
    with path.open(encoding="utf-8", errors="replace") as handle:
        first = handle.readline().strip()
    if first.upper().startswith("LOCATION,"):
        return "epw"
    if first.startswith("Latitude") or first.startswith("time(UTC)"):
        return "pvgis"
    fields = first.split(",")
    if len(fields) >= 7:
        try:
            [float(v) for v in fields[3:7]]
            return "tmy3"
        except ValueError:
            pass
    raise ValueError(
        f"{path}: unknown weather format (expected EPW, TMY3 or PVGIS TMY), first line "
        f"{first[:60]!r}"
    )


def _canonical_times(month: np.ndarray, day: np.ndarray, hour_end: np.ndarray, tz_h: float):
    """UTC instants on the canonical year of records stamped at the end of local hours.

    Returns the sorting order and the sorted UNIX times of the stamps.
    """
    local_s = ((_DAYS_BEFORE_MONTH[month - 1] + day - 1) * DAY_S) + hour_end * HOUR_S
    phase = np.mod(local_s - tz_h * HOUR_S, YEAR_S)
    order = np.argsort(phase, kind="stable")
    return order, CANONICAL_START_S + phase[order]


def _finite(path: Path, name: str, values: np.ndarray, missing: float | None = None):
    values = np.asarray(values, dtype=float)
    bad = ~np.isfinite(values)
    if missing is not None:
        bad |= values >= missing
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{path}: column {name!r} has a missing value at data row {row + 1}")
    return values


def _series(path, data, month, day, hour_end, meta, sky, albedo) -> WeatherSeries:
    keep = ~((month == 2) & (day == 29))
    if keep.sum() != 8760:
        raise ValueError(f"{path}: expected 8760 hourly records (one year), got {keep.sum()}")
    tz_h = float(meta["tz"])
    order, time_s = _canonical_times(month[keep], day[keep], hour_end[keep], tz_h)
    if np.any(np.diff(time_s) <= 0):
        raise ValueError(f"{path}: records are not the 8760 distinct hours of one year")

    def column(name):
        return np.asarray(data[name], dtype=float)[keep][order]

    return WeatherSeries(
        time_s=time_s,
        ambient_c=column("temp_air"),
        ghi_w_m2=np.maximum(column("ghi"), 0.0),
        latitude_deg=float(meta["latitude"]),
        longitude_deg=float(meta["longitude"]),
        altitude_m=float(meta["altitude"]),
        source=path.name,
        ghi_time_offset_s=-0.5 * HOUR_S,
        dni_w_m2=np.maximum(column("dni"), 0.0),
        dhi_w_m2=np.maximum(column("dhi"), 0.0),
        sky_temperature_c=None if sky is None else np.asarray(sky)[keep][order],
        albedo=albedo,
        utc_offset_h=tz_h,
    )


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def load_epw(path: str | Path) -> WeatherSeries:
    """Read an EnergyPlus weather file (EPW) with :func:`pvlib.iotools.read_epw`.

    Keeps dry-bulb temperature, GHI, DNI, DHI and the horizontal infrared radiation (as the
    sky temperature); the site and time zone come from the LOCATION line.

    Raises
    ------
    ValueError
        One line naming the file and the problem.
    """
    from pvlib.iotools import read_epw

    path = Path(path)
    try:
        data, meta = read_epw(str(path))
    except KeyError as exc:
        raise ValueError(f"cannot read EPW file {path}: LOCATION line lacks {exc}") from None
    except Exception as exc:  # pvlib/pandas raise assorted parser errors on malformed files
        raise ValueError(f"cannot read EPW file {path}: {_first_line(exc)}") from None
    for name, missing in _EPW_MISSING.items():
        _finite(path, name, data[name], missing)
    meta = {"tz": meta["TZ"], **{k: meta[k] for k in ("latitude", "longitude", "altitude")}}
    infrared = _finite(path, "ghi_infrared", data["ghi_infrared"], 9999.0)
    month = np.asarray(data["month"], dtype=int)
    day = np.asarray(data["day"], dtype=int)
    hour = np.asarray(data["hour"], dtype=int)
    return _series(path, data, month, day, hour, meta, sky_temperature_c(infrared), 0.2)


def load_tmy3(path: str | Path) -> WeatherSeries:
    """Read an NSRDB TMY3 CSV file with :func:`pvlib.iotools.read_tmy3`.

    TMY3 has no infrared radiation: the sky temperature follows from the dew point by the
    clear-sky emissivity of Berdahl and Martin (1984), ε = 0.711 + 0.56 (T_dp/100) +
    0.73 (T_dp/100)², T_sky = ε^¼ T_air (kelvin).

    Raises
    ------
    ValueError
        One line naming the file and the problem.
    """
    from pvlib.iotools import read_tmy3

    path = Path(path)
    try:
        data, meta = read_tmy3(str(path), map_variables=True)
    except Exception as exc:  # pvlib/pandas raise assorted parser errors on malformed files
        raise ValueError(f"cannot read TMY3 file {path}: {_first_line(exc)}") from None
    for name in ("temp_air", "ghi", "dni", "dhi", "temp_dew"):
        if name not in data.columns:
            raise ValueError(f"{path}: column {name!r} missing")
        _finite(path, name, data[name], 9000.0)
    # The index is the end of each local hour; 24:00 has become 00:00 of the next day.
    end = data.index - np.timedelta64(1, "h")
    month = np.asarray(end.month, dtype=int)
    day = np.asarray(end.day, dtype=int)
    hour = np.asarray(end.hour, dtype=int) + 1
    dew = np.asarray(data["temp_dew"], dtype=float) / 100.0
    emissivity = 0.711 + 0.56 * dew + 0.73 * dew**2
    air_k = np.asarray(data["temp_air"], dtype=float) + 273.15
    sky = emissivity**0.25 * air_k - 273.15
    meta = {"tz": meta["TZ"], **{k: meta[k] for k in ("latitude", "longitude", "altitude")}}
    return _series(path, data, month, day, hour, meta, sky, 0.2)
