"""Tests of the hysteresis baseline controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from buildmpc_ros.core.hysteresis import Hysteresis
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_OFF


def run(controller: Hysteresis, temperatures: list[float], setpoint: float, mode: int):
    return [controller.update(np.array([t]), setpoint, mode)[0] for t in temperatures]


def test_heating_band_edges_and_hold():
    controller = Hysteresis(["r"], MODE_HEATING, band_k=1.0)
    # Set point 22: on below 21, off above 22, hold in [21, 22] (edges included).
    temperatures = [21.5, 21.0, 20.99, 21.0, 21.5, 22.0, 22.01, 22.0, 21.5, 21.0, 20.5]
    expected = [0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    assert run(controller, temperatures, 22.0, MODE_HEATING) == expected


def test_cooling_band_edges_and_hold():
    controller = Hysteresis(["r"], MODE_COOLING, band_k=1.0)
    # Set point 24: on above 25, off below 24, hold in [24, 25] (edges included).
    temperatures = [24.5, 25.0, 25.01, 25.0, 24.5, 24.0, 23.99, 24.0, 24.5, 25.0, 25.5]
    expected = [0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    assert run(controller, temperatures, 24.0, MODE_COOLING) == expected


def test_band_width_parameter():
    controller = Hysteresis(["r"], MODE_HEATING, band_k=0.5)
    assert run(controller, [21.4, 21.6, 22.1], 22.0, MODE_HEATING) == [1.0, 1.0, 0.0]


def test_mode_change_resets_state():
    controller = Hysteresis(["r"], MODE_HEATING)
    assert run(controller, [20.0], 22.0, MODE_HEATING) == [1.0]
    # In the cooling hold band the valve stays closed after the reset.
    assert run(controller, [24.5], 24.0, MODE_COOLING) == [0.0]
    assert controller.mode == MODE_COOLING
    assert run(controller, [30.0], 24.0, MODE_OFF) == [0.0]
    # Back to heating, inside the hold band: closed, the old "on" state was forgotten.
    assert run(controller, [21.5], 22.0, MODE_HEATING) == [0.0]


def test_nan_temperature_closes_valve_without_changing_state():
    controller = Hysteresis(["a", "b"], MODE_HEATING)
    duty = controller.update(np.array([20.0, 20.0]), 22.0, MODE_HEATING)
    np.testing.assert_array_equal(duty, [1.0, 1.0])
    duty = controller.update(np.array([math.nan, 21.5]), 22.0, MODE_HEATING)
    np.testing.assert_array_equal(duty, [0.0, 1.0])
    np.testing.assert_array_equal(controller.state, [True, True])
    # Readings are back in the hold band: room a resumes heating.
    duty = controller.update(np.array([21.5, 21.5]), 22.0, MODE_HEATING)
    np.testing.assert_array_equal(duty, [1.0, 1.0])


def test_rooms_are_independent_with_per_room_setpoints():
    controller = Hysteresis(["a", "b"], MODE_HEATING)
    duty = controller.update(np.array([20.5, 20.5]), np.array([22.0, 21.0]), MODE_HEATING)
    np.testing.assert_array_equal(duty, [1.0, 0.0])


def test_switching_laws_hold_on_a_random_walk():
    rng = np.random.default_rng(3)
    controller = Hysteresis(["a", "b", "c"], MODE_HEATING)
    setpoint = np.array([22.0, 21.0, 23.0])
    temperature = setpoint.copy()
    previous = np.zeros(3)
    for _ in range(2000):
        temperature = temperature + rng.normal(0.0, 0.2, 3)
        duty = controller.update(temperature, setpoint, MODE_HEATING)
        assert np.all(duty[temperature < setpoint - 1.0] == 1.0)
        assert np.all(duty[temperature > setpoint] == 0.0)
        band = (temperature >= setpoint - 1.0) & (temperature <= setpoint)
        np.testing.assert_array_equal(duty[band], previous[band])
        previous = duty
        temperature = np.clip(temperature, setpoint - 3.0, setpoint + 2.0)


def test_invalid_arguments_raise():
    with pytest.raises(ValueError, match="band_k"):
        Hysteresis(["a"], MODE_HEATING, band_k=0.0)
    with pytest.raises(ValueError, match="mode"):
        Hysteresis(["a"], 7)
    controller = Hysteresis(["a", "b"], MODE_HEATING)
    with pytest.raises(ValueError, match="temperature_c"):
        controller.update(np.array([20.0]), 22.0, MODE_HEATING)
    with pytest.raises(ValueError, match="setpoint_c"):
        controller.update(np.array([20.0, 20.0]), np.array([22.0, 22.0, 22.0]), MODE_HEATING)
    with pytest.raises(ValueError, match="setpoint_c"):
        controller.update(np.array([20.0, 20.0]), math.nan, MODE_HEATING)
    with pytest.raises(ValueError, match="mode"):
        controller.update(np.array([20.0, 20.0]), 22.0, 5)
