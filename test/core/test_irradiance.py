"""Tests of the plane-of-array irradiance, glazing angle dependence and blinds."""

import dataclasses
from importlib import resources

import numpy as np
import pytest

from buildmpc_ros.core import irradiance
from buildmpc_ros.core.building import Surface, Window
from buildmpc_ros.core.solar import sun_position, window_gain_w
from buildmpc_ros.core.weather import default_weather, load_weather

EPW = resources.files("buildmpc_ros").joinpath("data", "weather", "725650TYCST.epw")


@pytest.fixture(scope="module")
def denver():
    return load_weather(EPW)


@pytest.fixture(scope="module")
def denver_sky(denver):
    return irradiance.sky_state(denver)


def bestest_window(**changes) -> Window:
    window = Window(12.0, 180.0, 2.9, 0.76, 0.70, panes=2, name="south")
    return dataclasses.replace(window, **changes)


def test_glazing_iam_shape():
    iam = irradiance.glazing_iam(np.array([0.0, 30.0, 60.0, 75.0, 89.9, 95.0]), panes=2)
    assert iam[0] == pytest.approx(1.0)
    assert np.all(np.diff(iam[:5]) < 0) and iam[-1] == 0.0
    # Two panes lose more at grazing incidence than one.
    assert irradiance.glazing_iam(60.0, 2) < irradiance.glazing_iam(60.0, 1) < 1.0
    sky, ground = irradiance.diffuse_iam(90.0, 2)
    assert 0.7 < sky < 1.0 and ground == pytest.approx(sky)  # a vertical pane: symmetric
    sky, ground = irradiance.diffuse_iam(30.0, 2)
    assert ground < sky


def test_horizontal_plane_receives_the_global_horizontal(denver, denver_sky):
    # Table B8-13 of ASHRAE 140-2020: annual horizontal incident 1663-1670 kWh/m².
    roof = Surface("roof", 1.0, 180.0, 0.0, "outside", "roof")
    total = irradiance.surface_irradiance(roof, denver_sky, 0.2).sum() / 1e3
    assert 1655.0 < total < 1675.0


def test_bestest_south_window_transmission(denver, denver_sky):
    # Table B8-11: annual transmissivity (transmitted / incident) of the unshaded south
    # window 0.587-0.627 over the six example programs.
    season = np.zeros(denver.time_s.size, dtype=bool)
    gains = irradiance.window_solar(bestest_window(), denver_sky, 0.2, season)
    incident = gains.incident_w_m2.sum() * 12.0
    transmitted = (gains.beam_w + gains.diffuse_w).sum()
    assert 0.58 < transmitted / incident < 0.63
    # Nothing after dark, nothing negative.
    assert np.all(gains.beam_w >= 0) and np.all(gains.diffuse_w >= 0)
    night = denver_sky.zenith_deg > 95.0
    assert np.all(gains.beam_w[night] == 0.0) and np.all(gains.diffuse_w[night] == 0.0)


def test_blind_rule_closes_above_the_threshold_in_the_warm_season(denver_sky):
    n = denver_sky.zenith_deg.size
    window = bestest_window(blind_factor=0.25, blind_close_above_w_m2=200.0)
    open_ = irradiance.window_solar(window, denver_sky, 0.2, np.zeros(n, dtype=bool))
    warm = irradiance.window_solar(window, denver_sky, 0.2, np.ones(n, dtype=bool))
    bright = open_.incident_w_m2 > 200.0
    assert np.array_equal(warm.closed, bright) and not open_.closed.any()
    np.testing.assert_allclose(warm.beam_w[bright], 0.25 * open_.beam_w[bright])
    np.testing.assert_array_equal(warm.beam_w[~bright], open_.beam_w[~bright])


def test_decomposition_where_a_file_has_only_ghi():
    pvgis = default_weather()
    ghi_only = dataclasses.replace(pvgis, dni_w_m2=None, dhi_w_m2=None)
    with_components = irradiance.sky_state(pvgis)
    decomposed = irradiance.sky_state(ghi_only)
    # Erbs recovers the file's annual beam and diffuse to within some per cent.
    assert decomposed.dni_w_m2.sum() == pytest.approx(with_components.dni_w_m2.sum(), rel=0.2)
    assert decomposed.dhi_w_m2.sum() == pytest.approx(with_components.dhi_w_m2.sum(), rel=0.2)


def test_the_papers_feature_differs_from_the_physics_by_season():
    # The paper's regression feature A g cos(α - orientation) cot(β) GHI against the
    # Perez plane-of-array irradiance on a south-east window (the comparison):
    # too high in winter, too low in summer.
    w = default_weather()
    sky = irradiance.sky_state(w)
    window = Window(1.0, 135.0, 1.0, 1.0, 1.0, panes=1)
    beam, diffuse, ground, _ = irradiance.plane_irradiance(sky, 90.0, 135.0, 0.2)
    poa = beam + diffuse + ground
    elevation, azimuth = sun_position(w.irradiance_time_s, 45.0, 8.0, 250.0)
    feature = window_gain_w(1.0, window.orientation_deg, 1.0, w.ghi_w_m2, elevation, azimuth)
    month = ((w.irradiance_time_s - w.irradiance_time_s[0]) // (30.4 * 86400)).astype(int)
    ratio = {m: feature[month == m].sum() / poa[month == m].sum() for m in (0, 6)}
    assert ratio[0] > 1.1 and ratio[6] < 0.9
