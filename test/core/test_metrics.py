"""Tests of the run KPIs and the degree-(solar-)day regressions."""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from zoneinfo import ZoneInfo

import numpy as np
import pytest
from sklearn.linear_model import LinearRegression

from buildmpc_ros.core.metrics import (
    RunKpis,
    comfort_violation_kh,
    daily_aggregate,
    degree_days,
    fit_degree_solar_days,
    max_violation_k,
    sample_weights_s,
    savings,
    share_in_bounds,
)
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING
from buildmpc_ros.core.units import DAY_S, HOUR_S


def triangle_run():
    """Two rooms over 2 h at 1 min: room 0 rises 24 -> 26 -> 24 °C (upper bound 25),
    room 1 falls 21 -> 19 -> 21 °C (lower bound 20). Each violation is a triangle of base
    1 h and height 1 K, area 0.5 K·h, with its kinks on sample instants."""
    time = 1_700_000_000.0 + 60.0 * np.arange(120)
    minutes = np.arange(120)
    ramp = 2.0 * np.minimum(minutes, 120 - minutes) / 60.0  # 0 -> 2 -> 0 K
    temperature = np.column_stack([24.0 + ramp, 21.0 - ramp])
    lower = np.full(120, 20.0)
    upper = np.full(120, 25.0)
    return time, temperature, lower, upper


def test_triangle_violation_area():
    time, temperature, lower, upper = triangle_run()
    np.testing.assert_allclose(comfort_violation_kh(time, temperature, lower, upper), 0.5)
    np.testing.assert_allclose(max_violation_k(time, temperature, lower, upper), 1.0)
    # In bounds: minutes 0..30 and 90..119 of 120, counted by hand.
    np.testing.assert_allclose(share_in_bounds(time, temperature, lower, upper), 61 / 120)


def test_bounds_per_room_and_broadcast_agree():
    time, temperature, lower, upper = triangle_run()
    per_room = comfort_violation_kh(
        time, temperature, np.column_stack([lower, lower]), np.column_stack([upper, upper])
    )
    np.testing.assert_allclose(per_room, comfort_violation_kh(time, temperature, lower, upper))


def test_constant_violation_over_a_day():
    time = DAY_S * 100 + 1800.0 * np.arange(48)
    temperature = np.full((48, 1), 26.5)
    result = comfort_violation_kh(time, temperature, np.full(48, 21.0), np.full(48, 25.0))
    np.testing.assert_allclose(result, [1.5 * 24.0])


def test_gaps_are_not_counted_and_nan_samples_are_skipped():
    time = np.array([0.0, 1800.0, 3600.0, 36000.0, 37800.0])
    weights = sample_weights_s(time, step_s=1800.0)
    np.testing.assert_array_equal(weights, [1800.0, 1800.0, 1800.0, 1800.0, 1800.0])
    # Without step_s the median spacing is the nominal step: the 3200 s gap counts 600 s.
    inferred = sample_weights_s(np.array([0.0, 600.0, 1200.0, 1800.0, 5000.0]))
    np.testing.assert_array_equal(inferred, [600.0] * 5)
    # Each sample stands for the time up to the next one; the last one for a full step.
    explicit = sample_weights_s(np.array([0.0, 600.0, 1200.0, 1800.0, 5000.0]), step_s=1800.0)
    np.testing.assert_array_equal(explicit, [600.0, 600.0, 600.0, 1800.0, 1800.0])
    temperature = np.array([[26.0], [26.0], [math.nan], [24.0], [26.0]])
    lower, upper = np.full(5, 20.0), np.full(5, 25.0)
    np.testing.assert_allclose(
        comfort_violation_kh(time, temperature, lower, upper, step_s=1800.0), [1.5]
    )
    np.testing.assert_allclose(
        share_in_bounds(time, temperature, lower, upper, step_s=1800.0), [0.25]
    )


