"""Tests of the comfort-bound schedule and the occupants' set points."""

from __future__ import annotations

import bisect
from datetime import UTC, datetime
from zoneinfo import ZoneInfo

import numpy as np
import pytest

from buildmpc_ros.core.comfort import (
    ComfortSchedule,
    OccupantSetpoint,
    default_comfort,
    local_hour,
)
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_OFF
from buildmpc_ros.core.units import HOUR_S

ROME = ZoneInfo("Europe/Rome")


def utc(*args: int) -> float:
    return datetime(*args, tzinfo=UTC).timestamp()


def reference_bounds(schedule: ComfortSchedule, t: float, mode: int) -> tuple[float, float]:
    """Look the period up with the standard library, one instant at a time."""
    local = datetime.fromtimestamp(t, ROME)
    hour = local.hour + local.minute / 60 + local.second / 3600
    periods = schedule.periods(mode)
    index = bisect.bisect_right([p[0] for p in periods], hour) - 1
    _, lower, upper = periods[index]  # index -1 wraps to the last period
    return lower, upper


def test_default_bounds_in_winter_and_summer_local_time():
    schedule = default_comfort()
    # 15 January: CET = UTC+1. 21:30 UTC is 22:30 local (night), 20:30 UTC is 21:30 (day).
    lower, upper = schedule.bounds(
        np.array([utc(2024, 1, 15, 21, 30), utc(2024, 1, 15, 20, 30)]), 1
    )
    np.testing.assert_array_equal(lower, [21.0, 20.0])
    np.testing.assert_array_equal(upper, [24.0, 25.0])
    # 15 July: CEST = UTC+2. 20:30 UTC is 22:30 local (night), 19:30 UTC is 21:30 (day).
    times = np.array([utc(2024, 7, 15, 20, 30), utc(2024, 7, 15, 19, 30)])
    lower, upper = schedule.bounds(times, MODE_COOLING)
    np.testing.assert_array_equal(upper, [25.0, 27.0])
    np.testing.assert_array_equal(lower, [21.0, 21.0])


def test_night_period_wraps_round_midnight():
    schedule = default_comfort()
    # 03:00 local lies before the first start (08:00): it belongs to the 22:00 period.
    lower, upper = schedule.bounds(np.array([utc(2024, 1, 15, 2, 0)]), MODE_HEATING)
    assert (lower[0], upper[0]) == (21.0, 24.0)


def test_bounds_match_a_stdlib_reference_over_a_year_with_dst():
    schedule = ComfortSchedule(
        heating=((0.0, 19.0, 23.0), (6.5, 21.0, 24.0), (8.0, 20.0, 25.0), (22.0, 21.0, 24.0)),
    )
    rng = np.random.default_rng(5)
    times = np.concatenate(
        [
            rng.uniform(utc(2024, 1, 1), utc(2025, 1, 1), 400),
            # Around the DST switches of 2024 (31 March and 27 October, 01:00 UTC).
            utc(2024, 3, 31) + np.arange(0, 6 * HOUR_S, 900.0),
            utc(2024, 10, 27) + np.arange(0, 6 * HOUR_S, 900.0),
        ]
    )
    for mode in (MODE_HEATING, MODE_COOLING):
        lower, upper = schedule.bounds(times, mode)
        expected = np.array([reference_bounds(schedule, t, mode) for t in times])
        np.testing.assert_array_equal(lower, expected[:, 0])
        np.testing.assert_array_equal(upper, expected[:, 1])


def test_fixed_utc_offset():
    schedule = ComfortSchedule(utc_offset_h=1.0)
    # In July, fixed UTC+1 differs from Rome's CEST: 21:30 UTC is 22:30 at UTC+1 (night).
    t = np.array([utc(2024, 7, 15, 21, 30), utc(2024, 7, 15, 20, 30)])
    np.testing.assert_array_equal(schedule.bounds(t, MODE_COOLING)[1], [25.0, 27.0])
    np.testing.assert_allclose(local_hour(t, utc_offset_h=1.0), [22.5, 21.5])


def test_scalar_time_gives_scalar_shape():
    lower, upper = default_comfort().bounds(utc(2024, 1, 15, 12), MODE_HEATING)
    assert np.shape(lower) == () and float(lower) == 20.0 and float(upper) == 25.0


def test_setpoint_follows_the_schedule_with_the_band_inside():
    schedule = default_comfort()
    t = np.array([utc(2024, 1, 15, 21, 30), utc(2024, 1, 15, 12, 0)])
    np.testing.assert_array_equal(schedule.setpoint(t, MODE_HEATING), [22.0, 21.0])
    np.testing.assert_array_equal(schedule.setpoint(t, MODE_COOLING), [24.0, 26.0])
    with pytest.raises(ValueError, match="band"):
        schedule.setpoint(t, MODE_HEATING, band_k=3.5)


def test_round_trip_through_dict_and_triples_form():
    schedule = ComfortSchedule(
        heating=((7.0, 20.5, 24.0), (21.0, 21.0, 23.5)), timezone="Europe/Zurich"
    )
    d = schedule.to_dict()
    assert d["heating"] == {
        "start_hour": [7.0, 21.0],
        "lower_c": [20.5, 21.0],
        "upper_c": [24.0, 23.5],
    }
    assert ComfortSchedule.from_dict(d) == schedule
    from_triples = ComfortSchedule.from_dict({"heating": [[7, 20.5, 24], [21, 21, 23.5]]})
    assert from_triples.heating == schedule.heating
    assert from_triples.cooling == default_comfort().cooling
    fixed = ComfortSchedule(utc_offset_h=2.0)
    assert ComfortSchedule.from_dict(fixed.to_dict()) == fixed


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"heating": [[8, 22, 21]]}, "above upper"),
        ({"heating": [[24, 20, 22]]}, r"\[0, 24\)"),
        ({"heating": [[-1, 20, 22]]}, r"\[0, 24\)"),
        ({"heating": [[22, 20, 22], [8, 20, 22]]}, "increasing"),
        ({"heating": [[8, 20, 22], [8, 20, 23]]}, "increasing"),
        ({"heating": []}, "at least one"),
        ({"heating": [[8, 20]]}, "3 entries"),
        ({"heating": {"start_hour": [8], "lower_c": [20, 21], "upper_c": [24]}}, "same length"),
        ({"heating": {"start_hour": [8], "lower_c": [20]}}, "keys"),
        ({"timezone": "Mars/Olympus"}, "time zone"),
        ({"utc_offset_h": 20}, "utc_offset_h"),
        ({"heatng": [[8, 20, 22]]}, "unknown keys"),
    ],
)
def test_validation_messages(config, message):
    with pytest.raises(ValueError, match=message):
        ComfortSchedule.from_dict(config)


def test_mode_off_has_no_bounds():
    with pytest.raises(ValueError, match="heating and cooling"):
        default_comfort().bounds(np.array([0.0]), MODE_OFF)


def test_occupant_setpoint():
    setpoint = OccupantSetpoint()
    assert (setpoint.heating_c, setpoint.cooling_c) == (22.0, 24.0)
    np.testing.assert_array_equal(setpoint.setpoint(np.zeros(3), MODE_COOLING), [24.0] * 3)
    assert setpoint.for_mode(MODE_HEATING) == 22.0
    assert OccupantSetpoint.from_dict({"heating_c": 21}).to_dict() == {
        "heating_c": 21.0,
        "cooling_c": 24.0,
    }
    with pytest.raises(ValueError):
        setpoint.for_mode(MODE_OFF)
    with pytest.raises(ValueError, match="finite"):
        OccupantSetpoint(heating_c=float("nan"))
