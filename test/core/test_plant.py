"""Tests of the thermal plant: exactness, first law, steady state, meter, noise, oracle model."""

import dataclasses

import numpy as np
import pytest
from plant_checks import assert_first_law, held_valves, run_plant

from buildmpc_ros.core.building import (
    BuildingConfig,
    Room,
    Surface,
    Window,
    air_heat_capacity_j_m3k,
    default_building,
)
from buildmpc_ros.core.constructions import Construction, Layer
from buildmpc_ros.core.plant import ThermalPlant, internal_gains_w
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, Forecast
from buildmpc_ros.core.weather import constant_weather, default_weather

WATER_CP = 4186.0
START = float(np.datetime64("2025-01-10T00:00", "s").astype(np.int64))


@pytest.fixture(scope="module")
def weather():
    return default_weather()


def quiet(building: BuildingConfig, **changes) -> BuildingConfig:
    """The building without measurement noise (and with ``changes``)."""
    return dataclasses.replace(
        building, sensor_noise_k=0.0, sensor_quantisation_k=0.0, meter_noise_fraction=0.0, **changes
    )


WALL = Construction(
    "wall",
    (
        Layer("board", 0.02, 0.13, 600.0, 1600.0),
        Layer("insulation", 0.1, 0.04, 30.0, 1000.0),
        Layer("plaster", 0.015, 0.25, 900.0, 1000.0),
    ),
)


def single_room(surfaces=(), windows=(), **room_changes) -> BuildingConfig:
    """One zone; without surfaces a bare air node losing heat by infiltration only."""
    room = Room(
        name="cell",
        floor_area_m2=10.0,
        ceiling_height_m=2.5,
        infiltration_ach=1.0,
        surfaces=tuple(surfaces),
        windows=tuple(windows),
        furniture_capacity_j_m2k=5e3,
        panel_capacity_j_k=3.0e4,
        panel_room_conductance_w_k=30.0,
        panel_water_ua_w_k=100.0,
        design_mass_flow_kg_s=0.05,
        occupants=0,
        appliance_gain_w=0.0,
    )
    room = dataclasses.replace(room, **room_changes)
    return BuildingConfig(
        name="cell",
        latitude_deg=45.0,
        longitude_deg=8.0,
        altitude_m=0.0,
        rooms=(room,),
        constructions=(WALL,),
        mode_policy="heating",
        sensor_noise_k=0.0,
        sensor_quantisation_k=0.0,
        meter_noise_fraction=0.0,
    )


def no_sky(weather):
    """The weather with the sky at the ambient temperature (no long-wave loss to the sky)."""
    return dataclasses.replace(weather, sky_temperature_c=weather.ambient_c.copy())


def test_first_law_over_days_with_switching(weather):
    plant = ThermalPlant(default_building(), weather, START, seed=3)
    n = 3 * 1440
    stored0, flows, _ = run_plant(plant, held_valves(np.random.default_rng(1), n, 3))
    # Internal walls only move heat between rooms; sums of gains are what went in.
    inflow = assert_first_law(plant, stored0, flows)
    throughput = sum(np.abs(f) for f in flows.values())
    assert flows["hydronic"].sum() > 0 and np.all(flows["ambient"] < 0)
    assert plant.stored_energy_j() - stored0.sum() == pytest.approx(
        inflow.sum(), abs=1e-6 * throughput.max()
    )


