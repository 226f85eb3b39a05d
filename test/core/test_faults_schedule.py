"""The fault schedule: what each fault does at a sim time, as the nodes and the core loop ask."""

from __future__ import annotations

import math

import numpy as np
import pytest

from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import FaultScenario, FaultSchedule
from buildmpc_ros.core.units import HOUR_S as H

CONFIG = LoopConfig()
START = parse_time("2025-01-13")


def schedule(*faults: dict) -> FaultSchedule:
    scenario = FaultScenario.from_dict({"faults": list(faults)})
    return FaultSchedule(scenario, CONFIG.room_names, START)


def test_reported_temperature_is_the_measured_one_outside_a_fault():
    plan = schedule({"kind": "sensor_nan", "start": 1, "duration_h": 1, "room": "living"})
    assert plan.reported_temperature_c("living", START + 0.5 * H, 21.25) == 21.25
    assert math.isnan(plan.reported_temperature_c("living", START + 1.5 * H, 21.25))
    assert plan.reported_temperature_c("bedroom_1", START + 1.5 * H, 20.0) == 20.0
    assert plan.reported_temperature_c("living", START + 2.0 * H, 21.25) == 21.25  # end open


@pytest.mark.parametrize(
    ("fault", "readings", "expected"),
    [
        (
            {"kind": "sensor_freeze", "start": 1, "duration_h": 2, "room": "living"},
            [(1.0, 20.0), (1.5, 21.0), (2.5, 22.0), (3.0, 23.0)],
            [20.0, 20.0, 20.0, 23.0],
        ),
        (
            {
                "kind": "sensor_drift",
                "start": 1,
                "duration_h": 2,
                "room": "living",
                "rate_k_per_h": 0.5,
            },
            [(0.5, 20.0), (1.0, 20.0), (2.0, 20.0), (2.5, 21.0)],
            [20.0, 20.0, 20.5, 21.75],
        ),
        (
            {"kind": "sensor_silent", "start": 1, "duration_h": 2, "room": "living"},
            [(0.5, 20.0), (1.0, 20.0), (3.0, 20.0)],
            [20.0, None, 20.0],
        ),
    ],
)
def test_reported_temperature_under_each_sensor_fault(fault, readings, expected):
    plan = schedule(fault)
    got = [plan.reported_temperature_c("living", START + h * H, c) for h, c in readings]
    assert got == expected


def test_reported_stamp_jumps_back_during_a_clock_jump():
    plan = schedule({"kind": "clock_jump_back", "start": 2, "duration_h": 1, "seconds": 900})
    assert plan.reported_stamp_s(START + 1 * H) == START + 1 * H
    assert plan.reported_stamp_s(START + 2 * H) == START + 2 * H - 900.0
    assert plan.reported_stamp_s(START + 3 * H) == START + 3 * H


def test_link_meter_forecast_solver_and_blinds_by_time():
    plan = schedule(
        {"kind": "valve_link_lost", "start": 1, "duration_h": 1},
        {"kind": "meter_stopped", "start": 2, "duration_h": 1},
        {"kind": "forecast_stopped", "start": 3, "duration_h": 1},
        {"kind": "forecast_jump", "start": 3, "duration_h": 2, "offset_k": -4},
        {"kind": "solver_time_limit", "start": 4, "duration_h": 1, "time_limit_s": 0.01},
        {"kind": "blinds_opened", "start": 5, "duration_h": 1, "room": "bedroom_2"},
        {"kind": "blinds_opened", "start": 5, "duration_h": 2, "factor": 2},
    )
    at = [START + h * H for h in (1.5, 2.5, 3.5, 4.5, 5.5, 6.5)]
    assert [plan.link_lost(t) for t in at] == [True, False, False, False, False, False]
    assert [plan.meter_stopped(t) for t in at] == [False, True, False, False, False, False]
    assert [plan.forecast_stopped(t) for t in at] == [False, False, True, False, False, False]
    assert [plan.forecast_offset_k(t) for t in at] == [0, 0, -4.0, -4.0, 0, 0]
    assert [plan.solver_time_limit_s(t) for t in at] == [None, None, None, 0.01, None, None]
    bedroom_2 = CONFIG.room_names.index("bedroom_2")
    expected = np.full(len(CONFIG.room_names), 2.0)
    expected[bedroom_2] = 6.0  # overlapping blinds faults multiply
    np.testing.assert_array_equal(plan.solar_factor(at[4]), expected)
    np.testing.assert_array_equal(plan.solar_factor(at[5]), np.full(len(CONFIG.room_names), 2.0))
    np.testing.assert_array_equal(plan.solar_factor(at[0]), np.ones(len(CONFIG.room_names)))


def test_overlapping_faults_on_one_sensor_are_refused():
    with pytest.raises(ValueError, match="act on the same sensor"):
        schedule(
            {"kind": "sensor_nan", "start": 0, "duration_h": 2, "room": "living"},
            {"kind": "sensor_silent", "start": 1, "duration_h": 2, "room": "living"},
        )
