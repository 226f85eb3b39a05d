"""Tests of the sun position and of the paper's window-gain model."""

import numpy as np
import pytest

from buildmpc_ros.core.solar import sun_position, vertical_irradiance, window_gain_w

LAT, LON, ALT = 45.0, 8.0, 250.0
# Obliquity of the ecliptic (2025): the declination at the solstices.
OBLIQUITY_DEG = 23.436


def unix(stamp: str) -> float:
    return float(np.datetime64(stamp, "s").astype(np.int64))


def noon(day: str) -> tuple[float, float, float]:
    """Maximum elevation of the day on a 20 s grid around local noon, its azimuth and time."""
    t = unix(f"{day}T10:00") + 20.0 * np.arange(3 * 180)
    elevation, azimuth = sun_position(t, LAT, LON, ALT)
    k = int(np.argmax(elevation))
    return float(elevation[k]), float(azimuth[k]), float(t[k])


@pytest.mark.parametrize(
    "day, declination_deg",
    [
        # Declination at local noon: the March equinox of 2025 is at 09:01 UTC on the 20th.
        ("2025-03-20", 0.05),
        ("2025-06-21", OBLIQUITY_DEG),
        ("2025-12-21", -OBLIQUITY_DEG),
    ],
)
def test_noon_elevation_is_90_minus_latitude_plus_declination(day, declination_deg):
    elevation, azimuth, _ = noon(day)
    expected = 90.0 - LAT + declination_deg  # 45.0, 68.4, 21.6 degrees
    # Refraction lifts the apparent sun by ~0.02-0.04° at these elevations.
    assert elevation == pytest.approx(expected, abs=0.12)
    assert azimuth == pytest.approx(180.0, abs=0.5)


def test_solar_noon_time_follows_longitude_and_equation_of_time():
    # 8° east: noon 32 min before 12:00 UTC; equation of time ≈ +14 min on 3 November,
    # ≈ -14 min on 11 February (sun dial ahead / behind the clock).
    for day, eot_min in (("2025-11-03", 16.4), ("2025-02-11", -14.2)):
        _, _, t = noon(day)
        minutes = (t - unix(f"{day}T00:00")) / 60.0
        assert minutes == pytest.approx(12 * 60 - 32 - eot_min, abs=1.0)


# pvlib's ephemeris code uses a pandas attribute that pandas deprecates.
@pytest.mark.filterwarnings("ignore:.*dayofyear is deprecated")
def test_matches_pvlib_ephemeris_as_a_second_implementation():
    t = unix("2025-01-10T00:00") + 1800.0 * np.arange(24 * 2 * 60)  # 60 days
    elevation, azimuth = sun_position(t, LAT, LON, ALT)
    elevation_2, azimuth_2 = sun_position(t, LAT, LON, ALT, method="ephemeris")
    up = elevation > 10.0  # refraction models differ near the horizon
    assert up.sum() > 500
    np.testing.assert_allclose(elevation[up], elevation_2[up], atol=0.05)
    np.testing.assert_allclose(azimuth[up], azimuth_2[up], atol=0.05)


def test_sun_position_shapes_and_night():
    t = unix("2025-06-01T00:00") + 3600.0 * np.arange(24).reshape(4, 6)
    elevation, azimuth = sun_position(t, LAT, LON, ALT)
    assert elevation.shape == (4, 6) and azimuth.shape == (4, 6)
    assert elevation.reshape(-1)[0] < 0  # midnight UTC
    assert np.all((azimuth >= 0) & (azimuth < 360))
    scalar_e, _ = sun_position(t[1, 0], LAT, LON, ALT)
    assert scalar_e.shape == () and scalar_e == elevation[1, 0]


def test_vertical_irradiance_is_cot_beta_times_ghi():
    ghi = np.array([100.0, 100.0, 100.0, 400.0, 100.0, 500.0])
    elevation = np.array([45.0, 30.0, 60.0, 10.0, 4.0, -10.0])
    got = vertical_irradiance(ghi, elevation)
    expected = [100.0, 100.0 * np.sqrt(3.0), 100.0 / np.sqrt(3.0), 1000.0, 0.0, 0.0]
    # 400 cot(10°) = 2269 is capped at 1000 W/m²; below 5° elevation and at night: zero
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    assert vertical_irradiance(400.0, 10.0, max_w_m2=5000.0) == pytest.approx(
        400.0 / np.tan(np.radians(10.0))
    )
    assert vertical_irradiance(100.0, 4.0, min_elevation_deg=3.0) > 0.0