def test_input_validation():
    time, temperature, lower, upper = triangle_run()
    with pytest.raises(ValueError, match="lower_c"):
        comfort_violation_kh(time, temperature, lower[:-1], upper)
    with pytest.raises(ValueError, match="increasing"):
        comfort_violation_kh(time[::-1], temperature, lower, upper)
    with pytest.raises(ValueError, match="exceed"):
        comfort_violation_kh(time, temperature, upper, lower)
    with pytest.raises(ValueError, match="single"):
        sample_weights_s(np.array([0.0]))


def synthetic_run(rng, samples: int):
    time = 1_704_067_200.0 + 1800.0 * np.arange(samples)
    temperature = 22.0 + rng.normal(0.0, 1.5, (samples, 2))
    lower = np.full(samples, 21.0)
    upper = np.full(samples, 24.0)
    energy = rng.normal(0.0, 2e6, (samples, 2))
    return time, temperature, lower, upper, energy


def test_run_kpis_energy_split_and_units():
    rng = np.random.default_rng(8)
    time, temperature, lower, upper, energy = synthetic_run(rng, 96)
    kpis = RunKpis.from_run(["a", "b"], time, temperature, lower, upper, energy, step_s=1800.0)
    np.testing.assert_allclose(
        kpis.heating_energy_kwh, np.where(energy > 0, energy, 0).sum(0) / 3.6e6
    )
    np.testing.assert_allclose(
        kpis.cooling_energy_kwh, np.where(energy < 0, -energy, 0).sum(0) / 3.6e6
    )
    assert kpis.duration_s == pytest.approx(96 * 1800.0)
    assert kpis.total_heating_energy_kwh == pytest.approx(kpis.heating_energy_kwh.sum())


def test_kpis_of_monthly_parts_sum_to_the_whole_run():
    rng = np.random.default_rng(9)
    time, temperature, lower, upper, energy = synthetic_run(rng, 3 * 1440)
    whole = RunKpis.from_run(["a", "b"], time, temperature, lower, upper, energy, step_s=1800.0)
    parts = [
        RunKpis.from_run(
            ["a", "b"], time[s], temperature[s], lower[s], upper[s], energy[s], step_s=1800.0
        )
        for s in (slice(0, 1488), slice(1488, 2832), slice(2832, None))
    ]
    total = RunKpis.sum(parts)
    for name in (
        "heating_energy_kwh",
        "cooling_energy_kwh",
        "comfort_violation_kh",
        "max_violation_k",
        "share_in_bounds",
    ):
        np.testing.assert_allclose(getattr(total, name), getattr(whole, name), rtol=1e-12)
    assert total.duration_s == pytest.approx(whole.duration_s)
    with pytest.raises(ValueError, match="room names"):
        RunKpis.sum([parts[0], RunKpis(["x", "y"], *[np.zeros(2)] * 5, duration_s=0.0)])


def test_table_and_dict():
    rng = np.random.default_rng(10)
    kpis = RunKpis.from_run(["bedroom_1", "bedroom_2"], *synthetic_run(rng, 48), step_s=1800.0)
    text = kpis.table()
    assert "bedroom_1" in text and "bedroom_2" in text and "total" in text
    assert f"{kpis.total_heating_energy_kwh:.2f}" in text
    d = json.loads(json.dumps(kpis.to_dict()))
    assert d["room_names"] == ["bedroom_1", "bedroom_2"]
    assert d["total"]["comfort_violation_kh"] == pytest.approx(kpis.comfort_violation_kh.sum())


def test_degree_days_by_hand():
    ambient = np.array([-2.0, 10.0, 18.0, 25.0])
    np.testing.assert_array_equal(degree_days(ambient, 18.0, MODE_HEATING), [20.0, 8.0, 0.0, 0.0])
    np.testing.assert_array_equal(degree_days(ambient, 20.0, MODE_COOLING), [0.0, 0.0, 0.0, 5.0])
    with pytest.raises(ValueError):
        degree_days(ambient, 18.0, 0)


