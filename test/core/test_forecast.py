"""Tests of the weather forecaster and its error models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from buildmpc_ros.core.forecast import ForecastErrorConfig, WeatherForecaster
from buildmpc_ros.core.types import MODE_HEATING
from buildmpc_ros.core.units import DAY_S, HOUR_S

OMEGA = 2.0 * math.pi / DAY_S
TREND_K_PER_DAY = 0.5
T0 = 1_704_067_200.0  # 2024-01-01 00:00 UTC


class AnalyticWeather:
    """Weather with closed-form step means.

    Ambient: ``10 + 0.5 K/d * t + 3 cos(omega t)`` (a daily cycle on a linear trend).
    GHI: 600 W/m² from 06:00 to 18:00 UTC, zero at night.
    """

    # Integrals from T0 (a UTC midnight), which keeps the numbers small and exact enough.
    @staticmethod
    def _ambient_integral(t: np.ndarray) -> np.ndarray:
        tau = t - T0
        return (
            10.0 * tau + TREND_K_PER_DAY * tau**2 / (2 * DAY_S) + 3.0 * np.sin(OMEGA * tau) / OMEGA
        )

    @staticmethod
    def _ghi_integral(t: np.ndarray) -> np.ndarray:
        tau = t - T0
        whole_days = np.floor(tau / DAY_S)
        second = tau - whole_days * DAY_S
        return 600.0 * (whole_days * DAY_S / 2 + np.clip(second - 6 * HOUR_S, 0.0, 12 * HOUR_S))

    def mean_over(self, start_s: float, step_s: float, n: int):
        edges = start_s + step_s * np.arange(n + 1)
        ambient = np.diff(self._ambient_integral(edges)) / step_s
        ghi = np.diff(self._ghi_integral(edges)) / step_s
        return ambient, ghi

    def at(self, time_s):
        t = np.asarray(time_s, dtype=float)
        second = np.mod(t, DAY_S)
        ghi = np.where((second >= 6 * HOUR_S) & (second < 18 * HOUR_S), 600.0, 0.0)
        return 10.0 + TREND_K_PER_DAY * (t - T0) / DAY_S + 3.0 * np.cos(OMEGA * t), ghi


def test_stand_in_means_are_exact():
    weather = AnalyticWeather()
    start, step = T0 + 5 * HOUR_S, 1800.0
    ambient, ghi = weather.mean_over(start, step, 4)
    fine = start + (np.arange(4 * 3600) + 0.5) * (step / 3600)
    amb_fine, ghi_fine = weather.at(fine)
    np.testing.assert_allclose(ambient, amb_fine.reshape(4, -1).mean(axis=1), atol=1e-6)
    np.testing.assert_allclose(ghi, ghi_fine.reshape(4, -1).mean(axis=1), atol=1e-6)


def test_perfect_forecast_is_the_step_means():
    weather = AnalyticWeather()
    forecaster = WeatherForecaster(weather, 14, 1800.0)
    ambient, ghi = forecaster.forecast(T0 + 3 * HOUR_S)
    exp_ambient, exp_ghi = weather.mean_over(T0 + 3 * HOUR_S, 1800.0, 14)
    np.testing.assert_array_equal(ambient, exp_ambient)
    np.testing.assert_array_equal(ghi, exp_ghi)
    assert ambient.shape == ghi.shape == (14,)


def test_gaussian_errors_are_deterministic_per_seed_and_time():
    config = ForecastErrorConfig(model="gaussian", ambient_sigma_k=0.5, ghi_sigma_fraction=0.2)
    a = WeatherForecaster(AnalyticWeather(), 14, 1800.0, config)
    b = WeatherForecaster(AnalyticWeather(), 14, 1800.0, config)
    t = T0 + 7 * HOUR_S
    np.testing.assert_array_equal(a.forecast(t)[0], b.forecast(t)[0])
    np.testing.assert_array_equal(a.forecast(t)[1], a.forecast(t)[1])
    error_now = a.forecast(t)[0] - a.truth(t)[0]
    error_later = a.forecast(t + 1800.0)[0] - a.truth(t + 1800.0)[0]
    assert not np.allclose(error_now, error_later)
    other_seed = ForecastErrorConfig(model="gaussian", ambient_sigma_k=0.5, seed=1)
    c = WeatherForecaster(AnalyticWeather(), 14, 1800.0, other_seed)
    assert not np.array_equal(a.forecast(t)[0], c.forecast(t)[0])


def test_gaussian_ambient_error_grows_with_the_square_root_of_lead_time():
    sigma = 0.8
    config = ForecastErrorConfig(model="gaussian", ambient_sigma_k=sigma, seed=11)
    forecaster = WeatherForecaster(AnalyticWeather(), 12, 3600.0, config)
    issues = T0 + 1800.0 * np.arange(3000)
    errors = np.array(
        [forecaster.forecast(t)[0] - forecaster.truth(t)[0] for t in issues]
    )  # (3000, 12)
    lead_h = np.arange(12) + 0.5
    expected = sigma * np.sqrt(lead_h)
    np.testing.assert_allclose(errors.std(axis=0), expected, rtol=0.08)
    assert np.all(np.abs(errors.mean(axis=0)) < 4 * expected / np.sqrt(len(issues)))
    # A random walk: corr(e_j, e_k) = sqrt(L_j / L_k) for j < k.
    corr = np.corrcoef(errors[:, 3], errors[:, 8])[0, 1]
    assert corr == pytest.approx(math.sqrt(lead_h[3] / lead_h[8]), abs=0.05)


def test_ghi_is_clipped_and_zero_at_night():
    config = ForecastErrorConfig(model="gaussian", ghi_sigma_fraction=3.0, seed=4)
    forecaster = WeatherForecaster(AnalyticWeather(), 48, 1800.0, config)
    saw_clipping = False
    for k in range(20):
        t = T0 + k * 5400.0
        ghi = forecaster.forecast(t)[1]
        true_ghi = forecaster.truth(t)[1]
        assert np.all(ghi >= 0.0)
        np.testing.assert_array_equal(ghi[true_ghi == 0.0], 0.0)
        saw_clipping |= bool(np.any((ghi == 0.0) & (true_ghi > 0.0)))
    assert saw_clipping  # the large error did push some values below zero


def test_persistence_repeats_yesterday():
    weather = AnalyticWeather()
    config = ForecastErrorConfig(model="persistence")
    forecaster = WeatherForecaster(weather, 14, 1800.0, config)
    t = T0 + 10 * DAY_S + 9 * HOUR_S
    ambient, ghi = forecaster.forecast(t)
    true_ambient, true_ghi = weather.mean_over(t, 1800.0, 14)
    # The daily cycle repeats exactly, so persistence misses only one day of the trend.
    np.testing.assert_allclose(ambient, true_ambient - TREND_K_PER_DAY, atol=1e-9)
    np.testing.assert_allclose(ghi, true_ghi, atol=1e-9)


def test_persistence_beyond_one_day_goes_back_further():
    weather = AnalyticWeather()
    forecaster = WeatherForecaster(weather, 30, 3600.0, ForecastErrorConfig(model="persistence"))
    t = T0 + 10 * DAY_S
    ambient, _ = forecaster.forecast(t)
    true_ambient, _ = weather.mean_over(t, 3600.0, 30)
    days_back = np.where(np.arange(30) < 24, 1, 2)
    np.testing.assert_allclose(ambient, true_ambient - TREND_K_PER_DAY * days_back, atol=1e-9)


def test_make_forecast_builds_the_shared_type():
    forecaster = WeatherForecaster(AnalyticWeather(), 6, 1800.0)
    forecast = forecaster.make_forecast(T0, supply_c=35.0, mode=MODE_HEATING)
    np.testing.assert_array_equal(forecast.time_s, T0 + 1800.0 * np.arange(6))
    assert forecast.horizon == 6 and forecast.supply_c == 35.0 and forecast.mode == MODE_HEATING


def test_with_the_project_weather_series():
    weather_module = pytest.importorskip("buildmpc_ros.core.weather")
    hours = np.arange(8760)
    series = weather_module.WeatherSeries(
        time_s=weather_module.CANONICAL_START_S + HOUR_S * hours,
        ambient_c=10.0 + 5.0 * np.sin(2 * math.pi * hours / 24),
        ghi_w_m2=np.maximum(0.0, 700.0 * np.sin(2 * math.pi * (hours - 6) / 24)),
        latitude_deg=45.0,
        longitude_deg=8.0,
        altitude_m=250.0,
        source="synthetic",
    )
    forecaster = WeatherForecaster(series, 14, 1800.0)
    ambient, ghi = forecaster.forecast(T0 + 12 * HOUR_S)
    exp_ambient, exp_ghi = series.mean_over(T0 + 12 * HOUR_S, 1800.0, 14)
    np.testing.assert_allclose(ambient, exp_ambient)
    np.testing.assert_allclose(ghi, exp_ghi)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"model": "oracle"},
        {"ambient_sigma_k": -1.0},
        {"ghi_sigma_fraction": math.nan},
        {"seed": -1},
    ],
)
def test_error_config_validation(kwargs):
    with pytest.raises(ValueError):
        ForecastErrorConfig(**kwargs)


def test_forecaster_validation():
    with pytest.raises(ValueError, match="horizon_steps"):
        WeatherForecaster(AnalyticWeather(), 0, 1800.0)
    with pytest.raises(ValueError, match="step_s"):
        WeatherForecaster(AnalyticWeather(), 4, -1.0)
    with pytest.raises(ValueError, match="time_s"):
        WeatherForecaster(AnalyticWeather(), 4, 1800.0).forecast(math.nan)
