"""Tests of the typical-year weather: file reading, interpolation, exact means, periodicity."""

import csv
from importlib import resources

import numpy as np
import pytest

from buildmpc_ros.core.weather import (
    CANONICAL_START_S,
    DEFAULT_WEATHER_FILE,
    YEAR_S,
    WeatherSeries,
    constant_weather,
    default_weather,
    load_pvgis_tmy,
    typical_year_phase,
)


def unix(stamp: str) -> float:
    return float(np.datetime64(stamp, "s").astype(np.int64))


def weather_file():
    return resources.files("buildmpc_ros").joinpath("data", "weather", DEFAULT_WEATHER_FILE)


def csv_rows() -> dict[str, tuple[float, float]]:
    """The data table of the PVGIS file read with the csv module: 'MMDD:HHMM' -> (T2m, G(h))."""
    text = weather_file().read_text().splitlines()
    start = next(i for i, line in enumerate(text) if line.startswith("time(UTC)"))
    rows = {}
    reader = csv.reader(text[start:])
    header = next(reader)
    t_col, g_col = header.index("T2m"), header.index("G(h)")
    for fields in reader:
        if not fields:
            break
        rows[fields[0][4:]] = (float(fields[t_col]), float(fields[g_col]))
    return rows


def read_header_offset_s() -> float:
    for line in weather_file().read_text().splitlines():
        if line.startswith("Irradiance Time Offset"):
            return 3600.0 * float(line.split(":")[1])
    raise AssertionError("no offset line")


@pytest.fixture(scope="module")
def weather() -> WeatherSeries:
    return default_weather()


@pytest.fixture(scope="module")
def rows():
    return csv_rows()


def test_default_file_site_and_size(weather):
    assert weather.time_s.shape == (8760,)
    assert np.all(np.diff(weather.time_s) == 3600.0)
    assert weather.time_s[0] == CANONICAL_START_S
    assert (weather.latitude_deg, weather.longitude_deg, weather.altitude_m) == (45.0, 8.0, 250.0)
    assert weather.ghi_time_offset_s == pytest.approx(read_header_offset_s())
    assert np.all(weather.ghi_w_m2 >= 0.0)
    # README figures of the file: T min / max / mean -2.3 / 34.3 / 13.6 °C, GHI max 971 W/m².
    assert weather.ambient_c.min() == pytest.approx(-2.3, abs=0.05)
    assert weather.ambient_c.max() == pytest.approx(34.3, abs=0.05)
    assert weather.ambient_c.mean() == pytest.approx(13.6, abs=0.05)
    assert weather.ghi_w_m2.max() == pytest.approx(971, abs=0.5)


@pytest.mark.parametrize(
    "stamp, key",
    [
        ("2025-01-01T00:00", "0101:0000"),
        ("2025-01-01T11:00", "0101:1100"),
        ("2025-03-15T09:00", "0315:0900"),
        ("2025-07-15T12:00", "0715:1200"),
        ("2030-12-31T23:00", "1231:2300"),
        ("2024-06-21T10:00", "0621:1000"),  # leap year, after 29 February
        ("2024-02-29T13:00", "0228:1300"),  # 29 February reads 28 February
        ("1999-10-05T06:00", "1005:0600"),
    ],
)
def test_values_at_sample_instants_equal_csv_rows(weather, rows, stamp, key):
    t = unix(stamp)
    ambient, _ = weather.at(t)
    # Irradiance samples sit at the full hour plus the file's irradiance time offset.
    _, ghi = weather.at(t + read_header_offset_s())
    assert float(ambient) == pytest.approx(rows[key][0], abs=1e-9)
    assert float(ghi) == pytest.approx(max(rows[key][1], 0.0), abs=1e-6)


def test_interpolation_midway(weather, rows):
    t = unix("2026-04-10T12:00")
    ambient, _ = weather.at(t + 1800.0)
    expected = 0.5 * (rows["0410:1200"][0] + rows["0410:1300"][0])
    assert float(ambient) == pytest.approx(expected, abs=1e-9)
    offset = read_header_offset_s()
    _, ghi = weather.at(t + offset + 900.0)
    expected_ghi = 0.75 * rows["0410:1200"][1] + 0.25 * rows["0410:1300"][1]
    assert float(ghi) == pytest.approx(expected_ghi, abs=1e-6)


