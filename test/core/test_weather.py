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


# ----------------------------------------------------------------- other formats, components

EPW = resources.files("buildmpc_ros").joinpath("data", "weather", "725650TYCST.epw")


@pytest.fixture(scope="module")
def denver():
    from buildmpc_ros.core.weather import load_weather

    return load_weather(EPW)


def test_epw_site_time_zone_and_figures(denver):
    # The BESTEST notes: Denver Intl 39.83 N -104.65, UTC-7, 1650 m; dry bulb min -19.4
    # (31 Dec hour 24), max 40.0; global horizontal irradiation 1670 kWh/(m² a).
    assert (denver.latitude_deg, denver.longitude_deg, denver.altitude_m) == (
        39.83,
        -104.65,
        1650.0,
    )
    assert denver.utc_offset_h == -7.0
    assert denver.ambient_c.min() == -19.4 and denver.ambient_c.max() == 40.0
    assert denver.ghi_w_m2.sum() / 1e3 == pytest.approx(1670.2, abs=0.5)
    assert denver.dni_w_m2 is not None and denver.sky_temperature_c is not None
    # Local 24:00 of 31 December is 07:00 UTC of 1 January: the coldest record wraps round.
    cold = unix("2001-01-01T07:00")
    assert float(denver.at(cold)[0]) == pytest.approx(-19.4)
    # Irradiance is the mean of the hour ending at the stamp: sampled half an hour earlier.
    assert denver.ghi_time_offset_s == -1800.0
    # The sky is colder than the air, most of all on clear dry nights.
    assert np.mean(denver.sky_temperature_c - denver.ambient_c) < -5.0


def test_pvgis_keeps_beam_diffuse_and_sky(weather):
    assert weather.dni_w_m2 is not None and weather.dhi_w_m2 is not None
    assert weather.sky_temperature_c is not None
    # GHI = DNI cos(zenith) + DHI to within the file's rounding, at the same instants.
    from buildmpc_ros.core.solar import sun_position

    elevation, _ = sun_position(weather.irradiance_time_s, 45.0, 8.0, 250.0)
    up = elevation > 10.0
    closure = weather.dni_w_m2 * np.sin(np.radians(elevation)) + weather.dhi_w_m2
    assert np.median(np.abs(closure[up] - weather.ghi_w_m2[up])) < 10.0


def test_tmy3_is_read_with_pvlib(tmp_path, denver):
    # A TMY3 file written from the EPW's hours (the format of NSRDB TMY3 CSV files).
    from buildmpc_ros.core.weather import load_weather

    lines = ["725650,DENVER INTL AP,CO,-7.0,39.833,-104.65,1650"]
    lines.append(
        "Date (MM/DD/YYYY),Time (HH:MM),GHI (W/m^2),DNI (W/m^2),DHI (W/m^2),"
        "Dry-bulb (C),Dew-point (C)"
    )
    start = np.datetime64("2001-01-01T01:00")
    for hour in range(8760):
        stamp = start + np.timedelta64(hour, "h")
        text = str(stamp)
        month, day, hh = text[5:7], text[8:10], text[11:13]
        if hh == "00":  # TMY3 writes the last hour of a day as 24:00 of that day
            prev = str(stamp - np.timedelta64(1, "D"))
            month, day, hh = prev[5:7], prev[8:10], "24"
        lines.append(f"{month}/{day}/2001,{hh}:00,{100 * (hour % 7)},{50},{20},{hour % 30},{-5}")
    path = tmp_path / "site_TYA.CSV"
    path.write_text("\n".join(lines) + "\n")
    w = load_weather(path)
    assert w.utc_offset_h == -7.0 and w.latitude_deg == 39.833
    assert w.time_s.shape == (8760,) and w.dni_w_m2 is not None
    # The first record (01:00 local on 1 January) is 08:00 UTC.
    assert float(w.at(unix("2001-01-01T08:00"))[0]) == pytest.approx(0.0)
    assert float(w.at(unix("2001-01-01T09:00"))[0]) == pytest.approx(1.0)


@pytest.mark.parametrize(
    "text, message",
    [
        ("hello world\n", "unknown weather format"),
        ("LOCATION,X,,,,1,2,3,4,5\nnot an epw\n", "cannot read EPW file|8760 hourly records"),
    ],
)
def test_bad_files_give_one_line(tmp_path, text, message):
    from buildmpc_ros.core.weather import load_weather

    path = tmp_path / "bad.epw"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        load_weather(path)
    assert "\n" not in str(info.value)


def test_epw_missing_value_names_the_column(tmp_path):
    from buildmpc_ros.core.weather import load_weather

    lines = EPW.read_text().splitlines()
    fields = lines[8 + 100].split(",")
    fields[6] = "99.9"  # dry bulb missing
    lines[8 + 100] = ",".join(fields)
    path = tmp_path / "gap.epw"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"'temp_air' has a missing value at data row 101"):
        load_weather(path)


def test_weather_for_empty_path_is_the_packaged_year():
    from buildmpc_ros.core.weather import weather_for

    assert weather_for("").source == DEFAULT_WEATHER_FILE
    assert weather_for(str(EPW)).source == "725650TYCST.epw"


def test_loop_config_reads_the_buildings_weather_file():
    import dataclasses

    from buildmpc_ros.core.building import default_building
    from buildmpc_ros.core.config import LoopConfig

    config = LoopConfig(building=dataclasses.replace(default_building(), weather_file=str(EPW)))
    assert config.weather().source == "725650TYCST.epw"
    # A node's own weather_file parameter takes precedence.
    assert config.weather(str(weather_file())).source == DEFAULT_WEATHER_FILE
    assert LoopConfig().weather().source == DEFAULT_WEATHER_FILE
