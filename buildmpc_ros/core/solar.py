"""Solar geometry and the paper's window-gain model.

The sun position comes from pvlib's NREL SPA (vectorised numpy), loaded without pvlib's package
and pandas; each call still has a fixed overhead, so callers pass whole arrays of times (a day
at a time, say) and cache.

The solar gain through a window follows the paper's physics-informed model

    Q_sol = A g max(0, sin(α - α0)) cot(β) I_hor,

with α the sun azimuth (from north, clockwise), β the sun elevation and I_hor the global
horizontal irradiance. ``cot(β) I_hor`` is the irradiance on a vertical surface facing the sun
(:func:`vertical_irradiance`); with ``α0 = orientation - 90°`` the directional factor is
``cos(α - orientation)``, largest when the sun stands straight in front of the window.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from functools import cache
from types import ModuleType

import numpy as np

# pvlib's defaults for its NREL SPA (``get_solarposition(method="nrel_numpy")``).
_SPA_TEMPERATURE_C = 12.0
_SPA_DELTA_T_S = 67.0
_SPA_REFRACTION_DEG = 0.5667


@cache
def _spa() -> ModuleType:
    """pvlib's NREL SPA module (plain numpy) without importing pvlib itself.

    ``import pvlib.spa`` runs ``pvlib/__init__``, which imports pandas (about 40 MB and 0.3 s
    in every process that only needs the sun); the module itself needs only numpy, so it is
    loaded from its file. The numba switch it reads is forced off, as pvlib does for
    ``how="numpy"``.
    """
    spec = importlib.util.find_spec("pvlib")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("pvlib is not installed")
    path = os.path.join(next(iter(spec.submodule_search_locations)), "spa.py")
    module_spec = importlib.util.spec_from_file_location("_buildmpc_pvlib_spa", path)
    module = importlib.util.module_from_spec(module_spec)
    saved = os.environ.pop("PVLIB_USE_NUMBA", None)
    try:
        module_spec.loader.exec_module(module)
    finally:
        if saved is not None:
            os.environ["PVLIB_USE_NUMBA"] = saved
    sys.modules.setdefault("_buildmpc_pvlib_spa", module)
    return module


def sun_position(
    time_s: np.ndarray | float,
    latitude_deg: float,
    longitude_deg: float,
    altitude_m: float = 0.0,
    method: str = "nrel_numpy",
) -> tuple[np.ndarray, np.ndarray]:
    """Apparent sun elevation and azimuth.

    Parameters
    ----------
    time_s : array_like
        UNIX times, s (UTC), any shape.
    latitude_deg, longitude_deg : float
        Site, degrees north / east.
    altitude_m : float
        Site altitude, m (sets the pressure of the refraction correction).
    method : str
        ``"nrel_numpy"`` (the NREL SPA, computed by pvlib's ``spa`` module directly, the
        numbers of ``pvlib.solarposition.get_solarposition`` with that method) or any other
        pvlib algorithm (``"ephemeris"``...), computed through pvlib and pandas.

    Returns
    -------
    elevation_deg, azimuth_deg : ndarray, same shape as ``time_s``
        Apparent (refraction-corrected) elevation above the horizon and azimuth from north,
        clockwise (90° = east, 180° = south), degrees.
    """
    time_s = np.asarray(time_s, dtype=float)
    if not np.isfinite(time_s).all():
        raise ValueError("time_s must be finite")
    for name, value in (("latitude_deg", latitude_deg), ("longitude_deg", longitude_deg)):
        if not np.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")
    if not -90.0 <= latitude_deg <= 90.0:
        raise ValueError(f"latitude_deg must be in [-90, 90], got {latitude_deg}")
    flat = time_s.reshape(-1)
    if flat.size == 0:
        return np.zeros(time_s.shape), np.zeros(time_s.shape)
    if method != "nrel_numpy":
        return _pvlib_position(flat, latitude_deg, longitude_deg, altitude_m, method, time_s.shape)
    # pvlib's standard-atmosphere pressure (``atmosphere.alt2pres``), in mbar for the SPA.
    pressure_mbar = ((44331.514 - altitude_m) / 11880.516) ** (1 / 0.1902632)
    _, _, elevation, _, azimuth, _ = _spa().solar_position(
        flat,
        latitude_deg,
        longitude_deg,
        altitude_m,
        pressure_mbar,
        _SPA_TEMPERATURE_C,
        _SPA_DELTA_T_S,
        _SPA_REFRACTION_DEG,
    )
    return (
        np.asarray(elevation, dtype=float).reshape(time_s.shape),
        np.asarray(azimuth, dtype=float).reshape(time_s.shape),
    )


def _pvlib_position(
    flat: np.ndarray,
    latitude_deg: float,
    longitude_deg: float,
    altitude_m: float,
    method: str,
    shape: tuple[int, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """Sun position by ``pvlib.solarposition.get_solarposition`` (pandas) for ``method``."""
    import pandas as pd
    from pvlib import solarposition

    index = pd.DatetimeIndex(pd.to_datetime(flat, unit="s", utc=True))
    position = solarposition.get_solarposition(
        index, latitude_deg, longitude_deg, altitude=altitude_m, method=method
    )
    elevation = position["apparent_elevation"].to_numpy(dtype=float).reshape(shape)
    azimuth = position["azimuth"].to_numpy(dtype=float).reshape(shape)
    return elevation, azimuth


def vertical_irradiance(
    ghi_w_m2: np.ndarray | float,
    elevation_deg: np.ndarray | float,
    min_elevation_deg: float = 5.0,
    max_w_m2: float = 1000.0,
) -> np.ndarray:
    """Irradiance on a vertical surface facing the sun, the paper's ``I_vert = cot(β) I_hor``.

    Parameters
    ----------
    ghi_w_m2 : array_like
        Global horizontal irradiance, W/m².
    elevation_deg : array_like
        Sun elevation, degrees; broadcast against ``ghi_w_m2``.
    min_elevation_deg : float
        Below this elevation the result is zero: ``cot(β)`` diverges at sunrise and sunset,
        where the horizontal irradiance is mostly diffuse.
    max_w_m2 : float
        Upper bound of the result, W/m² (about the solar constant at the ground).

    Returns
    -------
    ndarray, broadcast shape, W/m², in [0, max_w_m2]
    """
    ghi = np.asarray(ghi_w_m2, dtype=float)
    elevation = np.asarray(elevation_deg, dtype=float)
    if not max_w_m2 >= 0:
        raise ValueError(f"max_w_m2 must be >= 0, got {max_w_m2}")
    if not 0.0 < min_elevation_deg < 90.0:
        raise ValueError(f"min_elevation_deg must be in (0, 90), got {min_elevation_deg}")
    up = elevation >= min_elevation_deg
    beta = np.radians(np.where(up, elevation, 45.0))
    value = np.maximum(ghi, 0.0) * np.cos(beta) / np.sin(beta)
    return np.where(up, np.clip(value, 0.0, max_w_m2), 0.0)


def window_gain_w(
    area_m2: float,
    orientation_deg: float,
    g_value: float,
    ghi_w_m2: np.ndarray | float,
    elevation_deg: np.ndarray | float,
    azimuth_deg: np.ndarray | float,
    min_elevation_deg: float = 5.0,
    max_w_m2: float = 1000.0,
) -> np.ndarray:
    """Solar heat gain through a vertical window, the paper's physics-based model.

    ``Q = A g max(0, cos(α - orientation)) cot(β) I_hor`` (the paper's
    ``max(0, sin(α - α0))`` with ``α0 = orientation - 90°``).

    Parameters
    ----------
    area_m2 : float
        Window area, m², >= 0.
    orientation_deg : float
        Azimuth the window faces, degrees from north clockwise (90 = E, 180 = S).
    g_value : float
        Total solar energy transmittance, 0..1.
    ghi_w_m2, elevation_deg, azimuth_deg : array_like
        Global horizontal irradiance (W/m²) and sun position (degrees), broadcast together.
    min_elevation_deg, max_w_m2 : float
        See :func:`vertical_irradiance`.

    Returns
    -------
    ndarray, broadcast shape
        Heat gain, W, >= 0; zero at night and when the sun is behind the window's plane.
    """
    if not (np.isfinite(area_m2) and area_m2 >= 0):
        raise ValueError(f"area_m2 must be >= 0, got {area_m2}")
    if not 0.0 <= g_value <= 1.0:
        raise ValueError(f"g_value must be in [0, 1], got {g_value}")
    if not np.isfinite(orientation_deg):
        raise ValueError(f"orientation_deg must be finite, got {orientation_deg}")
    facing = np.cos(np.radians(np.asarray(azimuth_deg, dtype=float) - orientation_deg))
    vertical = vertical_irradiance(ghi_w_m2, elevation_deg, min_elevation_deg, max_w_m2)
    return area_m2 * g_value * np.maximum(facing, 0.0) * vertical