def test_one_state_matches_the_analytical_exponential():
    # A bare zone with the panel decoupled: a single air node losing heat by infiltration.
    b = single_room(panel_room_conductance_w_k=0.0)
    plant = ThermalPlant(b, constant_weather(0.0), START, initial_temperature_c=20.0)
    room = b.rooms[0]
    closed = np.zeros(1, dtype=bool)
    times, temps = [], []
    for _ in range(600):
        step = plant.step(closed)
        times.append(step.time_s - START)
        temps.append(step.air_temperature_c[0])
    capacity = air_heat_capacity_j_m3k(0.0) * room.volume_m3 + 5e3 * room.floor_area_m2
    tau = capacity / room.infiltration_conductance_w_k(0.0)
    expected = 20.0 * np.exp(-np.array(times) / tau)
    np.testing.assert_allclose(temps, expected, rtol=1e-7)
    # The panel alone, valve open: C_p dT/dt = ṁ c ε (T_sup - T_p) with ε = 1 - exp(-NTU).
    supply = float(
        np.interp(0.0, b.supply.heating_curve_ambient_c, b.supply.heating_curve_supply_c)
    )
    flow_cap = room.design_mass_flow_kg_s * WATER_CP
    k_water = flow_cap * (1.0 - np.exp(-room.panel_water_ua_w_k / flow_cap))
    plant = ThermalPlant(b, constant_weather(0.0), START, initial_temperature_c=20.0)
    open_ = np.ones(1, dtype=bool)
    energy = 0.0
    for k in range(1, 31):
        step = plant.step(open_)
        energy += step.energy_flows_j["hydronic"][0]
        t = k * b.raw_step_s
        panel = supply + (20.0 - supply) * np.exp(-k_water * t / room.panel_capacity_j_k)
        assert plant.state[1] == pytest.approx(panel, rel=1e-8)  # x = [air, panel, ...]
    assert energy == pytest.approx(room.panel_capacity_j_k * (plant.state[1] - 20.0), rel=1e-7)


def test_steady_state_matches_hand_computed_network():
    # One exterior wall and a window, internal gains all convective, no sky loss. The
    # steady state of the node network written out by hand (ISO 6946 coefficients).
    wall = Surface("wall", 20.0, 0.0, 90.0, "outside", "north")
    window = Window(2.0, 0.0, 1.3, 0.5, 0.4, name="north")
    b = single_room(
        surfaces=(wall,),
        windows=(window,),
        appliance_gain_w=500.0,
        internal_air_fraction=1.0,
        panel_room_conductance_w_k=0.0,
    )
    weather = no_sky(constant_weather(2.0, 0.0))
    plant = ThermalPlant(b, weather, START, initial_temperature_c=20.0)
    for _ in range(20 * 1440):
        step = plant.step(np.zeros(1, dtype=bool))
    room = b.rooms[0]
    r_out = 1.0 / (20.0 + 0.9 * 5.13)
    g_wall_c, g_win_c = 2.5 * 20.0, 2.5 * 2.0  # inside convection
    g_wall_r, g_win_r = 0.9 * 5.13 * 20.0, 0.84 * 5.13 * 2.0  # inside long-wave to the star
    g_wall = 20.0 / (WALL.resistance_m2k_w + r_out)  # inner face to the ambient air
    g_win = 2.0 / (1.0 / 1.3 - 1.0 / (2.5 + 0.84 * 5.13))
    g_inf = room.infiltration_conductance_w_k(0.0)
    # Unknowns: T_air, T_wall_inside, T_window_inside, T_star; ambient 2 °C.
    G = np.array(
        [
            [g_wall_c + g_win_c + g_inf, -g_wall_c, -g_win_c, 0.0],
            [-g_wall_c, g_wall_c + g_wall_r + g_wall, 0.0, -g_wall_r],
            [-g_win_c, 0.0, g_win_c + g_win_r + g_win, -g_win_r],
            [0.0, -g_wall_r, -g_win_r, g_wall_r + g_win_r],
        ]
    )
    q = np.array([500.0 + g_inf * 2.0, g_wall * 2.0, g_win * 2.0, 0.0])
    expected_air = np.linalg.solve(G, q)[0]
    assert step.air_temperature_c[0] == pytest.approx(expected_air, abs=1e-5)
    # All the gain leaves to the ambient air (nothing flows into storage any more).
    assert step.energy_flows_j["ambient"][0] == pytest.approx(-500.0 * b.raw_step_s, rel=1e-6)


def test_heavier_constructions_respond_slower():
    # The same wall with a much denser inner layer: a slower free decay of the air.
    inner = dataclasses.replace(WALL.layers[2], density_kg_m3=9000.0)
    heavy = Construction("wall", (WALL.layers[0], WALL.layers[1], inner))
    wall = Surface("wall", 30.0, 0.0, 90.0, "outside", "north")
    light_b = single_room(surfaces=(wall,), panel_room_conductance_w_k=0.0)
    heavy_b = dataclasses.replace(light_b, constructions=(heavy,))
    temps = []
    for b in (light_b, heavy_b):
        plant = ThermalPlant(b, no_sky(constant_weather(0.0)), START, initial_temperature_c=20.0)
        for _ in range(6 * 60):
            step = plant.step(np.zeros(1, dtype=bool))
        temps.append(step.air_temperature_c[0])
    assert temps[1] > temps[0] + 1.0


