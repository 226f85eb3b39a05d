"""Tests of the shared model features: gaps and lags, solar inputs, actuator inputs, windows."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pvlib import solarposition

from buildmpc_ros.core.models.features import (
    ActuatorEncoder,
    Site,
    data_timelines,
    history_timeline,
    lag_matrix,
    neighbour_matrix,
    one_hot_solar,
    run_lengths,
    vertical_irradiance_at,
    window_starts,
)
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_OFF, Dataset, Forecast

STEP_S = 1800.0


def small_dataset(rows: int = 40, seed: int = 0, gap_after: int | None = None) -> Dataset:
    rng = np.random.default_rng(seed)
    t = 1.7e9 + STEP_S * np.arange(rows)
    if gap_after is not None:
        t[gap_after + 1 :] += 3 * STEP_S
    mode = np.where(np.arange(rows) % 10 < 7, MODE_HEATING, MODE_COOLING)
    mode[5] = MODE_OFF
    return Dataset(
        room_names=["a", "b", "c"],
        step_s=STEP_S,
        time_s=t,
        temperature_c=20 + rng.normal(0, 1, (rows, 3)),
        ambient_c=rng.normal(5, 3, rows),
        ghi_w_m2=rng.uniform(0, 800, rows),
        energy_j=rng.normal(0, 1e6, (rows, 3)),
        duty=rng.uniform(0, 1, (rows, 3)),
        supply_c=rng.normal(30, 3, rows),
        mode=mode,
        neighbours={"a": ["b", "c"], "b": ["a"]},
    )


def test_run_lengths_and_window_starts_respect_gaps():
    t = STEP_S * np.array([0, 1, 2, 5, 6, 7, 8, 20], dtype=float)
    backward, forward = run_lengths(t, STEP_S)
    np.testing.assert_array_equal(backward, [0, 1, 2, 0, 1, 2, 3, 0])
    np.testing.assert_array_equal(forward, [2, 1, 0, 3, 2, 1, 0, 0])
    data = small_dataset(rows=8)
    data.time_s = t
    np.testing.assert_array_equal(window_starts(data, 1, 1), [1, 4, 5])
    np.testing.assert_array_equal(window_starts(data, 2, 2), [])
    np.testing.assert_array_equal(window_starts(data, 0, 3), [3])


def test_lag_matrix_puts_nan_where_a_lag_crosses_a_gap():
    t = STEP_S * np.array([0, 1, 2, 4, 5, 6], dtype=float)
    values = np.arange(6.0) * 10
    lags = lag_matrix(values, 2, t, STEP_S)
    expected = np.array(
        [
            [0, np.nan, np.nan],
            [10, 0, np.nan],
            [20, 10, 0],
            [30, np.nan, np.nan],
            [40, 30, np.nan],
            [50, 40, 30],
        ]
    )
    np.testing.assert_array_equal(lags, expected)


@settings(max_examples=60, deadline=None)
@given(
    values=st.lists(st.floats(0, 1500, allow_nan=False), min_size=1, max_size=40),
    tau=st.integers(1, 24),
    offset_s=st.floats(0, 4e9, allow_nan=False),
    longitude=st.one_of(st.none(), st.floats(-180, 180)),
)
def test_one_hot_rows_sum_back_exactly(values, tau, offset_s, longitude):
    i_vert = np.asarray(values)
    time_s = offset_s + 977.0 * np.arange(i_vert.size)
    one_hot = one_hot_solar(i_vert, time_s, tau, longitude)
    assert one_hot.shape == (i_vert.size, tau)
    np.testing.assert_array_equal(one_hot.sum(axis=1), i_vert)
    assert np.all(np.count_nonzero(one_hot, axis=1) <= 1)


def test_one_hot_periods_follow_utc_or_local_solar_time():
    hours = np.array([0.5, 5.9, 6.1, 11.99, 12.0, 23.9])
    time_s = 1.7e9 - np.mod(1.7e9, 86400.0) + hours * 3600.0  # midnight UTC + hours
    utc = one_hot_solar(np.ones(6), time_s, 4)
    np.testing.assert_array_equal(np.argmax(utc, axis=1), [0, 0, 1, 1, 2, 3])
    # 15 degrees east: local mean solar time is one hour ahead of UTC.
    east = one_hot_solar(np.ones(6), time_s, 4, longitude_deg=15.0)
    np.testing.assert_array_equal(np.argmax(east, axis=1), [0, 1, 1, 2, 2, 0])
    with pytest.raises(ValueError, match="tau"):
        one_hot_solar(np.ones(2), time_s[:2], 0)


def test_vertical_irradiance_is_cot_elevation_times_ghi():
    site = Site(47.4, 8.6, 430.0)
    time_s = 1.7e9 + 3600.0 * np.arange(48)
    ghi = np.full(48, 500.0)
    result = vertical_irradiance_at(time_s, ghi, site)
    index = np.array(time_s, dtype="datetime64[s]")
    position = solarposition.get_solarposition(
        index, site.latitude_deg, site.longitude_deg, altitude=site.altitude_m
    )
    beta = np.radians(position["apparent_elevation"].to_numpy())
    high = beta > np.radians(10)
    reference = np.cos(beta) / np.sin(beta) * 500.0
    np.testing.assert_allclose(result[high], np.minimum(reference[high], 1000.0), rtol=1e-9)
    assert np.all(result[beta < np.radians(4)] == 0)


def test_energy_encoder_fits_open_power_through_the_origin():
    data = small_dataset(rows=200, seed=1)
    data.energy_j[:] = np.where(
        (data.mode == MODE_COOLING)[:, None], -600.0, 1100.0
    ) * data.duty * STEP_S + np.random.default_rng(2).normal(0, 2e4, (200, 3))
    encoder = ActuatorEncoder("energy", 3, STEP_S)
    report = encoder.fit(data)
    for mode, name in ((MODE_HEATING, "heating"), (MODE_COOLING, "cooling")):
        rows = data.mode == mode
        for i in range(3):
            reference = np.linalg.lstsq(data.duty[rows, i : i + 1], data.energy_j[rows, i])[0]
            assert report[name][i] == pytest.approx(reference[0] / STEP_S, rel=1e-12)
    assert np.all(encoder.p_open_w[MODE_COOLING] < 0)
    gain = encoder.gain(np.array([MODE_HEATING, MODE_COOLING, MODE_OFF]), 30.0, np.zeros((3, 3)))
    np.testing.assert_allclose(gain[0], encoder.p_open_w[MODE_HEATING] * STEP_S / 3.6e6)
    np.testing.assert_allclose(gain[1], encoder.p_open_w[MODE_COOLING] * STEP_S / 3.6e6)
    np.testing.assert_array_equal(gain[2], 0.0)
    encoded = encoder.encode(data.energy_j, data.duty, data.supply_c, data.mode, data.temperature_c)
    np.testing.assert_allclose(encoded, data.energy_j / 3.6e6)


def test_valve_encoders_sign_and_supply_difference():
    data = small_dataset(rows=12, seed=3)
    mode = data.mode
    valve = ActuatorEncoder("valve", 3, STEP_S)
    encoded = valve.encode(data.energy_j, data.duty, data.supply_c, mode, data.temperature_c)
    sign = np.select([mode == MODE_HEATING, mode == MODE_COOLING], [1.0, -1.0], 0.0)
    np.testing.assert_array_equal(encoded, sign[:, None] * data.duty)
    supply = ActuatorEncoder("valve_supply", 3, STEP_S)
    encoded = supply.encode(data.energy_j, data.duty, data.supply_c, mode, data.temperature_c)
    expected = data.duty * (data.supply_c[:, None] - data.temperature_c)
    expected[mode == MODE_OFF] = 0.0
    np.testing.assert_allclose(encoded, expected)
    gain = supply.gain(MODE_COOLING, 16.0, np.array([[22.0, 24.0, 20.0]]))
    np.testing.assert_array_equal(gain, [[-6.0, -8.0, -4.0]])
    with pytest.raises(ValueError, match="mode"):
        valve.encode(data.energy_j, data.duty, data.supply_c, np.full(12, 7), data.temperature_c)


def test_neighbour_matrix_averages_measured_neighbours():
    weights, has = neighbour_matrix(["a", "b", "c"], {"a": ["b", "c"], "b": ["a"]})
    temps = np.array([20.0, 22.0, 26.0])
    np.testing.assert_allclose(weights @ temps, [24.0, 20.0, 0.0])
    np.testing.assert_array_equal(has, [True, True, False])


def test_data_windows_follow_the_step_alignment():
    data = small_dataset()
    encoder = ActuatorEncoder("energy", 3, STEP_S)
    site = Site()
    starts = np.array([3, 10, 20])
    past, n = 2, 3
    tl = data_timelines(data, starts, past, n, encoder, site, data.neighbours)
    for b, t0 in enumerate(starts):
        np.testing.assert_array_equal(tl.temperature_c[b], data.temperature_c[t0 - 2 : t0 + 1])
        # Step s starts at row t0 + s; its disturbance is the mean stored at row t0 + s + 1.
        np.testing.assert_array_equal(tl.ambient_c[b], data.ambient_c[t0 - 1 : t0 + 4])
        np.testing.assert_array_equal(tl.ghi_w_m2[b], data.ghi_w_m2[t0 - 1 : t0 + 4])
        np.testing.assert_allclose(tl.past_input[b], data.energy_j[t0 - 2 : t0] / 3.6e6)
        np.testing.assert_allclose(tl.future_input[b], data.energy_j[t0 : t0 + 3] / 3.6e6)
        np.testing.assert_array_equal(
            tl.future_temperature_c[b], data.temperature_c[t0 + 1 : t0 + 4]
        )
        np.testing.assert_allclose(tl.mid_s[b], data.time_s[t0] + STEP_S * (np.arange(-2, 3) + 0.5))
    nb = tl.neighbour_temperature_c[0, -1]
    t = data.temperature_c[3]
    np.testing.assert_allclose(nb, [(t[1] + t[2]) / 2, t[0], 0.0])


def test_history_window_equals_the_data_window():
    data = small_dataset()
    encoder = ActuatorEncoder("valve_supply", 3, STEP_S)
    site = Site()
    t0, past, n = 15, 3, 4
    forecast = Forecast(
        time_s=data.time_s[t0 : t0 + n],
        step_s=STEP_S,
        ambient_c=data.ambient_c[t0 + 1 : t0 + n + 1],
        ghi_w_m2=data.ghi_w_m2[t0 + 1 : t0 + n + 1],
        supply_c=float(data.supply_c[t0]),
        mode=int(data.mode[t0]),
    )
    history = data.select(np.arange(t0 - 5, t0 + 1))
    history.duty[-1] = np.nan  # the decision row is ignored
    from_history = history_timeline(history, forecast, past, encoder, site, data.neighbours)
    from_data = data_timelines(data, np.array([t0]), past, n, encoder, site, data.neighbours)
    for name in ("temperature_c", "ambient_c", "ghi_w_m2", "mid_s", "past_input", "future_gain"):
        np.testing.assert_allclose(
            getattr(from_history, name), getattr(from_data, name), rtol=1e-12, err_msg=name
        )
    np.testing.assert_allclose(from_history.i_vert_w_m2, from_data.i_vert_w_m2, atol=1e-9)


def test_partial_windows_and_bad_histories():
    data = small_dataset(rows=30, gap_after=20)
    encoder = ActuatorEncoder("valve", 3, STEP_S)
    site = Site()
    tl = data_timelines(data, np.array([19]), 1, 4, encoder, site, {}, partial=True)
    assert np.all(np.isfinite(tl.future_temperature_c[0, 0]))
    assert np.all(np.isnan(tl.future_temperature_c[0, 1:]))
    assert np.all(np.isnan(tl.ambient_c[0, 2:]))
    with pytest.raises(ValueError, match="consecutive rows after"):
        data_timelines(data, np.array([19]), 1, 4, encoder, site, {})
    forecast = Forecast(
        time_s=data.time_s[22:24],
        step_s=STEP_S,
        ambient_c=np.zeros(2),
        ghi_w_m2=np.zeros(2),
        supply_c=30.0,
        mode=MODE_HEATING,
    )
    with pytest.raises(ValueError, match="follow each other"):
        history_timeline(data.select(np.arange(19, 23)), forecast, 3, encoder, site, {})
    with pytest.raises(ValueError, match="at least 4 rows"):
        history_timeline(data.select(np.arange(21, 23)), forecast, 3, encoder, site, {})
    late = Forecast(
        time_s=data.time_s[24:26],
        step_s=STEP_S,
        ambient_c=np.zeros(2),
        ghi_w_m2=np.zeros(2),
        supply_c=30.0,
        mode=MODE_HEATING,
    )
    with pytest.raises(ValueError, match="not at the last history row"):
        history_timeline(data.select(np.arange(21, 23)), late, 1, encoder, site, {})
    history = data.select(np.arange(21, 23))
    history.ambient_c[-1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        history_timeline(history, forecast, 1, encoder, site, {})