def test_interpolation_wraps_over_new_year(weather, rows):
    ambient, _ = weather.at(unix("2025-12-31T23:30"))
    expected = 0.5 * (rows["1231:2300"][0] + rows["0101:0000"][0])
    assert float(ambient) == pytest.approx(expected, abs=1e-9)


def test_at_is_vectorised_and_keeps_shape(weather):
    t = unix("2025-05-01T00:00") + 60.0 * np.arange(12).reshape(3, 4)
    ambient, ghi = weather.at(t)
    assert ambient.shape == (3, 4) and ghi.shape == (3, 4)
    for index in np.ndindex(3, 4):
        a, g = weather.at(t[index])
        assert ambient[index] == a and ghi[index] == g


@pytest.mark.parametrize(
    "stamp, step_s, n",
    [
        ("2025-03-03T07:17:13", 60.0, 90),
        ("2025-12-31T20:00", 1800.0, 16),  # across New Year
        ("2024-02-28T18:00", 3600.0, 36),  # across 29 February of a leap year
        ("2023-06-01T00:00", 7.0 * 3600.0, 10),
    ],
)
def test_mean_over_matches_fine_numerical_integral(weather, stamp, step_s, n):
    start = unix(stamp)
    ambient, ghi = weather.mean_over(start, step_s, n)
    assert ambient.shape == (n,) and ghi.shape == (n,)
    sub = 720  # midpoint rule on a fine grid of the piecewise-linear signals
    fine = start + (np.arange(n * sub) + 0.5) * (step_s / sub)
    a_fine, g_fine = weather.at(fine)
    np.testing.assert_allclose(ambient, a_fine.reshape(n, sub).mean(axis=1), atol=2e-3)
    np.testing.assert_allclose(ghi, g_fine.reshape(n, sub).mean(axis=1), atol=0.2)


def test_mean_over_a_whole_year_is_the_sample_mean(weather):
    # The periodic trapezoid integral of hourly samples over a full period is their mean.
    ambient, ghi = weather.mean_over(unix("2025-01-01T00:00"), YEAR_S, 1)
    assert float(ambient[0]) == pytest.approx(weather.ambient_c.mean(), rel=1e-12)
    assert float(ghi[0]) == pytest.approx(weather.ghi_w_m2.mean(), rel=1e-12)
    # From any start in a non-leap year as well.
    ambient, _ = weather.mean_over(unix("2026-08-07T13:21"), YEAR_S, 1)
    assert float(ambient[0]) == pytest.approx(weather.ambient_c.mean(), rel=1e-10)


def test_leap_year_mean_counts_28_february_twice(weather):
    ambient, _ = weather.mean_over(unix("2024-01-01T00:00"), 366 * 86400.0, 1)
    feb28, _ = weather.mean_over(unix("2025-02-28T00:00"), 86400.0, 1)
    expected = (365 * weather.ambient_c.mean() + feb28[0]) / 366
    assert float(ambient[0]) == pytest.approx(float(expected), rel=1e-12)


def test_periodicity_across_years(weather):
    t = unix("2025-01-10T00:00") + 3600.0 * 0.77 * np.arange(11000)  # into January 2026
    a0, g0 = weather.at(t)
    for year in (2026, 2029, 2031, 1995):
        # The same dates and times of another common year (2028 is a leap year in between).
        shift = unix(f"{year}-01-10T00:00") - unix("2025-01-10T00:00")
        a1, g1 = weather.at(t + shift)
        np.testing.assert_array_equal(a0, a1)
        np.testing.assert_array_equal(g0, g1)
    # A leap year matches a common year by date, and 29 February repeats 28 February.
    for stamp_leap, stamp_common in (
        ("2024-03-01T05:30", "2025-03-01T05:30"),
        ("2024-02-29T14:10", "2025-02-28T14:10"),
        ("2024-12-31T23:59", "2025-12-31T23:59"),
        ("2000-02-29T01:00", "2001-02-28T01:00"),
    ):
        assert weather.at(unix(stamp_leap)) == weather.at(unix(stamp_common))
    means_a = weather.mean_over(unix("2025-01-10T00:00"), 1800.0, 48 * 30)
    means_b = weather.mean_over(unix("2029-01-10T00:00"), 1800.0, 48 * 30)
    np.testing.assert_allclose(means_a[0], means_b[0], atol=1e-9)
    np.testing.assert_allclose(means_a[1], means_b[1], atol=1e-7)


