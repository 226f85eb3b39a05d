"""Tests of the aggregation of raw room readings into checked room states."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from buildmpc_ros.core import sensing
from buildmpc_ros.core.sensing import (
    QUALITY_FROZEN,
    QUALITY_INVALID,
    QUALITY_MISSING,
    QUALITY_OK,
    QUALITY_OUT_OF_RANGE,
    QUALITY_STALE,
    REASON_FUTURE,
    REASON_LATE,
    REASON_NOT_FINITE,
    REASON_OUT_OF_RANGE,
    REASON_UNKNOWN_ROOM,
    RoomStateAggregator,
)

STEP = 1800.0
T0 = 1_700_000_000.0
ROOMS = ["a", "b"]


def feed(agg: RoomStateAggregator, room: str, start: float, values) -> None:
    """One reading per minute, stamped at the end of each minute from ``start``."""
    for k, value in enumerate(values):
        assert agg.add_reading(room, start + 60.0 * (k + 1), value) is None


def test_quality_constants_match_the_message_definition():
    text = (Path(__file__).parents[2] / "msg" / "RoomStates.msg").read_text()
    constants = dict(re.findall(r"uint8 (QUALITY_\w+) = (\d+)", text))
    assert constants, "no QUALITY_ constants found"
    for name, value in constants.items():
        assert getattr(sensing, name) == int(value)


def test_step_mean_count_and_last_value():
    agg = RoomStateAggregator(ROOMS, STEP)
    rng = np.random.default_rng(2)
    values_a = rng.normal(21.0, 0.3, 30)
    values_b = rng.normal(23.0, 0.3, 30)
    feed(agg, "a", T0, values_a)
    feed(agg, "b", T0, values_b)
    sample = agg.close_step(T0 + STEP)
    np.testing.assert_allclose(sample.temperature_c, [values_a.mean(), values_b.mean()])
    np.testing.assert_allclose(sample.last_temperature_c, [values_a[-1], values_b[-1]])
    np.testing.assert_array_equal(sample.quality, [QUALITY_OK, QUALITY_OK])
    np.testing.assert_array_equal(sample.sample_count, [30, 30])
    assert sample.quality.dtype == np.uint8 and sample.time_s == T0 + STEP
    assert sample.ok.all() and sample.room_names == ROOMS and sample.period_s == STEP


def test_drop_reasons():
    agg = RoomStateAggregator(ROOMS, STEP, min_c=-10.0, max_c=50.0)
    assert agg.add_reading("kitchen", T0, 21.0) == REASON_UNKNOWN_ROOM
    assert agg.add_reading("a", T0, math.nan) == REASON_NOT_FINITE
    assert agg.add_reading("a", T0, math.inf) == REASON_NOT_FINITE
    assert agg.add_reading("a", T0, 50.5) == REASON_OUT_OF_RANGE
    assert agg.add_reading("a", T0, -10.5) == REASON_OUT_OF_RANGE
    assert agg.add_reading("a", T0 + 61.0, 21.0, now_s=T0) == REASON_FUTURE
    assert agg.add_reading("a", T0 + 60.0, 21.0, now_s=T0) is None
    assert agg.add_reading("a", math.nan, 21.0) is not None
    agg.close_step(T0 + STEP)
    assert agg.add_reading("a", T0 + STEP - 60.0, 21.0) == REASON_LATE
    # Within the late tolerance the reading is kept for the next step.
    assert agg.add_reading("a", T0 + STEP - 30.0, 21.0) is None


def test_late_and_early_readings_count_in_the_next_step():
    agg = RoomStateAggregator(["a"], STEP, late_tolerance_s=60.0)
    feed(agg, "a", T0, [20.0] * 30)
    assert agg.add_reading("a", T0 + STEP + 60.0, 30.0) is None  # belongs to the next step
    first = agg.close_step(T0 + STEP)
    assert first.sample_count[0] == 30 and first.temperature_c[0] == 20.0
    assert agg.add_reading("a", T0 + STEP - 20.0, 24.0) is None  # late, within tolerance
    second = agg.close_step(T0 + 2 * STEP)
    assert second.sample_count[0] == 2
    assert second.temperature_c[0] == pytest.approx(27.0)
    assert second.last_temperature_c[0] == 30.0  # the latest stamp, not the last delivered


def test_stale_room_holds_last_good_value_and_missing_room_is_nan():
    agg = RoomStateAggregator(ROOMS, STEP, stale_after_s=600.0)
    feed(agg, "a", T0, np.linspace(20.0, 21.0, 30))
    agg.close_step(T0 + STEP)
    sample = agg.close_step(T0 + 2 * STEP)
    assert sample.quality[0] == QUALITY_STALE
    assert sample.temperature_c[0] == 21.0 and sample.last_temperature_c[0] == 21.0
    assert sample.sample_count[0] == 0
    assert sample.quality[1] == QUALITY_MISSING
    assert math.isnan(sample.temperature_c[1]) and math.isnan(sample.last_temperature_c[1])


def test_readings_that_stop_early_in_the_step_are_stale():
    agg = RoomStateAggregator(["a"], STEP, stale_after_s=600.0)
    feed(agg, "a", T0, [21.0] * 19)  # last reading 11 min before the close
    sample = agg.close_step(T0 + STEP)
    assert sample.quality[0] == QUALITY_STALE
    assert sample.temperature_c[0] == 21.0 and sample.sample_count[0] == 19
    agg2 = RoomStateAggregator(["a"], STEP, stale_after_s=600.0)
    feed(agg2, "a", T0, [21.0] * 21)  # last reading 9 min before the close
    assert agg2.close_step(T0 + STEP).quality[0] == QUALITY_OK


def test_invalid_and_out_of_range_steps_report_the_cause():
    agg = RoomStateAggregator(ROOMS, STEP)
    feed(agg, "a", T0, [21.0] * 30)
    feed(agg, "b", T0, [22.0] * 30)
    agg.close_step(T0 + STEP)
    for k in range(30):
        agg.add_reading("a", T0 + STEP + 60.0 * (k + 1), math.nan)
        agg.add_reading("b", T0 + STEP + 60.0 * (k + 1), 85.0)
    sample = agg.close_step(T0 + 2 * STEP)
    np.testing.assert_array_equal(sample.quality, [QUALITY_INVALID, QUALITY_OUT_OF_RANGE])
    np.testing.assert_array_equal(sample.temperature_c, [21.0, 22.0])
    np.testing.assert_array_equal(sample.sample_count, [0, 0])
    # A few dropped readings among fresh valid ones leave the mean of the valid ones, OK.
    feed(agg, "a", T0 + 2 * STEP, [21.0] * 29 + [23.0])
    agg.add_reading("a", T0 + 2 * STEP + 30.0, math.nan)
    sample = agg.close_step(T0 + 3 * STEP)
    assert sample.quality[0] == QUALITY_OK
    assert sample.temperature_c[0] == pytest.approx((29 * 21.0 + 23.0) / 30)


def test_all_invalid_readings_from_the_start_are_missing():
    agg = RoomStateAggregator(["a"], STEP)
    agg.add_reading("a", T0 + 60.0, math.nan)
    sample = agg.close_step(T0 + STEP)
    assert sample.quality[0] == QUALITY_MISSING and math.isnan(sample.temperature_c[0])


def test_frozen_sensor_is_flagged_and_recovers():
    agg = RoomStateAggregator(["a"], STEP, freeze_after_s=3600.0)
    qualities = []
    for step in range(3):
        feed(agg, "a", T0 + step * STEP, [21.3] * 30)
        qualities.append(int(agg.close_step(T0 + (step + 1) * STEP).quality[0]))
    # Unchanged for 29 min, 59 min (still within 60 min), then 89 min.
    assert qualities == [QUALITY_OK, QUALITY_OK, QUALITY_FROZEN]
    feed(agg, "a", T0 + 3 * STEP, [21.3] * 29 + [21.4])
    assert agg.close_step(T0 + 4 * STEP).quality[0] == QUALITY_OK


def test_freeze_check_can_be_disabled():
    agg = RoomStateAggregator(["a"], STEP, freeze_after_s=math.inf)
    for step in range(10):
        feed(agg, "a", T0 + step * STEP, [21.3] * 30)
        assert agg.close_step(T0 + (step + 1) * STEP).quality[0] == QUALITY_OK


def test_bad_configuration_and_close_order_raise():
    with pytest.raises(ValueError, match="min_c"):
        RoomStateAggregator(ROOMS, STEP, min_c=30.0, max_c=20.0)
    with pytest.raises(ValueError, match="step_s"):
        RoomStateAggregator(ROOMS, 0.0)
    with pytest.raises(ValueError, match="unique"):
        RoomStateAggregator(["a", "a"], STEP)
    agg = RoomStateAggregator(ROOMS, STEP)
    agg.close_step(T0)
    with pytest.raises(ValueError, match="before"):
        agg.close_step(T0 - 1.0)