def test_hydronic_power_sign_and_zero_when_closed(weather):
    b = default_building()
    plant = ThermalPlant(b, weather, START, seed=0)
    assert plant.mode == MODE_HEATING  # January
    closed = plant.step(np.zeros(3, dtype=bool))
    assert np.all(closed.hydronic_power_w == 0.0)
    assert closed.meter_power_w == 0.0 and closed.mass_flow_kg_s == 0.0
    assert closed.heating_energy_j == 0.0 and closed.cooling_energy_j == 0.0
    one = plant.step(np.array([False, True, False]))
    assert one.hydronic_power_w[1] > 100.0
    assert one.hydronic_power_w[0] == 0.0 and one.hydronic_power_w[2] == 0.0
    assert one.mass_flow_kg_s == pytest.approx(b.rooms[1].design_mass_flow_kg_s)
    # Mixing: the return temperature closes the meter's balance Q = ṁ c (T_sup - T_ret).
    flow_cap = one.mass_flow_kg_s * WATER_CP
    assert flow_cap * (one.supply_c - one.return_c) == pytest.approx(one.hydronic_power_w.sum())
    assert one.return_c < one.supply_c
    assert one.heating_energy_j > 0.0 and one.cooling_energy_j == 0.0


def test_cooling_mode_cools(weather):
    b = quiet(default_building(), mode_policy="cooling")
    start = float(np.datetime64("2025-07-20T06:00", "s").astype(np.int64))
    cooled = ThermalPlant(b, weather, start, initial_temperature_c=26.0)
    free = ThermalPlant(b, weather, start, initial_temperature_c=26.0)
    assert cooled.mode == MODE_COOLING and cooled.supply_c == b.supply.cooling_supply_c
    for _ in range(240):
        a = cooled.step(np.ones(3, dtype=bool))
        f = free.step(np.zeros(3, dtype=bool))
        assert np.all(a.hydronic_power_w < 0.0) and a.mode == MODE_COOLING
    assert np.all(a.air_temperature_c < f.air_temperature_c - 1.0)
    assert a.cooling_energy_j > 0.0 and a.heating_energy_j == 0.0
    assert a.return_c > a.supply_c
    # Auto mode picks cooling in a hot July.
    auto = ThermalPlant(default_building(), weather, start)
    assert auto.mode == MODE_COOLING and auto.state[0] == 24.0


def test_auto_mode_hysteresis():
    b = default_building()
    assert ThermalPlant(b, constant_weather(25.0), START).mode == MODE_COOLING
    assert ThermalPlant(b, constant_weather(5.0), START).mode == MODE_HEATING
    # Between the thresholds the mode holds; the initial one is the nearer side.
    between = 0.5 * (b.mode_heating_below_c + b.mode_cooling_above_c)
    assert ThermalPlant(b, constant_weather(between - 0.5), START).mode == MODE_HEATING
    assert ThermalPlant(b, constant_weather(between + 0.5), START).mode == MODE_COOLING


def test_mode_switches_with_running_mean(weather):
    # Late spring in the typical year: the 48 h mean passes 18 °C and cooling starts.
    start = float(np.datetime64("2025-05-01T00:00", "s").astype(np.int64))
    plant = ThermalPlant(default_building(), weather, start)
    modes = [plant.mode]
    means = []
    for _day in range(60):
        for _ in range(1440):
            step = plant.step(np.zeros(3, dtype=bool))
        modes.append(step.mode)
        t = step.time_s
        means.append(float(weather.mean_over(t - 48 * 3600, 48 * 3600, 1)[0][0]))
    assert MODE_HEATING in modes and MODE_COOLING in modes
    means = np.array(means)
    modes = np.array(modes[1:])
    # (the mode of the last step reads the mean up to its start, a minute earlier)
    assert np.all(modes[means > 18.05] == MODE_COOLING)
    assert np.all(modes[means < 13.95] == MODE_HEATING)


