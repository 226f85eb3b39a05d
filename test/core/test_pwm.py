"""Tests of pulse-width modulation of duty cycles onto on/off valves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from buildmpc_ros.core.pwm import PwmConfig, PwmDriver, on_steps, pwm_schedule

CONFIG = PwmConfig(period_s=1800.0, raw_step_s=60.0)
DUTIES = [0.0, 1.0, 0.5, 1 / 30, 0.01, 0.49, 0.99, 0.7333, *np.linspace(0.0, 1.0, 41)[1:-1]]


@pytest.mark.parametrize("duty", DUTIES)
def test_realised_duty_within_one_raw_step(duty):
    schedule = pwm_schedule(duty, CONFIG)
    assert schedule.shape == (30,) and schedule.dtype == bool
    on_time_s = schedule.sum() * CONFIG.raw_step_s
    assert abs(on_time_s - duty * CONFIG.period_s) <= CONFIG.raw_step_s
    # Open first, then closed: no switch from closed back to open.
    assert not np.any(~schedule[:-1] & schedule[1:])


def test_extremes_are_exact():
    assert not pwm_schedule(0.0, CONFIG).any()
    assert pwm_schedule(1.0, CONFIG).all()
    # Solver round-off just outside [0, 1] is clipped rather than rejected.
    assert pwm_schedule(1.0 + 1e-12, CONFIG).all()
    assert not pwm_schedule(-1e-12, CONFIG).any()


@pytest.mark.parametrize("duty", [-0.1, 1.1, math.nan, math.inf, -math.inf])
def test_invalid_duty_raises(duty):
    with pytest.raises(ValueError, match="duty"):
        pwm_schedule(duty, CONFIG)


def test_config_validation():
    with pytest.raises(ValueError, match="multiple"):
        PwmConfig(period_s=1800.0, raw_step_s=70.0)
    with pytest.raises(ValueError, match="positive"):
        PwmConfig(period_s=0.0)
    with pytest.raises(ValueError, match="non-negative"):
        PwmConfig(min_on_s=-1.0)
    with pytest.raises(ValueError, match="fit"):
        PwmConfig(period_s=180.0, raw_step_s=60.0, min_on_s=90.0, min_off_s=90.0)


def test_min_on_and_min_off_are_respected_for_all_duties():
    config = PwmConfig(period_s=1800.0, raw_step_s=60.0, min_on_s=300.0, min_off_s=240.0)
    for duty in np.linspace(0.0, 1.0, 1001):
        on = int(pwm_schedule(duty, config).sum())
        off = 30 - on
        assert on == 0 or on * 60 >= 300, duty
        assert off == 0 or off * 60 >= 240, duty


@pytest.mark.parametrize(
    ("duty_steps", "expected_on"),
    [
        (1, 0),  # 1 min < 2.5 min: closer to 0
        (2, 0),
        (3, 5),  # 3 min is closer to the 5 min minimum
        (4, 5),
        (5, 5),
        (20, 20),
        (27, 26),  # 3 min off is closer to the 4 min minimum off-time than to 0
        (28, 26),  # 2 min off: a tie keeps the minimum off-time
        (29, 30),  # 1 min off: closer to full on
    ],
)
def test_min_times_snap_to_the_closer_choice(duty_steps, expected_on):
    config = PwmConfig(period_s=1800.0, raw_step_s=60.0, min_on_s=300.0, min_off_s=240.0)
    assert on_steps(duty_steps / 30, config) == expected_on


def test_min_on_tie_opens_the_valve():
    config = PwmConfig(period_s=1800.0, raw_step_s=60.0, min_on_s=240.0)
    assert on_steps(1 / 30, config) == 0
    assert on_steps(2 / 30, config) == 4  # 2 min is as close to 0 as to 4 min: open


def test_min_times_round_up_to_whole_raw_steps():
    config = PwmConfig(period_s=1800.0, raw_step_s=60.0, min_on_s=90.0)
    assert config.min_on_steps == 2
    assert PwmConfig(min_on_s=120.0).min_on_steps == 2


def test_driver_follows_the_schedule_and_closes_without_a_command():
    rooms = ["a", "b", "c"]
    driver = PwmDriver(rooms, CONFIG)
    start = 1_700_000_000.0
    assert not driver.valve_states(start).any()  # no command yet: closed
    duty = np.array([0.5, 0.0, 1.0])
    driver.set_duty(duty, start)
    states = np.array([driver.valve_states(start + 60.0 * k) for k in range(30)])
    np.testing.assert_allclose(states.mean(axis=0), duty)
    assert driver.active(start) and driver.active(start + 1799.0)
    # Lost command: after the period the valves close.
    assert not driver.active(start + 1800.0)
    assert not driver.valve_states(start + 1800.0).any()
    assert not driver.valve_states(start - 60.0).any()


def test_driver_new_command_does_not_cut_the_running_period():
    driver = PwmDriver(["a"], CONFIG)
    driver.set_duty(np.array([1.0]), 0.0)
    driver.set_duty(np.array([0.0]), 1800.0)  # arrives early, for the next period
    assert driver.valve_states(1740.0)[0]
    assert not driver.valve_states(1800.0)[0]
    # A re-plan that covers the same instant wins over the older command.
    driver.set_duty(np.array([1.0]), 1800.0)
    assert driver.valve_states(1800.0)[0]


def test_driver_rejects_bad_commands_and_keeps_the_previous_one():
    driver = PwmDriver(["a", "b"], CONFIG)
    driver.set_duty(np.array([1.0, 1.0]), 0.0)
    with pytest.raises(ValueError, match="shape"):
        driver.set_duty(np.array([0.5]), 0.0)
    with pytest.raises(ValueError, match="duty"):
        driver.set_duty(np.array([0.5, 1.5]), 0.0)
    with pytest.raises(ValueError, match="finite"):
        driver.set_duty(np.array([0.5, 0.5]), math.nan)
    assert driver.valve_states(0.0).all()


def test_driver_tolerates_stamps_a_hair_before_the_raw_grid():
    driver = PwmDriver(["a"], CONFIG)
    driver.set_duty(np.array([2 / 30]), 0.0)
    assert driver.valve_states(60.0 - 1e-7)[0]
    assert not driver.valve_states(120.0 - 1e-7)[0]
