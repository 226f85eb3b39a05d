"""Solar irradiance on the building's windows and outer surfaces, from pvlib.

Computed once per weather sample (hourly), vectorised, for every window and opaque outer
surface of a building (:func:`solar_inputs`):

- beam and diffuse components: the file's DNI and DHI, or where a file has only GHI the Erbs
  decomposition (:func:`pvlib.irradiance.erbs`);
- plane-of-array irradiance: :func:`pvlib.irradiance.get_total_irradiance` with the Perez
  (1990) sky-diffuse model and the ground-reflected part of an isotropic ground of the
  building's ``ground_reflectance``; the sun position from
  :func:`buildmpc_ros.core.solar.sun_position` (NREL SPA) at each irradiance sample instant;
- angle dependence of the glazing (:func:`glazing_iam`): Fresnel reflection and absorption of
  a glass pane (:func:`pvlib.iam.physical`, n = 1.526, K = 4 /m, L = 2 mm, relative to
  normal incidence) raised to the number of panes (inter-reflections between the panes are
  neglected); for diffuse light the same function integrated over the sky and ground
  (:func:`pvlib.iam.marion_integrate`, Marion 2017);
- absorbed solar on opaque outer faces: the plane irradiance times the construction's
  outside absorptance;
- blinds: a window's solar gains are multiplied by its ``blind_factor`` while its blind is
  closed: in the warm season (running mean ambient above ``blinds_season_above_c``) when the
  irradiance on it exceeds ``blind_close_above_w_m2`` (an automatic rule of the kind of
  EnergyPlus's "OnIfHighSolarOnWindow" control).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.solar import sun_position
from buildmpc_ros.core.units import HOUR_S
from buildmpc_ros.core.weather import WeatherSeries

_IAM_GRID_DEG = np.linspace(0.0, 90.0, 181)


def glazing_iam(aoi_deg: np.ndarray, panes: int) -> np.ndarray:
    """Transmittance of a glazing at incidence ``aoi_deg`` relative to normal incidence.

    Parameters
    ----------
    aoi_deg : array_like
        Angle of incidence, degrees (≥ 90: zero).
    panes : int
        Number of panes.
    """
    from pvlib.iam import physical

    aoi = np.asarray(aoi_deg, dtype=float)
    iam = np.asarray(physical(np.clip(aoi, 0.0, 90.0)), dtype=float) ** panes
    return np.where(aoi < 90.0, iam, 0.0)


@functools.lru_cache(maxsize=256)
def diffuse_iam(tilt_deg: float, panes: int) -> tuple[float, float]:
    """Sky and ground diffuse angle modifiers of a glazing tilted ``tilt_deg`` (Marion)."""
    from pvlib.iam import marion_integrate

    def function(aoi):
        return glazing_iam(aoi, panes)

    # Cached: a numerical integral over the sky dome, the same for every window of a block
    # that shares tilt and panes (two per window and room otherwise, most of a block's set-up).
    sky = float(marion_integrate(function, tilt_deg, "sky"))
    ground = float(marion_integrate(function, tilt_deg, "ground")) if tilt_deg > 0 else 0.0
    return sky, ground


def components(weather: WeatherSeries, zenith_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DNI and DHI of the weather (W/m²): the file's, or the Erbs decomposition of GHI."""
    if weather.dni_w_m2 is not None:
        return np.asarray(weather.dni_w_m2), np.asarray(weather.dhi_w_m2)
    import pandas as pd
    from pvlib.irradiance import erbs

    times = pd.DatetimeIndex(pd.to_datetime(weather.irradiance_time_s, unit="s", utc=True))
    parts = erbs(weather.ghi_w_m2, zenith_deg, times.day_of_year.to_numpy())
    return np.asarray(parts["dni"], dtype=float), np.asarray(parts["dhi"], dtype=float)


@dataclass(frozen=True)
class SkyState:
    """Sun position and irradiance components at the weather's irradiance samples, (H,)."""

    zenith_deg: np.ndarray
    azimuth_deg: np.ndarray
    dni_w_m2: np.ndarray
    dhi_w_m2: np.ndarray
    ghi_w_m2: np.ndarray
    dni_extra_w_m2: np.ndarray
    airmass: np.ndarray


