"""Features shared by the dynamics models: time alignment, solar inputs, actuator inputs.

Time alignment (used by every model)
------------------------------------
Control step ``s`` is the interval ``[t_s, t_s + Δt)``; instant ``0`` is now (t0). A
:class:`~buildmpc_ros.core.types.Dataset` row ``k`` holds the temperature measured at instant
``t_k``, the ambient temperature and irradiance averaged over the step that *ended* at ``t_k``,
and the energy, duty and supply temperature of the step that *starts* at ``t_k``. So, for the
step ``s`` that starts at row ``k``:

- its actuator input (energy/duty/supply, mode) is row ``k``;
- its disturbance (ambient, GHI, and the solar features at the middle of the step) is row
  ``k + 1``, the mean over that same step, exactly what a
  :class:`~buildmpc_ros.core.types.Forecast` gives for a horizon step;
- the temperatures at its start and end are rows ``k`` and ``k + 1``.

Models therefore learn the effect of the disturbance *during* a step on the temperature at its
end, and at run time the forecast of step ``j`` plays the role of the measured step mean.

Solar inputs
------------
``I_vert = cot(β) I_hor`` (:func:`buildmpc_ros.core.solar.vertical_irradiance`) with the sun
elevation β taken at the middle of the step, and its one-hot split into τ periods of the day
(:func:`one_hot_solar`). The periods are equal parts of the day in **local mean solar time**
(UTC shifted by longitude/15 h), so that a period keeps its position relative to solar noon
all year and wherever the building is; pass ``longitude_deg=None`` to split the UTC day instead.

Actuator inputs
---------------
See :class:`ActuatorEncoder`: the MPC decides valve duty cycles, and each model input is a
linear function of the duty.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.solar import sun_position, vertical_irradiance
from buildmpc_ros.core.time_cache import make_room
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_OFF, Dataset, Forecast

DAY_S = 86400.0
YEAR_S = 365.2425 * DAY_S
KWH_J = 3.6e6
"""Joules per kilowatt hour: the energy input of the models is in kWh, so that its size is of
the order of the other inputs (well-conditioned regressions)."""

ACTUATORS = ("energy", "valve", "valve_supply")
ACTUATOR_UNITS = {"energy": "energy_kwh", "valve": "valve_signed", "valve_supply": "valve_supply_k"}
_MODE_SIGN = np.array([0.0, 1.0, -1.0])  # indexed by MODE_OFF, MODE_HEATING, MODE_COOLING
_TIME_TOLERANCE = 1e-3  # fraction of a step within which two instants count as equal


#: Largest difference of latitude or longitude, deg, between two places taken for the same
#: site (another weather file or year of the same place): about 50 km.
SITE_TOLERANCE_DEG = 0.5


@dataclass(frozen=True)
class Site:
    """Location of the building, for solar geometry."""

    latitude_deg: float = 45.0
    longitude_deg: float = 8.0
    altitude_m: float = 250.0

    def apart_deg(self, other: Site) -> float:
        """Larger of the latitude and longitude differences to ``other``, deg (longitudes
        compared across the date line)."""
        dlat = abs(self.latitude_deg - other.latitude_deg)
        dlon = abs((self.longitude_deg - other.longitude_deg + 180.0) % 360.0 - 180.0)
        return max(dlat, dlon)

    def same_site(self, other: Site) -> bool:
        """Whether ``other`` is within :data:`SITE_TOLERANCE_DEG` of this site."""
        return self.apart_deg(other) <= SITE_TOLERANCE_DEG

    def to_dict(self) -> dict[str, float]:
        return {
            "latitude_deg": self.latitude_deg,
            "longitude_deg": self.longitude_deg,
            "altitude_m": self.altitude_m,
        }

    @classmethod
    def from_dict(cls, values: dict[str, float]) -> Site:
        try:
            site = cls(
                float(values["latitude_deg"]),
                float(values["longitude_deg"]),
                float(values["altitude_m"]),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(
                f"site must give latitude_deg, longitude_deg, altitude_m: {error}"
            ) from None
        if not (math.isfinite(site.latitude_deg) and -90 <= site.latitude_deg <= 90):
            raise ValueError(f"site latitude_deg must be in [-90, 90], got {site.latitude_deg}")
        if not (math.isfinite(site.longitude_deg) and math.isfinite(site.altitude_m)):
            raise ValueError("site longitude_deg and altitude_m must be finite")
        return site


# ---------------------------------------------------------------------- actuator inputs
class ActuatorEncoder:
    """Linear map from valve duty cycles to a model's actuator input.

    Kinds (the paper's options for Q_act):

    - ``"energy"`` (default; the paper's Q̃_act,i from the energy estimator): the input is the
      estimated energy of the step in kWh, positive when heating, negative when cooling. From a
      planned duty it is ``duty * P_open[mode, i] * Δt`` with ``P_open`` the mean power of room
      i while its valve is open, per mode, fitted by regression of energy on duty through the
      origin (signed: negative for cooling).
    - ``"valve"``: the signed duty, ``+duty`` heating, ``-duty`` cooling (so that all physical
      coefficients are >= 0).
    - ``"valve_supply"``: ``duty * (T_sup - T̄)`` in K, with ``T̄`` the room temperature at the
      start of the step in the training data and the last measured one (held over the
      horizon) at run time, ``T_sup`` the supply temperature. Its sign follows from the
      temperatures.

    In ``MODE_OFF`` every input is zero.

    Attributes
    ----------
    p_open_w : (3, R) array
        Open-valve power per mode (rows MODE_OFF, MODE_HEATING, MODE_COOLING), W; NaN for a
        mode without open-valve data (predictions in that mode then raise ``ValueError``). Only
        used by ``"energy"``.
    """

    def __init__(self, kind: str, rooms: int, step_s: float) -> None:
        if kind not in ACTUATORS:
            raise ValueError(f"actuator must be one of {ACTUATORS}, got {kind!r}")
        self.kind = kind
        self.rooms = int(rooms)
        self.step_s = float(step_s)
        self.p_open_w = np.zeros((3, self.rooms))
        self.p_open_w[1:] = np.nan

    @property
    def unit(self) -> str:
        """Name of the input with its unit, e.g. ``"energy_kwh"``."""
        return ACTUATOR_UNITS[self.kind]

    def fit(self, data: Dataset) -> dict[str, list[float]]:
        """Estimate ``P_open`` from ``data`` (energy kind only); return it per mode, W."""
        self.p_open_w = np.zeros((3, self.rooms))
        for mode in (MODE_HEATING, MODE_COOLING):
            rows = data.mode == mode
            for i in range(self.rooms):
                e = data.energy_j[rows, i]
                b = data.duty[rows, i]
                ok = np.isfinite(e) & np.isfinite(b)
                denominator = float(np.sum(b[ok] ** 2))
                # Fewer than a few minutes of open valve in total: no estimate for this mode.
                if denominator * self.step_s < 300.0:
                    self.p_open_w[mode, i] = np.nan
                else:
                    self.p_open_w[mode, i] = float(np.sum(e[ok] * b[ok])) / denominator
                    self.p_open_w[mode, i] /= self.step_s
        return {
            "heating": [float(v) for v in self.p_open_w[MODE_HEATING]],
            "cooling": [float(v) for v in self.p_open_w[MODE_COOLING]],
        }

    def encode(
        self,
        energy_j: np.ndarray,
        duty: np.ndarray,
        supply_c: np.ndarray,
        mode: np.ndarray,
        tbar_c: np.ndarray,
    ) -> np.ndarray:
        """Actuator input of recorded steps.

        Parameters
        ----------
        energy_j, duty, tbar_c : (..., R) arrays
            Energy (J), duty (0..1) and the temperature ``T̄`` (°C) of each step and room.
        supply_c, mode : (...) arrays
            Supply temperature (°C) and mode of each step.

        Returns
        -------
        (..., R) array in the model's input unit (:attr:`unit`).
        """
        mode = _check_mode(mode)
        if self.kind == "energy":
            return np.asarray(energy_j, dtype=float) / KWH_J
        duty = np.asarray(duty, dtype=float)
        off = (mode == MODE_OFF)[..., None]
        if self.kind == "valve":
            return np.where(off, 0.0, _MODE_SIGN[mode][..., None] * duty)
        supply = np.asarray(supply_c, dtype=float)[..., None]
        return np.where(off, 0.0, duty * (supply - np.asarray(tbar_c, dtype=float)))

    def gain(
        self, mode: np.ndarray | int, supply_c: np.ndarray | float, tbar_c: np.ndarray
    ) -> np.ndarray:
        """Input per unit duty for planned steps.

        Parameters
        ----------
        mode : int or (B,) array
        supply_c : float or (B,) array
            Expected supply temperature, °C.
        tbar_c : (B, R) array
            Last measured room temperatures, °C.

        Returns
        -------
        (B, R) array; the input of a planned step is ``gain * duty``.
        """
        tbar = np.atleast_2d(np.asarray(tbar_c, dtype=float))
        mode = np.broadcast_to(_check_mode(mode), tbar.shape[:1])
        if self.kind == "energy":
            return self.p_open_w[mode] * self.step_s / KWH_J
        if self.kind == "valve":
            return np.broadcast_to(_MODE_SIGN[mode][:, None], tbar.shape).copy()
        supply = np.broadcast_to(np.asarray(supply_c, dtype=float), tbar.shape[:1])[:, None]
        return np.where((mode == MODE_OFF)[:, None], 0.0, supply - tbar)


def _check_mode(mode: np.ndarray | int) -> np.ndarray:
    mode = np.asarray(mode)
    if mode.dtype.kind not in "iu":
        if not np.isfinite(mode).all() or not np.all(mode == np.round(mode)):
            raise ValueError("mode must be integer MODE_OFF, MODE_HEATING or MODE_COOLING")
        mode = mode.astype(np.int64)
    if np.any((mode < MODE_OFF) | (mode > MODE_COOLING)):
        raise ValueError(f"mode must be in {{0, 1, 2}}, got values {np.unique(mode)}")
    return mode.astype(np.int64)


# ---------------------------------------------------------------------- gaps and lags
def run_lengths(time_s: np.ndarray, step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Consecutive rows around each row.

    Parameters
    ----------
    time_s : (K,) array, s
    step_s : float, s

    Returns
    -------
    backward, forward : (K,) int arrays
        Number of rows before (after) row k that follow each other at exactly ``step_s``
        without a gap, up to row k.
    """
    time_s = np.asarray(time_s, dtype=float)
    k = time_s.shape[0]
    if k == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    with np.errstate(invalid="ignore"):
        linked = np.abs(np.diff(time_s) - step_s) <= _TIME_TOLERANCE * step_s
    # Row k starts a new run when it is not linked to row k-1.
    breaks = np.concatenate([[True], ~linked])
    run_id = np.cumsum(breaks) - 1
    run_start = np.flatnonzero(breaks)
    run_end = np.concatenate([run_start[1:], [k]]) - 1
    index = np.arange(k)
    return index - run_start[run_id], run_end[run_id] - index


def lag_matrix(values: np.ndarray, lags: int, time_s: np.ndarray, step_s: float) -> np.ndarray:
    """Lagged copies of a series that respect gaps.

    Parameters
    ----------
    values : (K,) array
    lags : int
        Highest lag δ.
    time_s : (K,) array, s
    step_s : float, s

    Returns
    -------
    (K, δ+1) array
        Column l is ``values[k - l]``, NaN where row ``k - l`` does not exist or a gap lies
        between rows ``k - l`` and ``k``.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.shape != np.shape(time_s):
        raise ValueError("values and time_s must be 1-D of the same length")
    if lags < 0:
        raise ValueError(f"lags must be >= 0, got {lags}")
    backward, _ = run_lengths(time_s, step_s)
    out = np.full((values.shape[0], lags + 1), np.nan)
    for lag in range(lags + 1):
        ok = backward >= lag
        out[ok, lag] = values[np.flatnonzero(ok) - lag]
    return out


def window_starts(data: Dataset, past: int, horizon: int) -> np.ndarray:
    """Rows that can be "now" of a window with ``past`` past steps and ``horizon`` steps.

    A window needs rows ``k - past .. k + horizon`` without a gap. NaN values are not checked
    here (the models drop windows with NaN in what they use).

    Returns
    -------
    (S,) int array of row indices.
    """
    backward, forward = run_lengths(data.time_s, data.step_s)
    return np.flatnonzero((backward >= past) & (forward >= horizon)).astype(np.int64)


def neighbour_matrix(
    room_names: list[str], neighbours: dict[str, list[str]]
) -> tuple[np.ndarray, np.ndarray]:
    """Averaging matrix of the neighbour temperatures (read-only arrays, computed once per
    rooms and neighbours: the controller asks for it at every instant).

    Returns
    -------
    weights : (R, R) array
        ``weights @ T`` is the mean temperature of each room's measured neighbours (zero row
        for a room without neighbours).
    has_neighbours : (R,) bool array
    """
    key = tuple(room_names), tuple((room, tuple(o)) for room, o in neighbours.items())
    return _neighbour_matrix(*key)


@functools.lru_cache(maxsize=32)
def _neighbour_matrix(
    room_names: tuple[str, ...], neighbours: tuple[tuple[str, tuple[str, ...]], ...]
) -> tuple[np.ndarray, np.ndarray]:
    room_names, neighbours = list(room_names), dict(neighbours)
    r = len(room_names)
    weights = np.zeros((r, r))
    for i, room in enumerate(room_names):
        others = [room_names.index(o) for o in dict.fromkeys(neighbours.get(room, [])) if o != room]
        if others:
            weights[i, others] = 1.0 / len(others)
    has_neighbours = weights.sum(axis=1) > 0
    weights.setflags(write=False)
    has_neighbours.setflags(write=False)
    return weights, has_neighbours


# ---------------------------------------------------------------------- solar and time
def solar_hour(time_s: np.ndarray, longitude_deg: float | None = None) -> np.ndarray:
    """Hour of the day, 0 <= h < 24: local mean solar time, or UTC if ``longitude_deg`` is
    None."""
    shift = 0.0 if longitude_deg is None else float(longitude_deg) * 240.0
    seconds = np.mod(np.asarray(time_s, dtype=float) + shift, DAY_S)
    return seconds / 3600.0


def one_hot_solar(
    i_vert_w_m2: np.ndarray, time_s: np.ndarray, tau: int, longitude_deg: float | None = None
) -> np.ndarray:
    """One-hot split of the vertical irradiance into τ equal periods of the day.

    Parameters
    ----------
    i_vert_w_m2 : (K,) array
        Vertical irradiance, W/m².
    time_s : (K,) array
        Instant that fixes the period of each value (the middle of the step), UNIX s.
    tau : int
        Number of periods τ >= 1; period p covers hours ``[24 p/τ, 24 (p+1)/τ)``.
    longitude_deg : float or None
        Local mean solar time at this longitude (degrees east); None: UTC.

    Returns
    -------
    (K, τ) array, W/m²
        Row k is zero except in the column of its period, which holds ``i_vert_w_m2[k]``, so
        the rows sum back to ``i_vert_w_m2`` exactly.
    """
    i_vert = np.asarray(i_vert_w_m2, dtype=float)
    time_s = np.asarray(time_s, dtype=float)
    if i_vert.ndim != 1 or time_s.shape != i_vert.shape:
        raise ValueError("i_vert_w_m2 and time_s must be 1-D of the same length")
    if int(tau) != tau or tau < 1:
        raise ValueError(f"tau must be a positive integer, got {tau}")
    tau = int(tau)
    period = np.minimum((solar_hour(time_s, longitude_deg) * tau / 24.0).astype(np.int64), tau - 1)
    out = np.zeros((i_vert.shape[0], tau))
    out[np.arange(i_vert.shape[0]), period] = i_vert
    return out


def time_of_day_features(time_s: np.ndarray, longitude_deg: float | None = None) -> np.ndarray:
    """(..., 2) array: sine and cosine of the (local solar) time of day."""
    angle = 2.0 * np.pi * solar_hour(time_s, longitude_deg) / 24.0
    return np.stack([np.sin(angle), np.cos(angle)], axis=-1)


def time_of_year_features(time_s: np.ndarray) -> np.ndarray:
    """(..., 2) array: sine and cosine of the time of year (a mean tropical year from 1970)."""
    angle = 2.0 * np.pi * np.mod(np.asarray(time_s, dtype=float), YEAR_S) / YEAR_S
    return np.stack([np.sin(angle), np.cos(angle)], axis=-1)


def vertical_irradiance_at(time_s: np.ndarray, ghi_w_m2: np.ndarray, site: Site) -> np.ndarray:
    """Vertical irradiance ``cot(β) I_hor`` with the sun elevation at ``time_s``.

    Parameters
    ----------
    time_s : array, UNIX s (the middle of each step)
    ghi_w_m2 : array of the same shape, W/m² (NaN stays NaN by day, is 0 at night)
    site : Site

    Returns
    -------
    array of the same shape, W/m²
    """
    time_s = np.asarray(time_s, dtype=float)
    ghi = np.asarray(ghi_w_m2, dtype=float)
    if time_s.shape != ghi.shape:
        raise ValueError(f"time_s {time_s.shape} and ghi_w_m2 {ghi.shape} differ in shape")
    elevation = _cached_elevation(time_s.tobytes(), site)
    return vertical_irradiance(ghi, elevation.reshape(time_s.shape))


# Sun elevation per site and exact time, deg. The SPA is elementwise (the same time gives the
# same bits whatever array it is computed in), so values computed ahead are exact.
_ELEVATION: dict[Site, dict[float, float]] = {}
_ELEVATION_MAX = 100_000
# On a miss, the times of the next two days on the same grid are computed too: the next
# control steps' horizons then hit the cache (a call of the SPA costs milliseconds).
_AHEAD_S = 2 * DAY_S
_AHEAD_MAX = 1024


def clear_elevation_cache() -> None:
    """Forget every cached sun elevation (the benchmark times its passes from a cold cache)."""
    _ELEVATION.clear()


def _cached_elevation(time_bytes: bytes, site: Site) -> np.ndarray:
    times = np.frombuffer(time_bytes, dtype=float)
    cache = _ELEVATION.setdefault(site, {})
    keys = times.tolist()
    missing = np.array(sorted({t for t in keys if t not in cache}), dtype=float)
    if missing.size:
        spacing = np.diff(np.unique(times))
        step = float(spacing.min()) if spacing.size else 0.0
        count = min(int(_AHEAD_S // step), _AHEAD_MAX) if step > 0 else 0
        if make_room(cache, float(times.min()), missing.size + count, _ELEVATION_MAX):
            missing = np.unique(times)  # emptied: every time asked for is missing now
        ahead = missing[-1] + step * np.arange(1, count + 1)
        query = np.concatenate([missing, ahead])
        elevation, _ = sun_position(query, site.latitude_deg, site.longitude_deg, site.altitude_m)
        cache.update(zip(query.tolist(), np.asarray(elevation, dtype=float).tolist(), strict=True))
    return np.array([cache[t] for t in keys], dtype=float)


# ---------------------------------------------------------------------- timelines
@dataclass
class Timeline:
    """B prediction windows on the step grid, the common input of all models.

    ``P`` past steps (-P..-1) and ``N`` horizon steps (0..N-1); instants -P..0 are measured.

    Attributes
    ----------
    t0_s : (B,) array
        Now, UNIX s.
    temperature_c : (B, P+1, R) array
        Measured room temperatures at instants -P..0, °C.
    ambient_c, ghi_w_m2, i_vert_w_m2 : (B, P+N) arrays
        Mean ambient temperature (°C), GHI and vertical irradiance (W/m²) of steps -P..N-1.
    mid_s : (B, P+N) array
        Middle of each step, UNIX s.
    past_input : (B, P, R) array
        Actuator input of the past steps, model units.
    future_gain : (B, R) array
        Actuator input per unit duty of the planned steps.
    future_input : (B, N, R) array or None
        Actuator input recorded in the data for the horizon steps (data windows only).
    future_temperature_c : (B, N, R) array or None
        Measured temperatures at instants 1..N (data windows only), °C.
    neighbour_weights : (R, R) array, has_neighbours : (R,) bool array
        See :func:`neighbour_matrix`.
    site : Site
    """

    t0_s: np.ndarray
    temperature_c: np.ndarray
    ambient_c: np.ndarray
    ghi_w_m2: np.ndarray
    i_vert_w_m2: np.ndarray
    mid_s: np.ndarray
    past_input: np.ndarray
    future_gain: np.ndarray
    future_input: np.ndarray | None
    future_temperature_c: np.ndarray | None
    neighbour_weights: np.ndarray
    has_neighbours: np.ndarray
    site: Site

    @property
    def windows(self) -> int:
        return int(self.t0_s.shape[0])

    @property
    def past(self) -> int:
        return int(self.temperature_c.shape[1]) - 1

    @property
    def horizon(self) -> int:
        return int(self.ambient_c.shape[1]) - self.past

    @property
    def rooms(self) -> int:
        return int(self.temperature_c.shape[2])

    @property
    def neighbour_temperature_c(self) -> np.ndarray:
        """(B, P+1, R) mean measured neighbour temperature at instants -P..0 (0 without)."""
        return self.temperature_c @ self.neighbour_weights.T

    def select(self, windows: np.ndarray) -> Timeline:
        """The windows ``windows`` (index array or boolean mask) as a timeline."""

        def take(array: np.ndarray | None) -> np.ndarray | None:
            return None if array is None else array[windows]

        return Timeline(
            t0_s=self.t0_s[windows],
            temperature_c=self.temperature_c[windows],
            ambient_c=self.ambient_c[windows],
            ghi_w_m2=self.ghi_w_m2[windows],
            i_vert_w_m2=self.i_vert_w_m2[windows],
            mid_s=self.mid_s[windows],
            past_input=self.past_input[windows],
            future_gain=self.future_gain[windows],
            future_input=take(self.future_input),
            future_temperature_c=take(self.future_temperature_c),
            neighbour_weights=self.neighbour_weights,
            has_neighbours=self.has_neighbours,
            site=self.site,
        )


def history_timeline(
    history: Dataset,
    forecast: Forecast,
    past: int,
    encoder: ActuatorEncoder,
    site: Site,
    neighbours: dict[str, list[str]],
) -> Timeline:
    """One window from a history (last row is now) and a forecast, for ``predict``.

    Raises ``ValueError`` when the history is too short, has a gap or NaN in what is used, or
    the forecast does not start now.
    """
    rows = past + 1
    if len(history) < rows:
        raise ValueError(f"history needs at least {rows} rows, got {len(history)}")
    h = history.select(slice(len(history) - rows, len(history)))
    with np.errstate(invalid="ignore"):
        steps_s = np.diff(h.time_s)
    if not (np.abs(steps_s - h.step_s) <= _TIME_TOLERANCE * h.step_s).all():
        raise ValueError(f"the last {rows} history rows must follow each other by step_s")
    n = forecast.horizon
    if n < 1:
        raise ValueError("forecast horizon must be at least one step")
    t0 = float(h.time_s[-1])
    if abs(float(forecast.time_s[0]) - t0) > 0.5 * history.step_s:
        raise ValueError(
            f"forecast starts at {forecast.time_s[0]}, not at the last history row {t0}"
        )
    temperature = h.temperature_c
    if not np.isfinite(temperature).all():
        raise ValueError(f"history temperatures of the last {rows} rows contain NaN")
    # Past steps -P..-1 start at rows 0..P-1 and their means are stored in rows 1..P.
    past_ambient = h.ambient_c[1:]
    past_ghi = h.ghi_w_m2[1:]
    if not (np.isfinite(past_ambient).all() and np.isfinite(past_ghi).all()):
        raise ValueError("history ambient_c/ghi_w_m2 contain NaN in the rows the model reads")
    past_input = encoder.encode(
        h.energy_j[:-1], h.duty[:-1], h.supply_c[:-1], h.mode[:-1], temperature[:-1]
    )
    if not np.isfinite(past_input).all():
        raise ValueError(
            f"history actuator data ({encoder.kind}) contain NaN in the rows the model reads"
        )
    if not (np.isfinite(forecast.ambient_c).all() and np.isfinite(forecast.ghi_w_m2).all()):
        raise ValueError("forecast contains NaN")
    mid = np.concatenate([h.time_s[:-1] + 0.5 * h.step_s, forecast.time_s + 0.5 * forecast.step_s])
    ghi = np.concatenate([past_ghi, forecast.ghi_w_m2])
    gain = encoder.gain(forecast.mode, forecast.supply_c, temperature[-1][None])
    if not np.isfinite(gain).all():
        raise ValueError(
            f"no actuator gain for mode {forecast.mode}: the model was fitted without open "
            "valves in this mode, or the supply temperature is not finite"
        )
    weights, has = neighbour_matrix(history.room_names, neighbours)
    return Timeline(
        t0_s=np.array([t0]),
        temperature_c=temperature[None],
        ambient_c=np.concatenate([past_ambient, forecast.ambient_c])[None],
        ghi_w_m2=ghi[None],
        i_vert_w_m2=vertical_irradiance_at(mid, ghi, site)[None],
        mid_s=mid[None],
        past_input=past_input[None],
        future_gain=gain,
        future_input=None,
        future_temperature_c=None,
        neighbour_weights=weights,
        has_neighbours=has,
        site=site,
    )


def data_timelines(
    data: Dataset,
    starts: np.ndarray,
    past: int,
    horizon: int,
    encoder: ActuatorEncoder,
    site: Site,
    neighbours: dict[str, list[str]],
    partial: bool = False,
) -> Timeline:
    """Windows cut from a data set, with the recorded inputs and temperatures of the horizon.

    Parameters
    ----------
    data : Dataset
    starts : (B,) int array
        Row of "now" of each window; ``past`` consecutive rows must precede it.
    past, horizon : int
    encoder, site, neighbours
        Of the model.
    partial : bool
        If False every window must have ``horizon`` consecutive rows after its start
        (:func:`window_starts`); if True, horizon steps beyond a gap or the end are NaN.

    Returns
    -------
    Timeline with ``future_input`` and ``future_temperature_c``. NaN in the data stays NaN.
    """
    starts = np.asarray(starts, dtype=np.int64)
    rows = _WindowRows.cut(data, starts, past, horizon, partial)
    masked = rows.masked
    temperature = data.temperature_c[starts[:, None] + np.arange(-past, 1)[None]]
    row_i_vert = vertical_irradiance_at(data.time_s - 0.5 * data.step_s, data.ghi_w_m2, site)
    past_input, future_input = _encoded_inputs(data, rows, temperature, encoder)
    t_now = temperature[:, -1]
    with np.errstate(invalid="ignore"):
        gain = encoder.gain(data.mode[starts], data.supply_c[starts], t_now)
    weights, has = neighbour_matrix(data.room_names, neighbours)
    return Timeline(
        t0_s=data.time_s[starts].astype(float),
        temperature_c=temperature,
        ambient_c=masked(data.ambient_c, rows.end_rows),
        ghi_w_m2=masked(data.ghi_w_m2, rows.end_rows),
        i_vert_w_m2=masked(row_i_vert, rows.end_rows),
        mid_s=data.time_s[starts][:, None] + (rows.offsets[None] + 0.5) * data.step_s,
        past_input=past_input,
        future_gain=gain,
        future_input=future_input,
        future_temperature_c=masked(data.temperature_c, rows.end_rows)[:, past:],
        neighbour_weights=weights,
        has_neighbours=has,
        site=site,
    )


@dataclass(frozen=True)
class _WindowRows:
    """The data rows of B windows' steps ``-past..horizon-1`` (S = past + horizon of them).

    Attributes
    ----------
    past : int
    offsets : (S,) int array
        Step numbers ``-past..horizon-1`` relative to "now".
    start_rows : (B, S) int array
        Row where each step starts (clipped into the data).
    end_rows : (B, S) int array
        Row after it, which holds the step's means (clipped into the data).
    valid_step : (B, S) bool array
        The step ends inside the window's run of consecutive rows.
    """

    past: int
    offsets: np.ndarray
    start_rows: np.ndarray
    end_rows: np.ndarray
    valid_step: np.ndarray

    @classmethod
    def cut(
        cls, data: Dataset, starts: np.ndarray, past: int, horizon: int, partial: bool
    ) -> _WindowRows:
        """Check the starts (B,) against the data's runs and cut their windows' rows."""
        if starts.ndim != 1:
            raise ValueError("starts must be 1-D")
        k = len(data)
        backward, forward = run_lengths(data.time_s, data.step_s)
        if starts.size and (starts.min() < 0 or starts.max() >= k):
            raise ValueError(f"starts must be row indices in [0, {k})")
        if np.any(backward[starts] < past):
            raise ValueError(f"every start needs {past} consecutive rows before it")
        if not partial and np.any(forward[starts] < horizon):
            raise ValueError(f"every start needs {horizon} consecutive rows after it")
        offsets = np.arange(-past, horizon)
        act_rows = starts[:, None] + offsets[None]  # row where step s starts
        return cls(
            past=past,
            offsets=offsets,
            start_rows=np.clip(act_rows, 0, k - 1),
            end_rows=np.clip(act_rows + 1, 0, k - 1),
            valid_step=offsets[None] < forward[starts][:, None],  # step ends inside the run
        )

    def masked(self, array: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``array[rows]`` as float, NaN in the steps beyond the window's run."""
        out = array[rows].astype(float)
        mask = self.valid_step if out.ndim == 2 else self.valid_step[..., None]
        return np.where(mask, out, np.nan)


def _encoded_inputs(
    data: Dataset, rows: _WindowRows, temperature: np.ndarray, encoder: ActuatorEncoder
) -> tuple[np.ndarray, np.ndarray]:
    """The actuator inputs of the past (B, P, R) and of the horizon (B, N, R) steps.

    ``temperature`` (B, P + 1, R) °C are the windows' room temperatures up to now; the
    horizon's inputs are encoded at the temperature of now, and are NaN beyond the run.
    """
    past = rows.past
    act = rows.start_rows
    past_input = encoder.encode(
        data.energy_j[act[:, :past]],
        data.duty[act[:, :past]],
        data.supply_c[act[:, :past]],
        data.mode[act[:, :past]],
        temperature[:, :past],
    )
    fut = act[:, past:]
    t_now = temperature[:, -1]
    future_input = encoder.encode(
        data.energy_j[fut],
        data.duty[fut],
        data.supply_c[fut],
        data.mode[fut],
        np.broadcast_to(t_now[:, None, :], (*fut.shape, data.temperature_c.shape[1])),
    )
    future_input = np.where(rows.valid_step[:, past:, None], future_input, np.nan)
    return past_input, future_input
