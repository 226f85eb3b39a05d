"""Weather for the simulator: a typical meteorological year mapped onto any date.

A typical meteorological year (TMY) is twelve months picked from different years. It is stored
here on one canonical non-leap year (:data:`CANONICAL_YEAR`) and read *periodically*: an instant
of any year is mapped onto the typical year by its day of the year and time of day (UTC), with
29 February read as 28 February. Between the hourly samples the signals are linear, so values
(:meth:`WeatherSeries.at`) and exact step means (:meth:`WeatherSeries.mean_over`) are defined
for every instant, across New Year and for runs of several years.

Besides the ambient temperature and the global horizontal irradiance (GHI) a series keeps the
beam and diffuse components (direct normal DNI, diffuse horizontal DHI) where the file has
them, the sky temperature for the long-wave exchange of outer surfaces, the ground albedo and
the site. :func:`load_weather` reads EPW, TMY3 and PVGIS files
(:mod:`buildmpc_ros.core.weather_files`); where a file has only GHI the components come from a
decomposition model (:func:`buildmpc_ros.core.irradiance.components`).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from buildmpc_ros.core.units import DAY_S, HOUR_S, YEAR_S

CANONICAL_YEAR = 2001
"""Year (not a leap year) onto which the typical year is laid out."""

CANONICAL_START_S = float(np.datetime64(f"{CANONICAL_YEAR}-01-01T00:00:00", "s").astype(np.int64))
"""UNIX time of 1 January of the canonical year, 00:00 UTC."""

DEFAULT_WEATHER_FILE = "pvgis_tmy_45.000_8.000_2005_2023.csv"

_FEB_28 = 58  # zero-based day of the year of 28 February
_EPOCH_YEAR = 1970


def _leap_years_before(year: np.ndarray) -> np.ndarray:
    """Number of Gregorian leap years in [1, year)."""
    y = year - 1
    return y // 4 - y // 100 + y // 400


def _calendar(time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split UNIX times into (year, zero-based day of year, second of day, leap flag)."""
    days = np.floor(time_s / DAY_S)
    second_of_day = time_s - days * DAY_S
    days_i = days.astype(np.int64)
    year_start = days_i.astype("datetime64[D]").astype("datetime64[Y]")
    year = year_start.astype(np.int64) + _EPOCH_YEAR
    day_of_year = days_i - year_start.astype("datetime64[D]").astype(np.int64)
    leap = ((year % 4 == 0) & (year % 100 != 0)) | (year % 400 == 0)
    return year, day_of_year, second_of_day, leap


def typical_year_phase(time_s: np.ndarray | float) -> np.ndarray:
    """Map UNIX times onto the typical year.

    Parameters
    ----------
    time_s : array_like
        UNIX times, s (UTC), any shape.

    Returns
    -------
    ndarray, same shape
        Seconds since 1 January 00:00 of the typical year, in [0, 365 days); 29 February is
        read as 28 February, later days of a leap year are shifted back by one day.
    """
    time_s = np.asarray(time_s, dtype=float)
    _, doy, sod, leap = _calendar(time_s)
    doy = np.where(leap & (doy > _FEB_28), doy - 1, doy)
    return doy * DAY_S + sod