def test_typical_year_phase():
    assert typical_year_phase(unix("2025-01-01T00:00")) == 0.0
    assert typical_year_phase(unix("2025-12-31T23:00")) == YEAR_S - 3600.0
    assert typical_year_phase(unix("2024-02-29T06:00")) == typical_year_phase(
        unix("2024-02-28T06:00")
    )
    assert typical_year_phase(unix("2024-12-31T00:00")) == YEAR_S - 86400.0
    assert typical_year_phase(unix("1960-07-01T00:00")) == typical_year_phase(
        unix("2025-07-01T00:00")
    )


def test_missing_file_names_the_path(tmp_path):
    path = tmp_path / "no_such_weather.csv"
    with pytest.raises(FileNotFoundError, match="no_such_weather.csv"):
        load_pvgis_tmy(path)


def _corrupt(tmp_path, old: str, new: str):
    text = weather_file().read_text()
    assert old in text
    path = tmp_path / "broken.csv"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("new", ["", "nan", "n/a"])
def test_missing_values_raise_naming_column_and_row(tmp_path, new):
    path = _corrupt(tmp_path, "20180101:0300,1.85,", f"20180101:0300,{new},")
    with pytest.raises(ValueError, match=r"20180101:0300.*T2m"):
        load_pvgis_tmy(path)


def test_non_numeric_irradiance_raises(tmp_path):
    path = _corrupt(tmp_path, "20180101:1000,4.27,95.75,165.0,", "20180101:1000,4.27,95.75,inf,")
    with pytest.raises(ValueError, match=r"20180101:1000.*G\(h\)"):
        load_pvgis_tmy(path)


def test_truncated_file_raises(tmp_path):
    lines = weather_file().read_text().splitlines()
    path = tmp_path / "short.csv"
    path.write_text("\n".join(lines[:40]) + "\n")
    with pytest.raises(ValueError, match="8760"):
        load_pvgis_tmy(path)


def test_series_validation():
    good = constant_weather(10.0, 0.0)
    with pytest.raises(ValueError, match="ambient_c"):
        WeatherSeries(good.time_s, good.ambient_c[:-1], good.ghi_w_m2, 45.0, 8.0, 0.0, "x")
    bad = good.ambient_c.copy()
    bad[5] = np.nan
    with pytest.raises(ValueError, match="ambient_c.*index 5"):
        WeatherSeries(good.time_s, bad, good.ghi_w_m2, 45.0, 8.0, 0.0, "x")
    with pytest.raises(ValueError, match="canonical year"):
        WeatherSeries(good.time_s + YEAR_S, good.ambient_c, good.ghi_w_m2, 45.0, 8.0, 0.0, "x")
    with pytest.raises(ValueError, match="ghi_w_m2"):
        WeatherSeries(good.time_s, good.ambient_c, -good.ambient_c, 45.0, 8.0, 0.0, "x")
    with pytest.raises(ValueError, match="step_s"):
        good.mean_over(0.0, 0.0, 3)


def test_constant_weather_is_constant():
    w = constant_weather(-3.5, 120.0)
    a, g = w.mean_over(unix("2025-05-05T05:05"), 60.0, 1000)
    np.testing.assert_allclose(a, -3.5, atol=1e-9)
    np.testing.assert_allclose(g, 120.0, atol=1e-7)
