"""Fault injection in the core closed loop: parsing, what each kind injects, and that an empty
scenario changes nothing."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import (
    GATE_ALL,
    Fault,
    FaultScenario,
    expected_valves,
    fault_effect,
    run_checks,
)
from buildmpc_ros.core.models.evaluation import make_model
from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings
from buildmpc_ros.core.plant import ThermalPlant
from buildmpc_ros.core.pwm import PwmConfig, PwmDriver
from buildmpc_ros.core.sensing import (
    QUALITY_FROZEN,
    QUALITY_INVALID,
    QUALITY_OK,
    QUALITY_STALE,
)
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.core.types import MODE_HEATING
from buildmpc_ros.core.weather import default_weather

CONFIG = LoopConfig()
START = parse_time("2025-01-13")
H = 3600.0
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


# ---------------------------------------------------------------------------- parsing
def test_scenario_parses_hours_and_iso_starts_with_defaults():
    parsed = FaultScenario.from_yaml(
        "faults:\n"
        "  - {kind: blinds_opened, start: 8, duration_h: 2}\n"
        "  - {kind: sensor_drift, start: '2025-01-13T06:00:00Z', duration_h: 1.5,\n"
        "     room: living, rate_k_per_h: -0.5}\n"
        "  - {kind: controller_restart, start: 3, duration_h: 0}\n"
        "unusable_quality: [stale, invalid]\n"
    )
    blinds, drift, restart = parsed.faults
    assert blinds.params == {"factor": 3.0}
    assert blinds.window_s(START) == (START + 8 * H, START + 10 * H)
    assert drift.window_s(0.0) == (START + 6 * H, START + 7.5 * H)
    assert drift.params == {"rate_k_per_h": -0.5}
    assert restart.duration_h == 0.0
    assert parsed.unusable_quality == (QUALITY_STALE, QUALITY_INVALID)
    assert Fault("solver_time_limit", 1, 1).params == {"time_limit_s": 1e-6}
    assert Fault("clock_jump_back", 1, 1).params == {"seconds": 3600.0}
    assert FaultScenario.from_dict(parsed.to_dict()) == parsed
    assert FaultScenario.from_dict([]) == FaultScenario()


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"kind": "gremlins", "start": 0, "duration_h": 1}, r"faults\[0\]\.kind: unknown.*allowed"),
        ({"start": 0, "duration_h": 1}, r"faults\[0\]\.kind is required"),
        ({"kind": "meter_stopped", "start": 0}, r"faults\[0\]\.duration_h is required"),
        ({"kind": "meter_stopped", "start": 0, "duration_h": 0}, r"duration_h must be > 0"),
        ({"kind": "meter_stopped", "start": 0, "duration_h": -1}, r"duration_h must be > 0"),
        ({"kind": "controller_restart", "start": 0, "duration_h": -1}, r"must be >= 0"),
        ({"kind": "meter_stopped", "start": -2, "duration_h": 1}, r"start must be >= 0"),
        ({"kind": "meter_stopped", "start": "soon", "duration_h": 1}, r"start: 'soon' is neither"),
        ({"kind": "meter_stopped", "start": True, "duration_h": 1}, r"start must be hours"),
        ({"kind": "sensor_nan", "start": 0, "duration_h": 1}, r"room is required for sensor_nan"),
        (
            {"kind": "meter_stopped", "start": 0, "duration_h": 1, "room": "living"},
            r"meter_stopped does not take a room",
        ),
        (
            {"kind": "sensor_drift", "start": 0, "duration_h": 1, "room": "living"},
            r"faults\[0\]\.rate_k_per_h is required",
        ),
        (
            {"kind": "blinds_opened", "start": 0, "duration_h": 1, "factor": -1},
            r"factor must be finite and >= 0",
        ),
        (
            {"kind": "solver_time_limit", "start": 0, "duration_h": 1, "time_limit_s": 0},
            r"time_limit_s must be finite and > 0",
        ),
        (
            {"kind": "forecast_jump", "start": 0, "duration_h": 1, "offset_k": "warm"},
            r"offset_k must be a number",
        ),
        (
            {"kind": "meter_stopped", "start": 0, "duration_h": 1, "factor": 2},
            r"faults\[0\]\.factor: not a parameter of meter_stopped",
        ),
    ],
)
def test_invalid_faults_are_refused_naming_the_field(entry, message):
    with pytest.raises(ValueError, match=message):
        FaultScenario.from_dict({"faults": [entry]})


def test_invalid_scenarios_are_refused():
    with pytest.raises(ValueError, match="unknown scenario key"):
        FaultScenario.from_dict({"fault": []})
    with pytest.raises(ValueError, match="unknown quality 'broken'"):
        FaultScenario.from_dict({"faults": [], "unusable_quality": ["broken"]})
    with pytest.raises(ValueError, match="must not list ok"):
        FaultScenario((), (QUALITY_OK,))
    with pytest.raises(ValueError, match="not valid YAML"):
        FaultScenario.from_yaml("faults: [\n  - {kind: x\n")
    with pytest.raises(ValueError, match="scenario file not found"):
        FaultScenario.from_yaml("no-such-file.yaml")
    unknown_room = scenario({"kind": "sensor_nan", "start": 0, "duration_h": 1, "room": "attic"})
    with pytest.raises(ValueError, match=r"faults\[0\]\.room: 'attic' is not a room"):
        unknown_room.check(CONFIG.room_names, START)
    overlap = scenario(
        {"kind": "sensor_nan", "start": 0, "duration_h": 2, "room": "living"},
        {"kind": "sensor_freeze", "start": 1, "duration_h": 2, "room": "living"},
        {"kind": "sensor_freeze", "start": 1, "duration_h": 2, "room": "bedroom_1"},
    )
    with pytest.raises(ValueError, match=r"faults\[0\] and faults\[1\] act on the same sensor"):
        overlap.check(CONFIG.room_names, START)
    with pytest.raises(ValueError, match="not a room of the building"):
        simulate(CONFIG, BaselineController(CONFIG), START, 0.1, faults=unknown_room)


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


def test_checks_pass_and_can_fail(hysteresis_runs):
    _, reference, faulted = hysteresis_runs
    end_s = START + 86400.0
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


def test_fault_effect_against_the_reference(hysteresis_runs):
    _, reference, faulted = hysteresis_runs
    effect = fault_effect(3, faulted, reference, CONFIG)
    assert effect.label == "valve_link_lost"
    assert effect.window == ("2025-01-13T04:00:00Z", "2025-01-13T06:00:00Z")
    assert effect.lost_commands == 120
    assert effect.fallback_steps == 0 and effect.episodes == 0  # the hysteresis has none
    assert any("valves hold" in line for line in effect.log)
    same = fault_effect(3, faulted, faulted, CONFIG)
    assert same.violation_delta_kh == 0.0 and same.energy_delta_kwh == 0.0
    assert same.recovery_h == 0.0  # no worse than itself at the end of the fault
    blinds = fault_effect(4, faulted, reference, CONFIG)
    assert blinds.energy_delta_kwh < 0.0  # the sun did part of the heating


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
    baseline = simulate(CONFIG, BaselineController(CONFIG), START - 4 * 86400.0, 4.0)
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
    checks = run_checks(faulted, CONFIG, START + MPC_DAYS * 86400.0)
    assert all(c.passed for c in checks), checks


def test_gate_lists_every_flag_but_ok():
    assert set(GATE_ALL) == {1, 2, 3, 4, 5}
    assert FaultScenario().with_gate().unusable_quality == GATE_ALL