def test_seeds_change_only_the_noise(weather):
    b = default_building()
    n = 600
    valves = held_valves(np.random.default_rng(5), n, 3)
    runs = {}
    for seed in (1, 1, 2):
        plant = ThermalPlant(b, weather, START, seed=seed)
        steps = [plant.step(v) for v in valves]
        runs.setdefault(seed, []).append(steps)
    a, again = runs[1]
    other = runs[2][0]
    for s1, s2, s3 in zip(a, again, other, strict=True):
        np.testing.assert_array_equal(s1.measured_temperature_c, s2.measured_temperature_c)
        assert s1.meter_power_w == s2.meter_power_w
        np.testing.assert_array_equal(s1.air_temperature_c, s3.air_temperature_c)
        np.testing.assert_array_equal(s1.hydronic_power_w, s3.hydronic_power_w)
    measured_1 = np.array([s.measured_temperature_c for s in a])
    measured_2 = np.array([s.measured_temperature_c for s in other])
    truth = np.array([s.air_temperature_c for s in a])
    assert np.any(measured_1 != measured_2)
    # Readings: truth + N(0, σ²), quantised to the sensor resolution.
    q = b.sensor_quantisation_k
    np.testing.assert_allclose(measured_1 / q, np.round(measured_1 / q), atol=1e-9)
    error = measured_1 - truth
    assert abs(error.mean()) < 0.01
    assert 0.8 * b.sensor_noise_k < error.std() < 1.2 * np.sqrt(b.sensor_noise_k**2 + q**2 / 12)
    meter = np.array([s.meter_power_w for s in a])
    true_power = np.array([s.hydronic_power_w.sum() for s in a])
    on = true_power != 0
    relative = meter[on] / true_power[on] - 1.0
    assert relative.std() == pytest.approx(b.meter_noise_fraction, rel=0.15)