@dataclass(frozen=True)
class _PeriodicLinear:
    """A periodic piecewise-linear signal of period :data:`YEAR_S` and its exact integral."""

    knots_s: np.ndarray  # (H+1,) phases of the samples, the last one is knots_s[0] + YEAR_S
    values: np.ndarray  # (H+1,) sample values, values[-1] == values[0]
    cumulative: np.ndarray  # (H+1,) integral from knots_s[0] to each knot
    integral_to_zero: float  # integral from knots_s[0] to phase 0

    @classmethod
    def build(cls, phase_s: np.ndarray, values: np.ndarray) -> _PeriodicLinear:
        """``values`` (H,) or (H, k): one signal or k signals on the same knots."""
        knots = np.append(phase_s, phase_s[0] + YEAR_S)
        vals = np.concatenate([values, values[:1]])
        widths = np.diff(knots).reshape((-1,) + (1,) * (vals.ndim - 1))
        pieces = 0.5 * (vals[1:] + vals[:-1]) * widths
        cumulative = np.concatenate([np.zeros((1,) + vals.shape[1:]), np.cumsum(pieces, axis=0)])
        signal = cls(knots, vals, cumulative, 0.0)
        zero = signal.integral(np.array(0.0))
        return cls(knots, vals, cumulative, float(zero) if vals.ndim == 1 else zero)

    @property
    def period_integral(self) -> float | np.ndarray:
        last = self.cumulative[-1]
        return float(last) if np.ndim(last) == 0 else last

    def _locate(self, phase_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (whole periods since knots_s[0], segment index, offset into the segment)."""
        shifted = phase_s - self.knots_s[0]
        periods = np.floor(shifted / YEAR_S)
        local = shifted - periods * YEAR_S + self.knots_s[0]
        # Rounding can put `local` a hair past the last knot; the clip keeps a valid segment.
        last = len(self.knots_s) - 2
        idx = np.clip(np.searchsorted(self.knots_s, local, side="right") - 1, 0, last)
        return periods, idx, local - self.knots_s[idx]

    def _slope(self, idx: np.ndarray) -> np.ndarray:
        width = self.knots_s[idx + 1] - self.knots_s[idx]
        if self.values.ndim > 1:
            width = width[..., None]
        return (self.values[idx + 1] - self.values[idx]) / width

    def value(self, phase_s: np.ndarray) -> np.ndarray:
        _, idx, dt = self._locate(phase_s)
        if self.values.ndim > 1:
            dt = dt[..., None]
        return self.values[idx] + self._slope(idx) * dt

    def integral(self, phase_s: np.ndarray) -> np.ndarray:
        """Integral of the periodic signal from phase 0 to ``phase_s`` (any real phase)."""
        periods, idx, dt = self._locate(phase_s)
        if self.values.ndim > 1:
            periods, dt = periods[..., None], dt[..., None]
        segment = (self.values[idx] + 0.5 * self._slope(idx) * dt) * dt
        whole = periods * self.period_integral + self.cumulative[idx]
        return whole + segment - self.integral_to_zero


@dataclass(frozen=True)
class WeatherSeries:
    """Hourly weather of one typical year, read periodically for any date.

    Attributes
    ----------
    time_s : (H,) array
        Sample times, UNIX s (UTC), strictly increasing, inside the canonical year
        ``[CANONICAL_START_S, CANONICAL_START_S + 365 d)``.
    ambient_c : (H,) array
        Ambient (2 m air) temperature at ``time_s``, °C.
    ghi_w_m2 : (H,) array
        Global horizontal irradiance, >= 0, W/m²; sampled at ``time_s + ghi_time_offset_s``.
    latitude_deg, longitude_deg, altitude_m : float
        Site of the data.
    source : str
        Where the data came from (file name, generator).
    ghi_time_offset_s : float
        Offset of the irradiance samples after ``time_s``, s. PVGIS gives the irradiance of
        the satellite scan some minutes after the full hour ("Irradiance Time Offset"); EPW
        and TMY3 give the mean of the hour ending at the time stamp (offset -30 min).
    dni_w_m2, dhi_w_m2 : (H,) arrays or None
        Direct normal and diffuse horizontal irradiance at the irradiance sample instants,
        W/m²; None where the file has only GHI (a decomposition model supplies them).
    sky_temperature_c : (H,) array or None
        Effective sky temperature at ``time_s``, °C (from the file's horizontal infrared
        radiation); None: the ISO 52016-1 default of 11 K below the ambient temperature.
    albedo : float
        Ground reflectance for the ground-reflected irradiance, 0..1.
    utc_offset_h : float
        Time zone of the file (local standard time minus UTC), hours; for reports only.
    """

    time_s: np.ndarray
    ambient_c: np.ndarray
    ghi_w_m2: np.ndarray
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    source: str
    ghi_time_offset_s: float = 0.0
    dni_w_m2: np.ndarray | None = None
    dhi_w_m2: np.ndarray | None = None
    sky_temperature_c: np.ndarray | None = None
    albedo: float = 0.2
    utc_offset_h: float = 0.0

    def __post_init__(self) -> None:
        time_s = np.asarray(self.time_s, dtype=float)
        ambient = np.asarray(self.ambient_c, dtype=float)
        ghi = np.asarray(self.ghi_w_m2, dtype=float)
        if time_s.ndim != 1 or time_s.size < 2:
            raise ValueError(
                f"time_s must be 1-D with at least 2 samples, got shape {time_s.shape}"
            )
        for name, arr in (("ambient_c", ambient), ("ghi_w_m2", ghi)):
            if arr.shape != time_s.shape:
                raise ValueError(f"{name} must have shape {time_s.shape}, got {arr.shape}")
        for name, arr in (("time_s", time_s), ("ambient_c", ambient), ("ghi_w_m2", ghi)):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ValueError(f"{name} has non-finite values, first at index {bad[0]}")
        if np.any(np.diff(time_s) <= 0):
            raise ValueError("time_s must be strictly increasing")
        phase = time_s - CANONICAL_START_S
        if phase[0] < 0 or phase[-1] >= YEAR_S:
            raise ValueError(
                f"time_s must lie in the canonical year {CANONICAL_YEAR} "
                f"[{CANONICAL_START_S}, {CANONICAL_START_S + YEAR_S})"
            )
        if np.any(ghi < 0):
            raise ValueError("ghi_w_m2 must be >= 0")
        if not np.isfinite(self.ghi_time_offset_s):
            raise ValueError(f"ghi_time_offset_s must be finite, got {self.ghi_time_offset_s}")
        for name in ("latitude_deg", "longitude_deg", "altitude_m"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)}")
        if not -90.0 <= self.latitude_deg <= 90.0:
            raise ValueError(f"latitude_deg must be in [-90, 90], got {self.latitude_deg}")
        for name in ("dni_w_m2", "dhi_w_m2", "sky_temperature_c"):
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.asarray(value, dtype=float)
            if arr.shape != time_s.shape:
                raise ValueError(f"{name} must have shape {time_s.shape}, got {arr.shape}")
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ValueError(f"{name} has non-finite values, first at index {bad[0]}")
            if name != "sky_temperature_c" and np.any(arr < 0):
                raise ValueError(f"{name} must be >= 0")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if (self.dni_w_m2 is None) != (self.dhi_w_m2 is None):
            raise ValueError("dni_w_m2 and dhi_w_m2 must be given together")
        if not 0.0 <= self.albedo <= 1.0:
            raise ValueError(f"albedo must be in [0, 1], got {self.albedo}")
        for arr in (time_s, ambient, ghi):
            arr.setflags(write=False)
        object.__setattr__(self, "time_s", time_s)
        object.__setattr__(self, "ambient_c", ambient)
        object.__setattr__(self, "ghi_w_m2", ghi)
        object.__setattr__(self, "_ambient", _PeriodicLinear.build(phase, ambient))
        ghi_phase = phase + self.ghi_time_offset_s
        object.__setattr__(self, "_ghi", _PeriodicLinear.build(ghi_phase, ghi))
        # Integral of each signal over the extra day a leap year repeats (28 February).
        extra = []
        for signal in (self._ambient, self._ghi):
            ends = signal.integral(np.array([_FEB_28 * DAY_S, (_FEB_28 + 1) * DAY_S]))
            extra.append(float(ends[1] - ends[0]))
        object.__setattr__(self, "_leap_day_integral", tuple(extra))

    def at(self, time_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Interpolate the weather linearly at arbitrary instants.

        Parameters
        ----------
        time_s : array_like
            UNIX times, s (UTC), any shape; any year (mapped onto the typical year).

        Returns
        -------
        ambient_c, ghi_w_m2 : ndarray, same shape as ``time_s``
        """
        phase = typical_year_phase(time_s)
        return self._ambient.value(phase), self._ghi.value(phase)

    def cumulative(
        self, time_s: np.ndarray | float, since_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Exact integrals of the signals from ``since_s`` to ``time_s``.

        Parameters
        ----------
        time_s : array_like
            UNIX times, s (UTC), any shape.
        since_s : float
            Lower limit of the integrals, UNIX s.

        Returns
        -------
        ambient_c_s, ghi_j_m2 : ndarray, same shape as ``time_s``
            ∫ ambient dt in °C·s and ∫ GHI dt in J/m² (negative when ``time_s < since_s``).
        """
        time_s = np.asarray(time_s, dtype=float)
        ref_year = int(_calendar(np.array([float(since_s)]))[0][0])
        amb = self._integral_since_year(time_s, ref_year, 0) - self._integral_since_year(
            np.array(float(since_s)), ref_year, 0
        )
        ghi = self._integral_since_year(time_s, ref_year, 1) - self._integral_since_year(
            np.array(float(since_s)), ref_year, 1
        )
        return amb, ghi

    def mean_over(self, start_s: float, step_s: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact means of the signals over consecutive steps.

        Parameters
        ----------
        start_s : float
            Start of the first step, UNIX s (UTC).
        step_s : float
            Step length, s, > 0.
        n : int
            Number of steps, >= 0.

        Returns
        -------
        ambient_c, ghi_w_m2 : (n,) arrays
            Means over ``[start_s + k step_s, start_s + (k+1) step_s)``, k = 0..n-1.
        """
        if not (np.isfinite(step_s) and step_s > 0):
            raise ValueError(f"step_s must be > 0, got {step_s}")
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n}")
        if not np.isfinite(start_s):
            raise ValueError(f"start_s must be finite, got {start_s}")
        edges = start_s + step_s * np.arange(int(n) + 1, dtype=float)
        amb, ghi = self.cumulative(edges, start_s)
        return np.diff(amb) / step_s, np.maximum(np.diff(ghi) / step_s, 0.0)

    def _integral_since_year(self, time_s: np.ndarray, ref_year: int, which: int) -> np.ndarray:
        """Integral of signal ``which`` (0 ambient, 1 GHI) from 1 January of ``ref_year``."""
        signal = self._ambient if which == 0 else self._ghi
        return _integral_since_year(signal, self._leap_day_integral[which], time_s, ref_year)

    @property
    def irradiance_time_s(self) -> np.ndarray:
        """Instants of the irradiance samples (GHI, DNI, DHI), UNIX s, (H,)."""
        return self.time_s + self.ghi_time_offset_s


def _integral_since_year(signal, leap_day, time_s: np.ndarray, ref_year: int) -> np.ndarray:
    """Integral of a periodic signal from 1 January of ``ref_year`` to ``time_s``.

    ``leap_day`` is the signal's integral over 28 February (scalar or one per column).
    """
    year, doy, sod, leap = _calendar(time_s)
    # A leap year reads 28 February twice: from 29 February on, the phase is one day
    # behind and one extra 28 February has been integrated.
    late = leap & (doy > _FEB_28)
    phase = np.where(late, doy - 1, doy) * DAY_S + sod
    within = signal.integral(phase)
    leaps = _leap_years_before(year) - _leap_years_before(np.asarray(ref_year))
    whole = year - ref_year
    if within.ndim > np.ndim(time_s):  # one column per signal
        late, leaps, whole = late[..., None], leaps[..., None], whole[..., None]
    within = within + np.where(late, leap_day, 0.0)
    return whole * signal.period_integral + leaps * leap_day + within


class PeriodicSignals:
    """Several hourly signals of the typical year, read periodically like the weather.

    Linear between the samples, so the exact step means of :meth:`mean_over` are those of
    :meth:`WeatherSeries.mean_over`: the plant's solar inputs are precomputed once per
    weather sample and integrated exactly over any step.

    Parameters
    ----------
    phase_s : (H,) array
        Sample instants as seconds into the typical year, increasing, spanning less than a year.
    values : (H, k) array
        Sample values of the k signals.
    """

    def __init__(self, phase_s: np.ndarray, values: np.ndarray) -> None:
        values = np.asarray(values, dtype=float)
        if values.ndim != 2 or values.shape[0] != np.size(phase_s):
            raise ValueError(f"values must be (H, k) with H = {np.size(phase_s)}")
        self.columns = values.shape[1]
        self._signal = _PeriodicLinear.build(np.asarray(phase_s, dtype=float), values)
        ends = self._signal.integral(np.array([_FEB_28 * DAY_S, (_FEB_28 + 1) * DAY_S]))
        self._leap_day = ends[1] - ends[0]

    def mean_over(self, start_s: float, step_s: float, n: int) -> np.ndarray:
        """Exact means over ``n`` consecutive steps from ``start_s`` (UNIX s), (n, k)."""
        edges = start_s + step_s * np.arange(int(n) + 1, dtype=float)
        ref_year = int(_calendar(np.array([float(start_s)]))[0][0])
        integral = _integral_since_year(self._signal, self._leap_day, edges, ref_year)
        return np.diff(integral, axis=0) / step_s

    def at(self, time_s: np.ndarray) -> np.ndarray:
        """Values at UNIX times ``time_s`` (any shape S), shape S + (k,)."""
        return self._signal.value(typical_year_phase(time_s))


_USED_COLUMNS = {"temp_air": "T2m", "ghi": "G(h)"}  # pvlib name -> name in the PVGIS file
_COMPONENT_COLUMNS = {"dni": "Gb(n)", "dhi": "Gd(h)", "IR(h)": "IR(h)"}  # read when present

STEFAN_BOLTZMANN_W_M2K4 = 5.670374419e-8


def sky_temperature_c(infrared_w_m2: np.ndarray) -> np.ndarray:
    """Effective sky temperature from the horizontal infrared radiation, (IR/σ)^¼, °C."""
    ir = np.maximum(np.asarray(infrared_w_m2, dtype=float), 1.0)
    return (ir / STEFAN_BOLTZMANN_W_M2K4) ** 0.25 - 273.15


def _check_pvgis_fields(path: Path) -> None:
    """Scan the data table of a PVGIS CSV file for missing or non-numeric values.

    pvlib's parser stops at the first bad field with a message that names neither the column
    nor the row; this scan gives both.
    """
    with path.open(encoding="utf-8", errors="replace") as handle:
        lines = handle.read().splitlines()
    header = next((i for i, line in enumerate(lines) if line.startswith("time(UTC)")), None)
    if header is None:
        raise ValueError(f"{path}: no data table (a header line starting with 'time(UTC)')")
    columns = lines[header].split(",")
    missing = [raw for raw in _USED_COLUMNS.values() if raw not in columns]
    if missing:
        raise ValueError(f"{path}: column {missing[0]!r} missing (have {columns})")
    used = list(_USED_COLUMNS.values()) + [c for c in _COMPONENT_COLUMNS.values() if c in columns]
    wanted = [(columns.index(raw), raw) for raw in used]
    rows = 0
    for number in range(header + 1, len(lines)):
        line = lines[number].strip()
        if not line:
            break  # the table ends at the first blank line, before the legend
        rows += 1
        fields = line.split(",")
        where = f"line {number + 1} ({fields[0]})"
        if len(fields) != len(columns):
            raise ValueError(f"{path}: {where} has {len(fields)} fields, expected {len(columns)}")
        for index, raw in wanted:
            try:
                value = float(fields[index])
            except ValueError:
                value = float("nan")
            if not np.isfinite(value):
                raise ValueError(
                    f"{path}: {where}, column {raw!r}: {fields[index]!r} is not a finite number"
                )
    if rows not in (8760, 8784):
        raise ValueError(f"{path}: expected 8760 hourly rows (one year), got {rows}")


def load_pvgis_tmy(path: str | Path) -> WeatherSeries:
    """Load a PVGIS typical-meteorological-year CSV file.

    Parameters
    ----------
    path : str or Path
        PVGIS TMY file (CSV as written by PVGIS, hourly rows in UTC).

    Returns
    -------
    WeatherSeries
        Ambient temperature ``T2m``, global horizontal irradiance ``G(h)``, its beam and
        diffuse components ``Gb(n)``, ``Gd(h)`` and the sky temperature from ``IR(h)`` (where
        the file has them) on the canonical year, with the site and the irradiance time offset
        from the file header.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file cannot be parsed, lacks a column, has missing or non-finite values (the
        message names the column and row), or its rows are not the hours of one year.
    """
    from pvlib.iotools import read_pvgis_tmy

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"weather file not found: {path}")
    _check_pvgis_fields(path)
    try:
        # pvlib 0.16 returns (data, metadata).
        data, meta = read_pvgis_tmy(str(path), map_variables=True)
    except Exception as exc:  # pvlib raises assorted parser errors on malformed files
        raise ValueError(f"cannot read PVGIS TMY file {path}: {exc}") from exc
    for column, raw in _USED_COLUMNS.items():
        if column not in data.columns:
            raise ValueError(f"{path}: column {raw!r} missing (have {list(data.columns)})")
        values = np.asarray(data[column], dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ValueError(
                f"{path}: column {raw!r} has missing or non-finite values, first at data row "
                f"{bad[0]} ({data.index[bad[0]]})"
            )
    index = data.index
    keep = ~((index.month == 2) & (index.day == 29))
    data = data[keep]
    index = data.index
    canonical = np.datetime64(f"{CANONICAL_YEAR}-01-01T00:00", "s") + np.arange(
        8760
    ) * np.timedelta64(int(HOUR_S), "s")
    if len(index) != 8760:
        raise ValueError(f"{path}: expected 8760 hourly rows (one year), got {len(index)}")
    # Each row must be the hour of the year it is laid onto (the year itself varies by month).
    stamps = index.tz_convert("UTC").tz_localize(None) if index.tz is not None else index
    month = stamps.month.to_numpy()
    day = stamps.day.to_numpy()
    hour = stamps.hour.to_numpy()
    canon = canonical.astype("datetime64[h]")
    c_month = canon.astype("datetime64[M]").astype(np.int64) % 12 + 1
    c_day = (canon.astype("datetime64[D]") - canon.astype("datetime64[M]")).astype(np.int64) + 1
    c_hour = (canon - canon.astype("datetime64[D]")).astype(np.int64)
    mismatch = np.flatnonzero((month != c_month) | (day != c_day) | (hour != c_hour))
    if mismatch.size:
        row = mismatch[0]
        raise ValueError(f"{path}: data row {row} ({index[row]}) is not hour {row} of a year")
    inputs = meta.get("inputs", {}) if isinstance(meta, dict) else {}
    return _pvgis_series(path, data, inputs)


def _pvgis_series(path: Path, data, inputs: dict) -> WeatherSeries:
    """The series of a checked PVGIS table (8760 rows on the canonical year)."""
    offset_h = float(inputs.get("irradiance time offset", 0.0) or 0.0)
    has_components = "dni" in data.columns and "dhi" in data.columns

    def positive(column: str) -> np.ndarray:
        # PVGIS writes -0.0 and the odd tiny negative at night.
        return np.maximum(np.asarray(data[column], dtype=float), 0.0)

    return WeatherSeries(
        time_s=CANONICAL_START_S + HOUR_S * np.arange(8760),
        ambient_c=np.asarray(data["temp_air"], dtype=float),
        ghi_w_m2=positive("ghi"),
        latitude_deg=float(inputs.get("latitude", np.nan)),
        longitude_deg=float(inputs.get("longitude", np.nan)),
        altitude_m=float(inputs.get("elevation", np.nan)),
        source=path.name,
        ghi_time_offset_s=HOUR_S * offset_h,
        dni_w_m2=positive("dni") if has_components else None,
        dhi_w_m2=positive("dhi") if has_components else None,
        sky_temperature_c=sky_temperature_c(data["IR(h)"]) if "IR(h)" in data.columns else None,
    )


def load_weather(path: str | Path) -> WeatherSeries:
    """Load a weather file of any supported format: EPW, TMY3 (CSV) or PVGIS TMY (CSV).

    The format is detected from the first line (EPW: ``LOCATION,...``; TMY3: a site line
    ``USAF,name,state,TZ,lat,lon,alt``; PVGIS: ``Latitude (decimal degrees): ...``); the site
    and the time zone come from the file.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        One line naming the file and the problem (unknown format, missing column, bad value).
    """
    from buildmpc_ros.core import weather_files

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"weather file not found: {path}")
    kind = weather_files.detect_format(path)
    if kind == "epw":
        return weather_files.load_epw(path)
    if kind == "tmy3":
        return weather_files.load_tmy3(path)
    return load_pvgis_tmy(path)


def weather_for(path: str | Path | None) -> WeatherSeries:
    """The weather of ``path`` (any supported format), or the packaged year for an empty path."""
    return load_weather(path) if path else default_weather()


def default_weather() -> WeatherSeries:
    """The typical year shipped with the package (PVGIS, 45°N 8°E, 250 m)."""
    resource = resources.files("buildmpc_ros").joinpath("data", "weather", DEFAULT_WEATHER_FILE)
    with resources.as_file(resource) as path:
        return load_pvgis_tmy(path)


def constant_weather(
    ambient_c: float,
    ghi_w_m2: float = 0.0,
    latitude_deg: float = 45.0,
    longitude_deg: float = 8.0,
    altitude_m: float = 250.0,
) -> WeatherSeries:
    """A year of constant weather, for tests and steady-state studies."""
    hours = np.arange(8760)
    return WeatherSeries(
        time_s=CANONICAL_START_S + HOUR_S * hours,
        ambient_c=np.full(hours.shape, float(ambient_c)),
        ghi_w_m2=np.full(hours.shape, float(ghi_w_m2)),
        latitude_deg=latitude_deg,
        longitude_deg=longitude_deg,
        altitude_m=altitude_m,
        source="constant",
    )