def test_window_gain_formula_and_orientation():
    area, g, ghi, elevation = 2.0, 0.5, 500.0, 30.0
    i_vert = ghi / np.tan(np.radians(elevation))
    # The sun due south: a south window sees it face-on.
    assert window_gain_w(area, 180.0, g, ghi, elevation, 180.0) == pytest.approx(area * g * i_vert)
    # The paper's sin(α - α0) with α0 = orientation - 90°.
    for azimuth in (100.0, 150.0, 200.0, 250.0):
        alpha0 = 180.0 - 90.0
        factor = max(0.0, np.sin(np.radians(azimuth - alpha0)))
        got = window_gain_w(area, 180.0, g, ghi, elevation, azimuth)
        assert got == pytest.approx(area * g * factor * i_vert, abs=1e-9)
    # A north window with the sun in the south, an east window with the sun in the west: zero.
    assert window_gain_w(area, 0.0, g, ghi, elevation, 180.0) == 0.0
    assert window_gain_w(area, 90.0, g, ghi, elevation, 270.0) == 0.0
    assert window_gain_w(area, 180.0, g, ghi, -5.0, 180.0) == 0.0


def test_window_gains_over_a_real_day():
    t = unix("2025-03-20T00:00") + 600.0 * np.arange(144)
    elevation, azimuth = sun_position(t, LAT, LON, ALT)
    ghi = np.where(elevation > 0, 800.0 * np.sin(np.radians(np.maximum(elevation, 0))), 0.0)
    south = window_gain_w(1.0, 180.0, 1.0, ghi, elevation, azimuth)
    north = window_gain_w(1.0, 0.0, 1.0, ghi, elevation, azimuth)
    east = window_gain_w(1.0, 90.0, 1.0, ghi, elevation, azimuth)
    night = elevation < 0
    assert np.all(south[night] == 0) and np.all(north[night] == 0)
    k_noon = int(np.argmax(elevation))
    assert south[k_noon] > 0 and north[k_noon] == 0
    # At the equinox the sun stays in the southern half after sunrise: the north window sees
    # it only in the first and last hours, the east window only in the morning.
    assert north.sum() < 0.05 * south.sum()
    assert np.all(east[k_noon + 3 :] == 0) and east[: k_noon - 3].sum() > 0


def test_window_gain_validation():
    with pytest.raises(ValueError, match="g_value"):
        window_gain_w(1.0, 180.0, 1.5, 100.0, 30.0, 180.0)
    with pytest.raises(ValueError, match="area_m2"):
        window_gain_w(-1.0, 180.0, 0.5, 100.0, 30.0, 180.0)
    with pytest.raises(ValueError, match="latitude"):
        sun_position(0.0, 95.0, 8.0, 0.0)


def test_sun_position_is_pvlibs_nrel_spa_bit_for_bit_without_pandas() -> None:
    import subprocess
    import sys

    from buildmpc_ros.core.solar import _pvlib_position

    times = 1735689600.0 + np.arange(0.0, 366 * 86400.0, 1800.0)  # 2025, half-hourly
    for site in ((47.37, 8.54, 408.0), (-33.9, 18.4, 0.0), (64.1, -21.9, 50.0)):
        lean = sun_position(times, *site)
        reference = _pvlib_position(times, *site, "nrel_numpy", times.shape)
        np.testing.assert_array_equal(lean[0], reference[0])
        np.testing.assert_array_equal(lean[1], reference[1])
    code = (
        "import sys; from buildmpc_ros.core.solar import sun_position; "
        "sun_position([0.0], 47.0, 8.0); print('pandas' in sys.modules, 'pvlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_sun_position_is_the_same_whatever_array_it_is_computed_in() -> None:
    # The elevation cache of the model features relies on it.
    times = 1735689600.0 + 900.0 + np.arange(0.0, 3 * 86400.0, 1800.0)
    full = sun_position(times, 47.37, 8.54, 408.0)[0]
    for start in range(0, times.size - 20, 5):
        for count in (1, 4, 16, 17):
            part = sun_position(times[start : start + count], 47.37, 8.54, 408.0)[0]
            np.testing.assert_array_equal(part, full[start : start + count])