def test_readings_between_steps(weather):
    b = default_building()
    plant = ThermalPlant(b, weather, START, seed=4)
    twin = ThermalPlant(b, weather, START, seed=4)
    reading = plant.measure()
    assert reading.shape == (3,)
    assert np.all(
        np.abs(reading - plant.air_temperature_c) < 5 * b.sensor_noise_k + b.sensor_quantisation_k
    )
    ambient, ghi = plant.weather_now()
    expected = weather.mean_over(START - 60.0, 60.0, 1)
    assert (ambient, ghi) == (float(expected[0][0]), float(expected[1][0]))
    # An extra reading does not change the noise of the steps.
    valves = np.array([True, False, True])
    a, c = plant.step(valves), twin.step(valves)
    np.testing.assert_array_equal(a.measured_temperature_c, c.measured_temperature_c)
    assert plant.weather_now() == pytest.approx((a.ambient_c, a.ghi_w_m2), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize(
    "valves, message",
    [
        (np.ones(2, dtype=bool), r"shape \(3,\)"),
        (np.ones((3, 1), dtype=bool), r"shape \(3,\)"),
        (np.array([0.0, 1.0, 0.0]), "dtype"),
        (np.array([0, 2, 1]), "0/1"),
        (["a", "b", "c"], "dtype"),
    ],
)
def test_invalid_valve_arrays_raise(weather, valves, message):
    plant = ThermalPlant(default_building(), weather, START)
    with pytest.raises(ValueError, match=message):
        plant.step(valves)
    plant.step(np.array([0, 1, 1]))  # 0/1 integers are accepted


def test_internal_gain_schedule():
    b = default_building()
    local = b.schedule_utc_offset_h
    day = START
    hours = np.array([3.0, 12.0, 19.0, 23.5])
    gains = internal_gains_w(b, day + (hours - local) * 3600.0)
    bed, living = b.rooms[0], b.rooms[2]
    person = bed.occupant_gain_w
    np.testing.assert_allclose(gains[:, 0], bed.appliance_gain_w + person * np.array([1, 0, 0, 1]))
    np.testing.assert_allclose(
        gains[:, 2], living.appliance_gain_w + 2 * person * np.array([0, 0, 1, 0])
    )


def test_internal_gain_variation_is_seeded_by_the_building():
    b = quiet(default_building(), internal_gain_variation=0.3, internal_gain_seed=7)
    runs = []
    for seed in (1, 2):
        plant = ThermalPlant(b, constant_weather(5.0), START, seed=seed)
        runs.append([plant.step(np.zeros(3, dtype=bool)).internal_gain_w for _ in range(300)])
    np.testing.assert_array_equal(runs[0], runs[1])
    nominal = internal_gains_w(b, START + 60.0 * (np.arange(300) + 0.5))
    assert np.any(np.abs(np.array(runs[0]) - nominal) > 1.0)


def test_window_solar_gains_reach_the_room(weather):
    b = quiet(default_building())
    plant = ThermalPlant(b, weather, float(np.datetime64("2025-04-02T00:00", "s").astype(np.int64)))
    steps = [plant.step(np.zeros(3, dtype=bool)) for _ in range(1440)]
    solar = np.array([s.solar_gain_w for s in steps])
    assert np.all(solar >= 0) and solar[:, 2].max() > 500.0
    # Identical bedroom windows: nearly identical gains (the rooms' surfaces differ, and with
    # them the share of reflected light that leaves through the window); none at night.
    np.testing.assert_allclose(solar[:, 0], solar[:, 1], rtol=0.05, atol=1e-9)
    assert np.all(solar[:240] == 0.0)
    # The gain is the solar heat flow into the room's nodes.
    flows = np.array([s.energy_flows_j["solar"] for s in steps]) / b.raw_step_s
    np.testing.assert_allclose(solar, flows, rtol=1e-12, atol=1e-9)


# ----------------------------------------------------------------- oracle model


def simulate_duty(plant: ThermalPlant, duty: np.ndarray, per_step: int) -> np.ndarray:
    """Run ``plant`` with PWM of ``duty`` (N, R), open first; air temperatures at step ends."""
    out = []
    for row in duty:
        minutes = np.round(row * per_step)
        for j in range(per_step):
            step = plant.step(j < minutes)
        out.append(step.air_temperature_c)
    return np.array(out)


def forecast_for(plant: ThermalPlant, weather, n: int, step_s: float) -> Forecast:
    ambient, ghi = weather.mean_over(plant.time_s, step_s, n)
    return Forecast(
        time_s=plant.time_s + step_s * np.arange(n),
        step_s=step_s,
        ambient_c=ambient,
        ghi_w_m2=ghi,
        supply_c=plant.supply_c,
        mode=plant.mode,
    )


def warmed_up_pair(weather, start=START):
    """Two identical plants, run for a while with switching valves."""
    plants = [
        ThermalPlant(quiet(default_building()), weather, start, initial_temperature_c=19.0)
        for _ in range(2)
    ]
    valves = held_valves(np.random.default_rng(2), 300, 3)
    for plant in plants:
        for v in valves:
            plant.step(v)
    return plants


def test_linear_prediction_exact_for_zero_and_full_duty():
    weather = constant_weather(0.0, 0.0)  # inputs constant within the control steps
    n, step_s, per_step = 12, 1800.0, 30
    for duty_value, tol in ((0.0, 1e-9), (1.0, 1e-5)):
        reference, plant = warmed_up_pair(weather)
        prediction = reference.linear_prediction(forecast_for(reference, weather, n, step_s))
        duty = np.full((n, 3), duty_value)
        simulated = simulate_duty(plant, duty, per_step)
        error = np.abs(prediction.temperatures(duty) - simulated).max()
        print(f"oracle error at duty {duty_value}: {error:.2e} K")
        assert error < tol
    # Causal, and opening a room's valve warms that room later on.
    gain = prediction.gain_c
    for k in range(n):
        assert np.all(gain[k, :, k + 1 :, :] == 0.0)
        for j in range(k + 1):
            assert np.all(np.diag(gain[k, :, j, :]) > 0.0)


def test_linear_prediction_with_real_weather_and_pwm_errors(weather):
    n, step_s, per_step = 14, 1800.0, 30
    start = float(np.datetime64("2025-02-03T05:00", "s").astype(np.int64))
    reference, _ = warmed_up_pair(weather, start)
    forecast = forecast_for(reference, weather, n, step_s)
    prediction = reference.linear_prediction(forecast)
    rng = np.random.default_rng(4)
    report = {}
    for name, duty in (
        ("0", np.zeros((n, 3))),
        ("1", np.ones((n, 3))),
        ("0.5", np.full((n, 3), 0.5)),
        ("random", rng.integers(0, 31, (n, 3)) / 30.0),
    ):
        _, plant = warmed_up_pair(weather, start)
        simulated = simulate_duty(plant, duty, per_step)
        report[name] = np.abs(prediction.temperatures(duty) - simulated).max()
        # Linearised around this very plan, the prediction reproduces the plan exactly.
        local = reference.linear_prediction(forecast, reference_duty=duty)
        report[name + " (local)"] = np.abs(local.temperatures(duty) - simulated).max()
    print("oracle max error over 7 h [K]:", {k: round(float(v), 4) for k, v in report.items()})
    # Only the step means of the forecast differ from the plant's 1-min inputs.
    assert report["0"] < 0.02 and report["0 (local)"] < 0.02
    assert report["1"] < 0.05
    assert report["0.5 (local)"] < 0.05 and report["random (local)"] < 0.05
    # The PWM response is concave in the duty: in between, the affine path linearisation is
    # an approximation, with errors of some tenths of a kelvin over the horizon.
    assert 0.05 < report["0.5"] < 1.0 and report["random"] < 1.0


def test_local_linearisation_against_the_plant():
    weather = constant_weather(-1.0, 0.0)
    n, step_s, per_step = 8, 1800.0, 30
    reference, _ = warmed_up_pair(weather)
    forecast = forecast_for(reference, weather, n, step_s)
    rng = np.random.default_rng(6)
    plan = rng.integers(5, 25, (n, 3)) / 30.0
    local = reference.linear_prediction(forecast, reference_duty=plan)
    _, plant = warmed_up_pair(weather)
    np.testing.assert_allclose(
        local.temperatures(plan), simulate_duty(plant, plan, per_step), atol=1e-9
    )
    # One more minute of opening in one room and step: first-order accurate.
    nudged = plan.copy()
    nudged[2, 1] += 1.0 / 30.0
    _, plant = warmed_up_pair(weather)
    simulated = simulate_duty(plant, nudged, per_step)
    change = simulated - local.temperatures(plan)
    predicted_change = local.temperatures(nudged) - local.temperatures(plan)
    assert np.abs(change).max() > 1e-3
    np.testing.assert_allclose(predicted_change, change, atol=0.02 * np.abs(change).max())


def test_linear_prediction_validation(weather):
    plant = ThermalPlant(default_building(), weather, START)
    forecast = forecast_for(plant, weather, 4, 1800.0)
    late = dataclasses.replace(forecast, time_s=forecast.time_s + 3600.0)
    with pytest.raises(ValueError, match="plant time"):
        plant.linear_prediction(late)
    with pytest.raises(ValueError, match="reference_duty"):
        plant.linear_prediction(forecast, reference_duty=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="reference_duty"):
        plant.linear_prediction(forecast, reference_duty=np.full((4, 3), 1.5))


def test_supply_override_in_prediction(weather):
    plant = ThermalPlant(quiet(default_building()), weather, START)
    forecast = forecast_for(plant, weather, 4, 1800.0)
    warm = plant.linear_prediction(forecast, supply_c=40.0)
    cool = plant.linear_prediction(forecast, supply_c=25.0)
    np.testing.assert_allclose(warm.offset_c, cool.offset_c)  # closed valves: supply irrelevant
    assert np.all(warm.gain_c[-1, 0, 0, 0] > cool.gain_c[-1, 0, 0, 0])


def test_blinds_close_in_the_warm_season_only(weather):
    b = quiet(default_building())
    no_blinds = dataclasses.replace(
        b,
        rooms=tuple(
            dataclasses.replace(
                r, windows=tuple(dataclasses.replace(w, blind_factor=1.0) for w in r.windows)
            )
            for r in b.rooms
        ),
    )
    for stamp, shaded in (("2025-07-15T00:00", True), ("2025-01-15T00:00", False)):
        start = float(np.datetime64(stamp, "s").astype(np.int64))
        gains = []
        for building in (b, no_blinds):
            plant = ThermalPlant(building, weather, start)
            steps = [plant.step(np.zeros(3, dtype=bool)) for _ in range(1440)]
            gains.append(sum(s.solar_gain_w[2] for s in steps))
        ratio = gains[0] / gains[1]
        if shaded:
            assert ratio < 0.6
        else:
            assert ratio == pytest.approx(1.0)