def test_hdsd_regression_recovers_noiseless_coefficients():
    rng = np.random.default_rng(12)
    ambient = rng.uniform(-5.0, 15.0, 60)
    irradiation = rng.uniform(0.5, 4.0, 60)
    hdd = np.maximum(18.0 - ambient, 0.0)
    energy = 1.7 * hdd - 0.9 * irradiation + 2.5
    fit = fit_degree_solar_days(energy, ambient, irradiation, MODE_HEATING, 18.0)
    assert fit.theta_dd == pytest.approx(1.7)
    assert fit.theta_sol == pytest.approx(-0.9)
    assert fit.c == pytest.approx(2.5)
    assert fit.r2 == pytest.approx(1.0)
    assert fit.n == 60
    hdsd = fit.degree_solar_days(ambient, irradiation)
    np.testing.assert_allclose(hdsd, hdd - 0.9 / 1.7 * irradiation)
    np.testing.assert_allclose(fit.predict(hdsd), energy)
    np.testing.assert_allclose(fit.predict_energy(ambient, irradiation), energy)


def test_cdsd_regression_matches_scikit_learn_with_noise():
    rng = np.random.default_rng(13)
    ambient = rng.uniform(18.0, 32.0, 80)
    irradiation = rng.uniform(2.0, 8.0, 80)
    cdd = np.maximum(ambient - 20.0, 0.0)
    energy = 0.8 * cdd + 0.4 * irradiation + 0.3 + rng.normal(0.0, 0.3, 80)
    fit = fit_degree_solar_days(energy, ambient, irradiation, MODE_COOLING, 20.0)
    reference = LinearRegression().fit(np.column_stack([cdd, irradiation]), energy)
    assert fit.theta_dd == pytest.approx(reference.coef_[0], rel=1e-9)
    assert fit.theta_sol == pytest.approx(reference.coef_[1], rel=1e-9)
    assert fit.c == pytest.approx(reference.intercept_, rel=1e-9)
    x = np.column_stack([cdd, irradiation])
    assert fit.r2 == pytest.approx(reference.score(x, energy), rel=1e-9)


def test_regression_errors():
    ambient = np.array([20.0, 21.0, 22.0, 23.0])
    with pytest.raises(ValueError, match="rank"):
        # Base below every day: all HDD are zero.
        fit_degree_solar_days(np.ones(4), ambient, np.arange(4.0), MODE_HEATING, 10.0)
    with pytest.raises(ValueError, match="at least 3"):
        fit_degree_solar_days(np.ones(2), ambient[:2], np.ones(2), MODE_HEATING, 18.0)
    with pytest.raises(ValueError, match="same length"):
        fit_degree_solar_days(np.ones(4), ambient[:3], np.ones(4), MODE_HEATING, 18.0)


def test_savings():
    assert savings(70.0, 100.0) == pytest.approx(0.3)
    assert savings(np.array([30.0, 40.0]), np.array([50.0, 50.0])) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="positive"):
        savings(1.0, 0.0)


def test_daily_aggregate_uses_local_midnight():
    rome = ZoneInfo("Europe/Rome")
    # Hourly samples from 2024-01-15 00:00 local to 2024-01-16 23:00 local (CET, UTC+1).
    start = datetime(2024, 1, 15, tzinfo=rome).timestamp()
    time = start + HOUR_S * np.arange(48)
    values = np.concatenate([np.full(24, 2.0), np.full(24, 5.0)])
    day_start, means = daily_aggregate(time, values, "mean", "Europe/Rome")
    np.testing.assert_array_equal(means, [2.0, 5.0])
    assert day_start[0] == start == datetime(2024, 1, 14, 23, tzinfo=UTC).timestamp()
    assert day_start[1] == start + DAY_S
    _, sums = daily_aggregate(time, np.column_stack([values, 2 * values]), "sum", "Europe/Rome")
    np.testing.assert_array_equal(sums, [[48.0, 96.0], [120.0, 240.0]])
