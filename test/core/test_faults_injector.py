"""Fault injection in the core closed loop: what each kind injects, what the nodes do about
it, and that an empty scenario changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import FaultScenario, run_checks
from buildmpc_ros.core.models.evaluation import make_model
from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings
from buildmpc_ros.core.plant import ThermalPlant
from buildmpc_ros.core.sensing import (
    QUALITY_FROZEN,
    QUALITY_INVALID,
    QUALITY_OK,
    QUALITY_STALE,
)
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.core.types import MODE_HEATING
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.core.units import HOUR_S as H
from buildmpc_ros.core.weather import default_weather

CONFIG = LoopConfig()
START = parse_time("2025-01-13")
STEP = CONFIG.step_s
DATA_FIELDS = ("time_s", "temperature_c", "ambient_c", "ghi_w_m2", "energy_j", "duty")
DATA_FIELDS += ("supply_c", "mode")


def scenario(*faults: dict, gate: bool = False) -> FaultScenario:
    parsed = FaultScenario.from_dict({"faults": list(faults)})
    return parsed.with_gate() if gate else parsed


def assert_same_run(a, b) -> None:
    for name in DATA_FIELDS:
        np.testing.assert_array_equal(getattr(a.dataset, name), getattr(b.dataset, name), name)
    np.testing.assert_array_equal(a.duty_commanded, b.duty_commanded)
    np.testing.assert_array_equal(a.true_energy_j, b.true_energy_j)
    assert len(a.decisions) == len(b.decisions)
    for first, second in zip(a.decisions, b.decisions, strict=True):
        assert first.keys() == second.keys()
        for key in set(first) - {"solve_time_s"}:  # wall time
            assert first[key] == second[key] or (
                isinstance(first[key], float) and math.isnan(first[key]) and math.isnan(second[key])
            ), key


def rows_between(times: np.ndarray, begin_h: float, end_h: float) -> np.ndarray:
    """Rows whose instant lies in [START + begin_h, START + end_h)."""
    hours = (times - START) / H
    return (hours >= begin_h - 1e-9) & (hours < end_h - 1e-9)


# ---------------------------------------------------------------------------- plant hook
def test_solar_gain_factor_multiplies_the_solar_gains_only():
    weather = default_weather()
    start = START + 10 * H  # daylight
    plain = ThermalPlant(CONFIG.building, weather, start)
    same = ThermalPlant(CONFIG.building, weather, start)
    bright = ThermalPlant(CONFIG.building, weather, start)
    same.solar_gain_factor = 1.0
    bright.solar_gain_factor = np.array([3.0, 3.0, 0.5])
    closed = np.zeros(3, dtype=bool)
    for _ in range(30):
        a, b, c = plain.step(closed), same.step(closed), bright.step(closed)
        np.testing.assert_array_equal(a.air_temperature_c, b.air_temperature_c)
        assert np.all(a.solar_gain_w > 0)
        np.testing.assert_allclose(c.solar_gain_w, a.solar_gain_w * [3.0, 3.0, 0.5], rtol=1e-12)
        np.testing.assert_allclose(c.internal_gain_w, a.internal_gain_w, rtol=1e-12)
    assert np.all(bright.air_temperature_c[:2] > plain.air_temperature_c[:2])
    with pytest.raises(ValueError, match="finite and >= 0"):
        bright.solar_gain_factor = -1.0
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        bright.solar_gain_factor = np.ones(2)


# ---------------------------------------------------------------------------- hysteresis loop
HYSTERESIS_FAULTS = (
    {"kind": "sensor_freeze", "start": 2, "duration_h": 8, "room": "bedroom_1"},
    {"kind": "sensor_drift", "start": 2, "duration_h": 8, "room": "bedroom_2", "rate_k_per_h": 0.5},
    {"kind": "sensor_silent", "start": 3, "duration_h": 2, "room": "living"},
    {"kind": "valve_link_lost", "start": 4, "duration_h": 2},
    {"kind": "blinds_opened", "start": 8, "duration_h": 4, "factor": 3},
    {"kind": "clock_jump_back", "start": 14, "duration_h": 2, "seconds": 3600},
)


@pytest.fixture(scope="module")
def hysteresis_runs():
    def run(faults):
        return simulate(CONFIG, BaselineController(CONFIG), START, 1.0, faults=faults)

    return run(None), run(FaultScenario()), run(scenario(*HYSTERESIS_FAULTS))


def test_empty_scenario_is_bit_identical_to_no_scenario(hysteresis_runs):
    plain, empty, _ = hysteresis_runs
    assert plain.faults is None
    assert_same_run(plain, empty)
    # ... and its truth is the plant's: the total of the true energies matches
    np.testing.assert_allclose(
        np.nansum(empty.faults.truth.energy_j, axis=0), empty.true_energy_j, rtol=1e-12
    )


def test_sensor_freeze_holds_the_onset_reading_and_is_flagged_after_six_hours(hysteresis_runs):
    _, _, faulted = hysteresis_runs
    data, record = faulted.dataset, faulted.faults
    room = CONFIG.room_names.index("bedroom_1")
    inside = rows_between(data.time_s, 2.5, 10.0)
    values = data.temperature_c[inside, room]
    assert np.all(values == values[0])
    assert np.ptp(record.truth.temperature_c[inside, room]) > 0.2  # the room did change
    hours = (data.time_s - START) / H - 2.0
    frozen = record.quality[:, room] == QUALITY_FROZEN
    assert not frozen[hours <= 5.0].any()
    assert frozen[(hours > 6.1) & (hours < 8.0)].all()


def test_sensor_drift_adds_rate_times_elapsed_time(hysteresis_runs):
    _, _, faulted = hysteresis_runs
    data, truth = faulted.dataset, faulted.faults.truth
    room = CONFIG.room_names.index("bedroom_2")
    inside = rows_between(data.time_s, 2.5, 10.0)
    # a step's mean reading covers the 30 raw readings before its instant
    mean_elapsed_h = (data.time_s[inside] - START) / H - 2.0 - 14.5 / 60.0
    offset = data.temperature_c[inside, room] - truth.temperature_c[inside, room]
    np.testing.assert_allclose(offset, 0.5 * mean_elapsed_h, atol=0.05)
    outside = rows_between(data.time_s, 11.0, 14.0)  # (from 14 h the clock jump holds values)
    assert np.all(np.abs(data.temperature_c - truth.temperature_c)[outside, room] < 0.05)


def test_sensor_silent_room_is_stale_with_its_last_value_held(hysteresis_runs):
    _, _, faulted = hysteresis_runs
    data, record = faulted.dataset, faulted.faults
    room = CONFIG.room_names.index("living")
    stale = rows_between(data.time_s, 3.5, 5.0)
    assert np.all(record.quality[stale, room] == QUALITY_STALE)
    assert np.all(data.temperature_c[stale, room] == data.temperature_c[stale, room][0])
    assert np.all(record.quality[rows_between(data.time_s, 5.0, 5.5), room] == QUALITY_OK)
    assert any("no reading from ['living']" in line[3] for line in record.log)


def test_valve_link_lost_holds_the_valves_of_its_onset(hysteresis_runs):
    _, _, faulted = hysteresis_runs
    record = faulted.faults
    lost = record.link_lost
    expected_lost = rows_between(record.raw_time_s, 4.0, 6.0)
    np.testing.assert_array_equal(lost, expected_lost)
    first = np.flatnonzero(lost)[0]
    assert np.all(record.valves_applied[lost] == record.valves_applied[first - 1])
    np.testing.assert_array_equal(record.valves_applied[~lost], record.valves_commanded[~lost])
    # the valve driver went on switching while the plant held
    assert np.any(record.valves_commanded[lost] != record.valves_applied[lost])


def test_blinds_opened_multiplies_the_solar_gains_in_the_window(hysteresis_runs):
    _, reference, faulted = hysteresis_runs
    gains, base = faulted.faults.solar_gain_w, reference.faults.solar_gain_w
    times = faulted.faults.decision_time_s
    inside = rows_between(times, 8.0, 12.0)
    assert np.all(base[inside] > 10.0)
    np.testing.assert_allclose(gains[inside], 3.0 * base[inside], rtol=1e-9)
    np.testing.assert_allclose(gains[~inside], base[~inside], rtol=1e-9, atol=1e-9)


def test_clock_jump_back_drops_the_readings_without_a_crash(hysteresis_runs):
    _, _, faulted = hysteresis_runs
    record = faulted.faults
    # every reading of the 2 h window is stamped before the step closed last
    assert record.dropped_readings == {"stamp before the last closed step": 3 * 120}
    stale = rows_between(record.decision_time_s, 14.5, 16.0)
    assert np.all(record.quality[stale] == QUALITY_STALE)
    assert np.all(record.quality[rows_between(record.decision_time_s, 16.0, 24.0)] == QUALITY_OK)


def test_the_hysteresis_runs_pass_the_checks(hysteresis_runs):
    for run in hysteresis_runs[1:]:
        checks = run_checks(run, CONFIG, START + DAY_S)
        assert len(checks) == 4 and all(c.passed for c in checks), checks


# ---------------------------------------------------------------------------- MPC loop
MPC_DAYS = 1.5
MPC_FAULTS = (
    {"kind": "sensor_nan", "start": 6, "duration_h": 3, "room": "living"},
    {"kind": "solver_time_limit", "start": 13, "duration_h": 2},
    {"kind": "forecast_stopped", "start": 18, "duration_h": 2},
    {"kind": "controller_restart", "start": 22, "duration_h": 0.5},
    {"kind": "meter_stopped", "start": 27, "duration_h": 2},
)


@pytest.fixture(scope="module")
def armax():
    baseline = simulate(CONFIG, BaselineController(CONFIG), START - 4 * DAY_S, 4.0)
    model = make_model(
        "armax", CONFIG.room_names, STEP, delta=3, tau=9, actuator="energy", fit_method="nnls"
    )
    model.fit(baseline.dataset)
    return model


@pytest.fixture(scope="module")
def mpc_runs(armax):
    def run(faults):
        policy = MpcPolicy(CONFIG, armax, MpcSettings())
        return simulate(CONFIG, policy, START, MPC_DAYS, faults=faults)

    return run(None), run(FaultScenario().with_gate()), run(scenario(*MPC_FAULTS, gate=True))


def fallback_at(run) -> tuple[np.ndarray, list[str]]:
    flags = np.array([bool(d.get("fallback")) for d in run.decisions])
    return flags, [str(d.get("fallback_reason", "")) for d in run.decisions]


def test_mpc_empty_scenario_is_bit_identical(mpc_runs):
    plain, empty, _ = mpc_runs
    assert_same_run(plain, empty)
    assert np.all(empty.faults.quality == QUALITY_OK)


def test_sensor_nan_with_the_gate_falls_back_for_that_window_only(mpc_runs, armax):
    _, reference, faulted = mpc_runs
    flags, reasons = fallback_at(faulted)
    ref_flags, _ = fallback_at(reference)
    times = faulted.faults.decision_time_s
    room = CONFIG.room_names.index("living")
    # the held value turns INVALID once it is older than stale_after_s (600 s)
    invalid = rows_between(times, 6.5, 9.0)
    assert np.all(faulted.faults.quality[invalid, room] == QUALITY_INVALID)
    assert np.all(np.isnan(faulted.dataset.temperature_c[invalid, room]))
    assert flags[invalid].all()
    assert all(reasons[k] == "missing temperature in living" for k in np.flatnonzero(invalid))
    # back once the model has lags_required valid rows again, not before, not later
    lags = armax.lags_required
    after = rows_between(times, 9.0, 9.0 + (lags - 1) * 0.5)
    assert flags[after].all()
    assert not flags[rows_between(times, 9.0 + (lags - 1) * 0.5, 13.0)].any()
    before = rows_between(times, 3.0, 6.5)
    np.testing.assert_array_equal(flags[before], ref_flags[before])
    assert not flags[before].any()


def test_solver_time_limit_forces_fallback_in_its_window(mpc_runs):
    _, _, faulted = mpc_runs
    flags, reasons = fallback_at(faulted)
    times = faulted.faults.decision_time_s
    span = rows_between(times, 12.0, 17.0)
    window = rows_between(times, 13.0, 15.0)
    np.testing.assert_array_equal(flags[span], window[span])
    assert all("time_limit" in reasons[k] for k in np.flatnonzero(window))
    statuses = {faulted.decisions[k]["status"] for k in np.flatnonzero(window)}
    assert statuses == {"time_limit"}
    log = [(t, text) for t, _, node, text in faulted.faults.log if node == "mpc_node"]
    assert [text for t, text in log if t == START + 13 * H] == [
        f"fallback to hysteresis: {reasons[np.flatnonzero(window)[0]]}"
    ]
    assert [text for t, text in log if t == START + 15 * H] == ["MPC recovered from fallback"]


def test_forecast_stopped_goes_stale_and_falls_back(mpc_runs):
    _, _, faulted = mpc_runs
    flags, reasons = fallback_at(faulted)
    times = faulted.faults.decision_time_s
    span = rows_between(times, 17.0, 22.0)
    window = rows_between(times, 18.0, 20.0)
    np.testing.assert_array_equal(flags[span], window[span])
    ages = [reasons[k] for k in np.flatnonzero(window)]
    assert ages == [f"stale forecast: age {1800 * (i + 1)} s exceeds 600 s" for i in range(4)]


def test_controller_restart_loses_history_and_falls_back_until_it_refills(mpc_runs, armax):
    _, _, faulted = mpc_runs
    flags, reasons = fallback_at(faulted)
    record = faulted.faults
    times = record.decision_time_s
    down = ~record.controller_up
    np.testing.assert_array_equal(down, rows_between(times, 22.0, 22.5))
    assert np.all(faulted.duty_commanded[down] == 0.0)
    lags = armax.lags_required
    refill = rows_between(times, 22.5, 22.5 + (lags - 1) * 0.5)
    assert flags[refill].all()
    assert all("history needs at least" in reasons[k] for k in np.flatnonzero(refill))
    after = rows_between(times, 22.5 + (lags - 1) * 0.5, 27.0)
    assert after.any() and not flags[after].any()
    # the valve driver closed every valve while no controller answered
    raw = rows_between(record.raw_time_s, 22.0, 22.5)
    assert not record.valves_applied[raw].any()


def test_meter_stopped_keeps_the_last_mode_and_falls_back_until_energy_returns(mpc_runs):
    _, _, faulted = mpc_runs
    flags, reasons = fallback_at(faulted)
    data = faulted.dataset
    times = data.time_s
    blind = rows_between(times, 27.5, 29.0)  # no RoomEnergy at these instants
    # the MPC keeps the mode of the last RoomEnergy (heating) and, without the energy of
    # the steps the model reads, falls back to the hysteresis law in that mode
    assert np.all(faulted.faults.energy_mode[blind] == MODE_HEATING)
    assert np.all(faulted.faults.truth.mode[blind] == MODE_HEATING)
    # back once the steps the model reads have energy again (δ = 3 steps after 29:00)
    assert flags[rows_between(times, 27.0, 30.5)].all()
    assert all("actuator data" in reasons[k] for k in np.flatnonzero(blind))
    assert np.all(np.isnan(data.energy_j[rows_between(times, 27.0, 29.0)]))
    log = [(t, text) for t, _, node, text in faulted.faults.log if node == "mpc_node"]
    onsets = [t for t, text in log if text.startswith("fallback to hysteresis")]
    assert START + 27.0 * H in onsets or START + 27.5 * H in onsets
    assert not flags[rows_between(times, 30.5, 36.0)].any()
    assert np.all(faulted.faults.energy_mode[rows_between(times, 29.0, 36.0)] == MODE_HEATING)
    checks = run_checks(faulted, CONFIG, START + MPC_DAYS * DAY_S)
    assert all(c.passed for c in checks), checks
