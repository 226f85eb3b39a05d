"""Tests of the instant-keyed caches: a loop moving forward keeps them small, and values stay
exact whatever was dropped."""

from __future__ import annotations

import numpy as np
from pvlib import solarposition

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.models import features
from buildmpc_ros.core.models.features import Site, vertical_irradiance_at
from buildmpc_ros.core.mpc import policy
from buildmpc_ros.core.mpc.policy import comfort_problem
from buildmpc_ros.core.time_cache import KEEP_BEHIND_S, make_room
from buildmpc_ros.core.types import MODE_HEATING
from buildmpc_ros.core.units import DAY_S

START_S = 1.7e9


def test_make_room_drops_what_lies_behind_and_clears_above_the_limit():
    cache = {START_S + 3600.0 * k: k for k in range(100)}
    now = START_S + 3600.0 * 60
    assert not make_room(cache, now, 10, 1000)
    assert min(cache) == now - KEEP_BEHIND_S and max(cache) == START_S + 3600.0 * 99
    assert make_room(cache, now, 1000, 1000)
    assert cache == {}


def test_the_elevation_cache_stays_small_and_exact_over_a_year(monkeypatch):
    site = Site(40.0, -3.0, 600.0)
    features._ELEVATION.pop(site, None)
    sizes = []
    for day in range(0, 365, 5):
        mid = START_S + day * DAY_S + 1800.0 * (np.arange(30) + 0.5)
        vertical_irradiance_at(mid, np.full(30, 400.0), site)
        sizes.append(len(features._ELEVATION[site]))
    assert max(sizes) < 3 * DAY_S / 1800.0 + features._AHEAD_MAX
    # Emptied in the middle of a query (a tiny limit): every value still the SPA's own.
    monkeypatch.setattr(features, "_ELEVATION_MAX", 40)
    mid = START_S + 1800.0 * (np.arange(30) + 0.5)
    vertical_irradiance_at(mid[:20], np.full(20, 400.0), site)
    result = vertical_irradiance_at(mid, np.full(30, 400.0), site)
    position = solarposition.get_solarposition(
        np.array(mid, dtype="datetime64[s]"),
        site.latitude_deg,
        site.longitude_deg,
        altitude=site.altitude_m,
    )
    beta = np.radians(position["apparent_elevation"].to_numpy())
    high = beta > np.radians(10)
    reference = np.minimum(np.cos(beta) / np.sin(beta) * 400.0, 1000.0)
    np.testing.assert_allclose(result[high], reference[high], rtol=1e-9)
    features.clear_elevation_cache()
    assert features._ELEVATION == {}


def test_the_comfort_bounds_cache_stays_small_over_a_year():
    config = LoopConfig()
    policy._BOUNDS.clear()  # other tests' instants, ahead of these, would stay
    first = comfort_problem(config, START_S, MODE_HEATING)
    for step in range(0, 17520, 7):
        comfort_problem(config, START_S + config.step_s * step, MODE_HEATING)
    cache = policy._BOUNDS[(config.comfort, MODE_HEATING)]
    assert len(cache) < 4 * DAY_S / config.step_s
    policy._BOUNDS.clear()
    again = comfort_problem(config, START_S, MODE_HEATING)
    np.testing.assert_array_equal(again.lower_c, first.lower_c)
    np.testing.assert_array_equal(again.upper_c, first.upper_c)
