"""The checks every faulted run must pass: they pass on real runs and fail on broken ones."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import FaultScenario, expected_valves, run_checks
from buildmpc_ros.core.pwm import PwmConfig, PwmDriver
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.core.units import DAY_S

CONFIG = LoopConfig()
START = parse_time("2025-01-13")
STEP = CONFIG.step_s
FAULTS = (
    {"kind": "sensor_silent", "start": 3, "duration_h": 2, "room": "living"},
    {"kind": "valve_link_lost", "start": 4, "duration_h": 2},
)


@pytest.fixture(scope="module")
def hysteresis_runs():
    def run(faults):
        return simulate(CONFIG, BaselineController(CONFIG), START, 1.0, faults=faults)

    return run(FaultScenario()), run(FaultScenario.from_dict({"faults": list(FAULTS)}))


def test_checks_pass_and_can_fail(hysteresis_runs):
    reference, faulted = hysteresis_runs
    end_s = START + DAY_S
    for run in (reference, faulted):
        checks = run_checks(run, CONFIG, end_s)
        assert len(checks) == 4 and all(c.passed for c in checks), checks
    record = faulted.faults
    tampered = np.array(record.valves_applied)
    outside = np.flatnonzero(~record.link_lost)[100]
    tampered[outside] = ~tampered[outside]
    broken = dataclasses.replace(
        faulted, faults=dataclasses.replace(record, valves_applied=tampered)
    )
    names = [c.name for c in run_checks(broken, CONFIG, end_s) if not c.passed]
    assert names == ["valves follow the commanded PWM (held while the link is lost)"]
    duty = np.array(faulted.duty_commanded)
    duty[3, 1] = math.nan
    broken = dataclasses.replace(faulted, duty_commanded=duty)
    assert not run_checks(broken, CONFIG, end_s)[0].passed
    short = dataclasses.replace(faulted, decisions=faulted.decisions[:-1])
    assert not run_checks(short, CONFIG, end_s)[1].passed


def test_expected_valves_match_the_pwm_driver():
    rng = np.random.default_rng(5)
    duty = np.round(rng.uniform(0, 1, size=(6, 3)), 3)
    duty[0] = [0.0, 1.0, 0.5]
    decisions = START + STEP * np.arange(6)
    raw = START + CONFIG.raw_step_s * np.arange(6 * 30)
    driver = PwmDriver(CONFIG.room_names, PwmConfig(STEP, CONFIG.raw_step_s))
    reference = []
    for time_s in raw:
        k = int((time_s - START) // STEP)
        if abs(time_s - decisions[k]) < 1e-6:
            driver.set_duty(duty[k], time_s)
        reference.append(driver.valve_states(time_s))
    got = expected_valves(CONFIG, raw, decisions, duty, np.ones(6, dtype=bool))
    np.testing.assert_array_equal(got, np.array(reference))
    down = expected_valves(CONFIG, raw, decisions, duty, np.array([1, 0, 1, 1, 1, 1], bool))
    assert not down[30:60].any()