def sky_state(weather: WeatherSeries) -> SkyState:
    """Sun and sky at the irradiance samples of ``weather`` (NREL SPA, Kasten-Young airmass)."""
    import pandas as pd
    from pvlib.atmosphere import get_relative_airmass
    from pvlib.irradiance import get_extra_radiation

    times = weather.irradiance_time_s
    elevation, azimuth = sun_position(
        times, weather.latitude_deg, weather.longitude_deg, weather.altitude_m
    )
    zenith = 90.0 - elevation
    dni, dhi = components(weather, zenith)
    index = pd.DatetimeIndex(pd.to_datetime(times, unit="s", utc=True))
    extra = np.asarray(get_extra_radiation(index), dtype=float)
    airmass = np.nan_to_num(np.asarray(get_relative_airmass(zenith), dtype=float), nan=40.0)
    # No beam below the horizon, whatever the file says (a sunrise hour's mean can have some).
    dni = np.where(zenith < 90.0, dni, 0.0)
    return SkyState(zenith, azimuth, dni, dhi, np.asarray(weather.ghi_w_m2), extra, airmass)


def plane_irradiance(sky: SkyState, tilt_deg: float, azimuth_deg: float, albedo: float):
    """Beam, sky-diffuse and ground-reflected irradiance on a plane and the incidence angle.

    Returns
    -------
    beam, sky_diffuse, ground : (H,) arrays, W/m²
    aoi_deg : (H,) array, degrees
    """
    from pvlib.irradiance import aoi, get_total_irradiance

    poa = get_total_irradiance(
        tilt_deg,
        azimuth_deg,
        sky.zenith_deg,
        sky.azimuth_deg,
        sky.dni_w_m2,
        sky.ghi_w_m2,
        sky.dhi_w_m2,
        dni_extra=sky.dni_extra_w_m2,
        airmass=sky.airmass,
        albedo=albedo,
        model="perez",
    )
    angle = np.asarray(aoi(tilt_deg, azimuth_deg, sky.zenith_deg, sky.azimuth_deg), dtype=float)

    def clean(key):
        return np.maximum(np.nan_to_num(np.asarray(poa[key], dtype=float)), 0.0)

    return clean("poa_direct"), clean("poa_sky_diffuse"), clean("poa_ground_diffuse"), angle


@dataclass(frozen=True)
class WindowSolar:
    """Hourly solar quantities of one window, at the irradiance samples, (H,) arrays.

    ``incident_w_m2`` on the outer plane; ``beam_w``, ``diffuse_w`` transmitted into the room
    as short-wave radiation, ``absorbed_w`` absorbed in the panes and passed inwards, all
    with the blind rule applied; ``closed`` the blind state.
    """

    incident_w_m2: np.ndarray
    beam_w: np.ndarray
    diffuse_w: np.ndarray
    absorbed_w: np.ndarray
    closed: np.ndarray


def window_solar(window, sky: SkyState, albedo: float, warm_season: np.ndarray) -> WindowSolar:
    """Solar gains of a :class:`~buildmpc_ros.core.building.Window` at every weather sample."""
    beam, diffuse, ground, angle = plane_irradiance(
        sky, window.tilt_deg, window.orientation_deg, albedo
    )
    iam_sky, iam_ground = diffuse_iam(window.tilt_deg, window.panes)
    glass = window.area_m2 * (1.0 - window.frame_fraction)
    incident = beam + diffuse + ground
    closed = warm_season & (incident > window.blind_close_above_w_m2)
    shade = np.where(closed, window.blind_factor, 1.0)
    beam_in = glass * glazing_iam(angle, window.panes) * beam * shade
    diffuse_in = glass * (iam_sky * diffuse + iam_ground * ground) * shade
    absorbed = (window.shgc - window.transmittance) * (beam_in + diffuse_in)
    return WindowSolar(
        incident_w_m2=incident,
        beam_w=window.transmittance * beam_in,
        diffuse_w=window.transmittance * diffuse_in,
        absorbed_w=absorbed,
        closed=closed,
    )


def surface_irradiance(surface, sky: SkyState, albedo: float) -> np.ndarray:
    """Total irradiance on the outer face of an opaque surface, (H,) W/m²."""
    beam, diffuse, ground, _ = plane_irradiance(
        sky, surface.tilt_deg, surface.orientation_deg, albedo
    )
    return beam + diffuse + ground


def warm_season(weather: WeatherSeries, window_h: float, above_c: float) -> np.ndarray:
    """True where the trailing running mean ambient over ``window_h`` exceeds ``above_c``.

    On the weather's sample grid (hourly), wrapping round the typical year.
    """
    ambient = np.asarray(weather.ambient_c)
    n = max(1, int(round(window_h * HOUR_S / np.median(np.diff(weather.time_s)))))
    padded = np.concatenate([ambient[-n:], ambient])
    cumulative = np.concatenate([[0.0], np.cumsum(padded)])
    mean = (cumulative[n:-1] - cumulative[: -n - 1]) / n
    return mean > above_c
