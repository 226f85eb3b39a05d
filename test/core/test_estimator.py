"""Tests of the per-room energy allocation from one heat meter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from buildmpc_ros.core.estimator import EnergyEstimator, allocate

ROOMS = ["bedroom_1", "bedroom_2", "living"]
FLOWS = np.array([0.05, 0.05, 0.12])


def reference_allocation(power_w: float, flows: list[float], open_: list[bool]) -> list[float]:
    """The paper's equation written out room by room."""
    denominator = sum(m for m, b in zip(flows, open_, strict=True) if b)
    return [power_w * m / denominator if b else 0.0 for m, b in zip(flows, open_, strict=True)]


def test_allocation_sums_to_metered_total_when_a_valve_is_open():
    rng = np.random.default_rng(1)
    for _ in range(200):
        rooms = int(rng.integers(1, 8))
        flows = rng.uniform(0.01, 0.5, rooms)
        valves = rng.random(rooms) < 0.5
        if not valves.any():
            valves[rng.integers(rooms)] = True
        power = float(rng.uniform(-5000.0, 5000.0))
        shares = allocate(power, flows, valves)
        assert shares.sum() == pytest.approx(power, rel=1e-12, abs=1e-9)
        np.testing.assert_allclose(
            shares, reference_allocation(power, list(flows), list(valves)), rtol=1e-12
        )


@pytest.mark.parametrize("power", [1234.5, -987.0, 0.0])
def test_closed_valves_get_exactly_zero(power):
    shares = allocate(power, FLOWS, np.array([True, False, True]))
    assert shares[1] == 0.0
    assert not np.signbit(shares[1])  # +0.0, also for negative (cooling) power


def test_allocation_is_proportional_to_design_mass_flow():
    shares = allocate(1000.0, np.array([1.0, 3.0, 2.0]), np.array([True, True, False]))
    np.testing.assert_allclose(shares, [250.0, 750.0, 0.0], rtol=1e-15)
    # Identical panels share equally.
    np.testing.assert_allclose(allocate(900.0, np.ones(3), np.ones(3, dtype=bool)), 300.0)


def test_no_valve_open_allocates_nothing():
    np.testing.assert_array_equal(allocate(500.0, FLOWS, np.zeros(3, dtype=bool)), 0.0)


@pytest.mark.parametrize("power", [math.nan, math.inf, -math.inf])
def test_non_finite_meter_power_raises(power):
    with pytest.raises(ValueError, match="finite"):
        allocate(power, FLOWS, np.ones(3, dtype=bool))


def test_wrong_lengths_and_bad_flows_raise():
    with pytest.raises(ValueError, match="shape"):
        allocate(100.0, FLOWS, np.ones(2, dtype=bool))
    with pytest.raises(ValueError, match="positive"):
        allocate(100.0, np.array([0.1, 0.0, 0.1]), np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="positive"):
        allocate(100.0, np.array([0.1, math.nan, 0.1]), np.ones(3, dtype=bool))
    with pytest.raises(ValueError):
        allocate(100.0, FLOWS, np.array([0.5, 2.0, 0.0]))
    with pytest.raises(ValueError, match="entries"):
        EnergyEstimator(ROOMS, FLOWS[:2], 1800.0)
    with pytest.raises(ValueError, match="step_s"):
        EnergyEstimator(ROOMS, FLOWS, 0.0)
    with pytest.raises(ValueError, match="unique"):
        EnergyEstimator(["a", "a", "b"], FLOWS, 1800.0)


def test_estimator_accumulates_a_step_like_a_hand_computation():
    rng = np.random.default_rng(7)
    estimator = EnergyEstimator(ROOMS, FLOWS, 1800.0)
    expected = [0.0, 0.0, 0.0]
    open_s = [0.0, 0.0, 0.0]
    metered = 0.0
    unallocated = 0.0
    for minute in range(30):
        valves = [bool(v) for v in rng.random(3) < 0.4]
        if minute in (3, 4):
            valves = [False, False, False]
        power = float(rng.uniform(0.0, 3000.0))
        estimator.add_sample(power, 60.0, np.array(valves))
        metered += power * 60.0
        if any(valves):
            for i, p in enumerate(reference_allocation(power, list(FLOWS), valves)):
                expected[i] += p * 60.0
        else:
            unallocated += power * 60.0
        for i, b in enumerate(valves):
            open_s[i] += 60.0 * b
    assert estimator.pending_period_s == pytest.approx(1800.0)
    step = estimator.close_step()
    np.testing.assert_allclose(step.energy_j, expected, rtol=1e-12)
    np.testing.assert_allclose(step.mean_power_w, np.array(expected) / 1800.0, rtol=1e-12)
    np.testing.assert_allclose(step.valve_duty, np.array(open_s) / 1800.0)
    assert step.metered_energy_j == pytest.approx(metered, rel=1e-12)
    assert step.unallocated_energy_j == pytest.approx(unallocated, rel=1e-12)
    assert step.energy_j.sum() + step.unallocated_energy_j == pytest.approx(metered, rel=1e-12)
    assert step.period_s == pytest.approx(1800.0)
    assert step.sample_count == 30
    assert step.coverage == pytest.approx(1.0)
    assert step.room_names == ROOMS

    # The estimator starts afresh after close_step.
    empty = estimator.close_step()
    assert empty.sample_count == 0 and empty.period_s == 0.0
    np.testing.assert_array_equal(empty.energy_j, 0.0)
    assert np.all(np.isnan(empty.mean_power_w)) and np.all(np.isnan(empty.valve_duty))


def test_closed_room_books_exactly_zero_over_a_step():
    estimator = EnergyEstimator(ROOMS, FLOWS, 1800.0)
    for _ in range(30):
        estimator.add_sample(-2500.0, 60.0, np.array([True, False, True]))
    step = estimator.close_step()
    assert step.energy_j[1] == 0.0
    assert step.energy_j[0] < 0.0 and step.energy_j[2] < 0.0
    assert step.energy_j[2] / step.energy_j[0] == pytest.approx(0.12 / 0.05)


def test_rejected_sample_changes_nothing():
    estimator = EnergyEstimator(ROOMS, FLOWS, 1800.0)
    estimator.add_sample(1000.0, 60.0, np.array([True, True, True]))
    with pytest.raises(ValueError):
        estimator.add_sample(math.nan, 60.0, np.array([True, True, True]))
    with pytest.raises(ValueError):
        estimator.add_sample(1000.0, 0.0, np.array([True, True, True]))
    with pytest.raises(ValueError):
        estimator.add_sample(1000.0, 60.0, np.array([True, True]))
    step = estimator.close_step()
    assert step.sample_count == 1
    assert step.metered_energy_j == pytest.approx(60_000.0)
