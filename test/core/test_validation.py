"""Tests of the BESTEST runner: case files, ideal thermostat, metrics, reference table."""

import numpy as np
import pytest
import yaml

from buildmpc_ros.core import validation
from buildmpc_ros.core.weather import load_weather


@pytest.fixture(scope="module")
def weather():
    return load_weather(validation.load_case("600").weather_file)


@pytest.fixture(scope="module")
def results(weather):
    return {
        name: validation.run_case(validation.load_case(name), weather)
        for name in validation.DEFAULT_CASES
    }


def test_reference_table_has_the_six_programs():
    refs = validation.load_references()
    assert len(refs) == 14
    ref = refs[("600", "annual_heating")]
    assert set(ref.programs) == set(validation.PROGRAMS)
    assert (ref.low, ref.high) == (3.99275, 4.50355)
    assert ref.mean == pytest.approx(4.21328, abs=1e-5)
    assert validation.outside_range(4.0, ref) == 0.0
    assert validation.outside_range(4.6, ref) == pytest.approx(4.6 - 4.50355)
    assert validation.outside_range(3.9, ref) == pytest.approx(3.9 - 3.99275)


def test_ideal_thermostat_holds_the_band(results):
    r = results["600"]
    # Hourly means of a zone held at the end of every 10-minute step between 20 and 27 °C.
    assert r.zone_c.min() > 19.5 and r.zone_c.max() < 27.5
    # Never heating and cooling in the same hour, both used over the year.
    assert not np.any((r.heating_w > 0) & (r.cooling_w > 0))
    assert r.heating_w.sum() > 0 and r.cooling_w.sum() > 0


def test_results_are_plausible_against_the_programs(results):
    # Not a pass/fail band (the report says how far each figure is): within 35 % of the
    # programs' mean (900 heating is the farthest, +31 %), and the orderings the programs
    # agree on.
    refs = validation.load_references()
    for name, r in results.items():
        for metric, value in r.metrics.items():
            mean = refs[(name, metric)].mean
            if metric.startswith("min_zone"):
                assert abs(value - mean) < 3.0, (name, metric)
            else:
                assert value == pytest.approx(mean, rel=0.35), (name, metric)
    light, heavy = results["600"].metrics, results["900"].metrics
    assert heavy["annual_heating"] < 0.6 * light["annual_heating"]
    assert heavy["annual_sensible_cooling"] < 0.5 * light["annual_sensible_cooling"]
    swing = {n: np.ptp(results[n].zone_c) for n in ("600FF", "900FF")}
    assert swing["900FF"] < 0.7 * swing["600FF"]
    # The 600 peak cooling hour is on 22 January around midday (all six programs).
    hour = int(np.argmax(results["600"].cooling_w))
    assert hour // 24 == 21 and 11 <= hour % 24 <= 15


def test_a_new_case_is_a_data_file(tmp_path, weather, results):
    document = yaml.safe_load((validation.data_dir() / "600.yaml").read_text())
    document["case"]["name"] = "my_600ff"
    document["case"]["thermostat"] = "none"
    document["case"]["weather_file"] = str(validation.load_case("600").weather_file)
    path = tmp_path / "my_600ff.yaml"
    path.write_text(yaml.safe_dump(document))
    case = validation.load_case(str(path))
    assert case.name == "my_600ff" and case.thermostat == "none"
    assert validation.run_case(case, weather).metrics == results["600FF"].metrics


@pytest.mark.parametrize(
    "text, message",
    [
        ("case: {name: x}\n", "needs a 'case' and a 'building' section"),
        ("case: [\n", "not valid YAML"),
        ("case: {thermostat: sometimes}\nbuilding: {}\n", "building:"),
    ],
)
def test_bad_case_files(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        validation.load_case(str(path))
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="no BESTEST case 'nine'"):
        validation.load_case("nine")
