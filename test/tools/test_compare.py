"""``buildmpc compare --quick`` end to end, and the analysis helpers against references."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.metrics import J_PER_KWH
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, Dataset
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools import compare
from buildmpc_ros.tools.cli import main

QUICK_CONTROLLERS = ["hysteresis", "hysteresis_schedule", "armax", "oracle"]


def _quick(tmp_path, name, jobs, controllers=None, days="1", extra=()):
    output = tmp_path / name
    argv = [
        "compare",
        "--quick",
        "--days",
        days,
        "--output",
        str(output),
        "--cache",
        str(tmp_path / "cache"),
        "--jobs",
        str(jobs),
        "--no-progress",
    ]
    if controllers:
        argv += ["--controllers", ",".join(controllers)]
    assert main([*argv, *extra]) == 0
    return output


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("compare")
    return folder, _quick(folder, "two_jobs", 2)


def test_quick_writes_report_figures_and_numbers(quick_run):
    _, output = quick_run
    report = (output / "report.md").read_text()
    assert "buildmpc compare --quick" in report
    # Settings quoted from the code's constants.
    assert "horizon 12 steps × 30 min = 6 h, R = 1, λ = 100" in report
    assert "within ±10 % of its energy and at most 0.5 K·h/day" in report
    assert "set point 22 °C heating, 24 °C cooling, band 1 K" in report
    for section in ("## Heating period", "## Cooling period", "## Reading", "## Fallbacks"):
        assert section in report
    figures = sorted(p.name for p in (output / "figures").glob("*.png"))
    for name in ("energy_heating.png", "energy_cooling.png", "bedroom_1_heating.png"):
        assert name in figures
    assert len(figures) == 3 + 2 * (1 + len(QUICK_CONTROLLERS))  # + summary, runs
    for figure in figures:
        assert (output / "figures" / figure).stat().st_size > 10_000
    for link in ("figures/energy_heating.png", "figures/bedroom_1_cooling.png"):
        assert link in report
    rows = list(csv.DictReader((output / "summary.csv").open()))
    assert [(r["controller"], r["period"]) for r in rows] == [
        (c, p) for p in ("heating", "cooling") for c in QUICK_CONTROLLERS
    ]


def test_quick_runs_are_physical(quick_run):
    _, output = quick_run
    results = json.loads((output / "results.json").read_text())
    runs = {(r["controller"], r["period"]): r for r in results["runs"]}
    assert set(runs) == {(c, p) for c in QUICK_CONTROLLERS for p in ("heating", "cooling")}
    for (controller, period), run in runs.items():
        for key in ("heating_kwh", "cooling_kwh", "true_heating_kwh", "true_cooling_kwh"):
            assert math.isfinite(run[key]) and run[key] >= 0.0, (controller, period, key)
        assert math.isfinite(run["violation_kh"]) and run["violation_kh"] >= 0.0
        # At any instant at most one bound is violated: the two sides add up to the total.
        sides = run["violation_below_kh"] + run["violation_above_kh"]
        assert sides == pytest.approx(run["violation_kh"], abs=1e-9)
        assert 0.0 <= run["share_in_bounds"] <= 1.0
        assert 0.0 <= run["duty_min"] <= run["duty_max"] <= 1.0
        assert run["control_steps"] == 48
        # The building's seasonal switch: heating in January, cooling in July.
        wanted = "heating" if period == "heating" else "cooling"
        other = "cooling" if period == "heating" else "heating"
        assert run["mode_rows"][wanted] >= 46 and run["mode_rows"][other] == 0
        assert run[f"{wanted}_kwh"] > 0.5 and run[f"{other}_kwh"] == 0.0
        # Meter estimate and the truly delivered energy agree up to the meter's noise.
        assert run[f"{wanted}_kwh"] == pytest.approx(run[f"true_{wanted}_kwh"], rel=0.1)
    for period in ("heating", "cooling"):
        base, oracle = runs[("hysteresis", period)], runs[("oracle", period)]
        assert oracle["solve_time_median_s"] > 0 and base["solve_time_median_s"] is None
        # The oracle sees the plant: never much worse in comfort than the baseline.
        assert oracle["violation_kh"] <= base["violation_kh"] + 1.0
        # Savings as defined: 1 - E / E_ref.
        armax = runs[("armax", period)]
        expected = 1.0 - armax[f"{period}_kwh"] / base[f"{period}_kwh"]
        assert armax["savings"]["hysteresis"] == pytest.approx(expected)
        assert armax["vs_oracle"]["energy_kwh"] == pytest.approx(
            armax[f"{period}_kwh"] - oracle[f"{period}_kwh"]
        )


def test_jobs_do_not_change_the_results(quick_run):
    folder, two_jobs = quick_run
    subset = ["hysteresis", "armax"]
    # --no-resume: fitted and run again here, not read from the first run's records.
    one_job = _quick(folder, "one_job", 1, subset, extra=["--no-resume"])
    first = json.loads((two_jobs / "results.json").read_text())
    second = json.loads((one_job / "results.json").read_text())
    assert second["training_set"]["cached"] is True
    keys = ("heating_kwh", "cooling_kwh", "true_heating_kwh", "violation_kh", "max_violation_k")
    a = {(r["controller"], r["period"]): r for r in first["runs"]}
    b = {(r["controller"], r["period"]): r for r in second["runs"]}
    for key in b:
        for name in keys:
            assert a[key][name] == b[key][name], (key, name)
        assert a[key]["rooms"] == b[key]["rooms"]
    assert first["daily"]["heating"]["armax"] == second["daily"]["heating"]["armax"]


def test_reuse_runs_reads_the_records_back_exactly(quick_run):
    folder, two_jobs = quick_run
    notes = f"{compare.NOTES_MARKER}\n\nWritten by hand.\n"
    (folder / "reused").mkdir()
    (folder / "reused" / "report.md").write_text(f"old report\n{notes}")
    reused = _quick(folder, "reused", 2, ["hysteresis", "armax"], extra=["--reuse-runs"])
    report = (reused / "report.md").read_text()
    assert report.endswith(notes) and "old report" not in report
    first = json.loads((two_jobs / "results.json").read_text())
    second = json.loads((reused / "results.json").read_text())
    assert second["wall_s"]["runs_reused"] == 4
    assert "4 of 4 runs taken from the records" in report
    a = {(r["controller"], r["period"]): r for r in first["runs"]}
    for run in second["runs"]:
        key = (run["controller"], run["period"])
        for name in ("heating_kwh", "cooling_kwh", "violation_kh", "fallback_steps"):
            assert run[name] == a[key][name], (key, name)
        assert run["rooms"] == a[key]["rooms"]


def test_bad_options_are_one_line_errors(tmp_path, capsys):
    assert main(["compare", "--controllers", "armax,pid", "--output", str(tmp_path)]) == 2
    assert "unknown controller 'pid'" in capsys.readouterr().err
    assert main(["compare", "--days", "0", "--output", str(tmp_path)]) == 2
    assert main(["compare", "--heating-start", "January", "--output", str(tmp_path)]) == 2


# -- analysis helpers against independent references -----------------------------------------


def _dataset(time_s, energy_j, ambient_c, ghi_w_m2, mode):
    rows = time_s.shape[0]
    return Dataset(
        room_names=["a", "b"],
        step_s=1800.0,
        time_s=time_s,
        temperature_c=np.full((rows, 2), 21.0),
        ambient_c=ambient_c,
        ghi_w_m2=ghi_w_m2,
        energy_j=energy_j,
        duty=np.zeros((rows, 2)),
        supply_c=np.full(rows, 30.0),
        mode=np.full(rows, mode),
    )


def test_daily_samples_sum_complete_local_days():
    # Three days at 30 min from local midnight (UTC+1 in January) plus a partial fourth.
    start = parse_time("2025-01-12T23:00:00Z")
    rows = 3 * 48 + 10
    time_s = start + 1800.0 * np.arange(rows)
    rng = np.random.default_rng(1)
    energy = rng.uniform(0, 1e6, (rows, 2))
    ambient = rng.normal(3.0, 2.0, rows)
    ghi = rng.uniform(0, 400, rows)
    data = _dataset(time_s, energy, ambient, ghi, MODE_HEATING)
    days = compare.daily_samples(data, MODE_HEATING, "Europe/Rome")
    assert days.day_start_s.tolist() == [start + d * DAY_S for d in range(3)]
    for d in range(3):
        rows_of_day = slice(48 * d, 48 * (d + 1))
        weather = slice(48 * d + 1, 48 * (d + 1) + 1)  # the step ending after the energy's
        assert days.energy_kwh["total"][d] == pytest.approx(energy[rows_of_day].sum() / J_PER_KWH)
        assert days.energy_kwh["b"][d] == pytest.approx(energy[rows_of_day, 1].sum() / J_PER_KWH)
        assert days.ambient_c[d] == pytest.approx(ambient[weather].mean())
        assert days.ghi_kwh_m2[d] == pytest.approx(ghi[weather].sum() * 0.5 / 1000.0)
    # A day with a row in another mode (the seasonal switch) is not a heating day.
    switched = _dataset(time_s, energy, ambient, ghi, MODE_HEATING)
    switched.mode[48 + 5] = MODE_COOLING
    kept = compare.daily_samples(switched, MODE_HEATING, "Europe/Rome").day_start_s
    assert kept.tolist() == [start, start + 2 * DAY_S]
    # In cooling the (negative) cooling energy counts, positive entries not at all.
    cooling = compare.daily_samples(
        _dataset(time_s, -energy, ambient, ghi, MODE_COOLING), MODE_COOLING, "Europe/Rome"
    )
    np.testing.assert_allclose(cooling.energy_kwh["total"], days.energy_kwh["total"])


def test_degree_day_analysis_recovers_known_lines():
    rng = np.random.default_rng(2)
    ambient = rng.uniform(-5.0, 12.0, 20)
    irradiation = rng.uniform(0.5, 4.0, 20)
    hdd = 18.0 - ambient
    theta_dd, theta_sol, c = 2.0, -1.5, 3.0
    base_energy = theta_dd * hdd + theta_sol * irradiation + c
    mpc_energy = 0.6 * base_energy  # 40 % less at every degree solar day
    samples = {
        "hysteresis": compare.DailySamples(
            np.arange(20.0), {"total": base_energy}, ambient, irradiation
        ),
        "armax": compare.DailySamples(np.arange(20.0), {"total": mpc_energy}, ambient, irradiation),
    }
    analysis = compare.degree_day_analysis(samples, "heating")
    fit = analysis.fit_of("hysteresis")
    assert fit.theta_dd == pytest.approx(theta_dd)
    assert fit.theta_sol == pytest.approx(theta_sol)
    assert fit.c == pytest.approx(c)
    assert fit.r2 == pytest.approx(1.0)
    assert analysis.reference == "hysteresis"
    hdsd = hdd + theta_sol / theta_dd * irradiation
    np.testing.assert_allclose(analysis.dsd["armax"], hdsd)
    line = analysis.line_of("armax")
    assert line.slope_kwh_per_dsd == pytest.approx(0.6 * theta_dd)
    assert line.intercept_kwh == pytest.approx(0.6 * c)
    for value in analysis.savings_at["armax"]["hysteresis"].values():
        assert value == pytest.approx(0.4)


def test_degree_day_analysis_against_the_training_baseline():
    rng = np.random.default_rng(3)

    def days(n, low, high, factor, noise=0.0):
        cdd_ambient = rng.uniform(low, high, n)
        irradiation = rng.uniform(3.0, 8.0, n)
        energy = factor * (1.2 * (cdd_ambient - 18.0) + 0.8 * irradiation + 1.0)
        energy = energy + noise * rng.standard_normal(n)
        return compare.DailySamples(
            np.arange(float(n)), {"total": energy}, cdd_ambient, irradiation
        )

    samples = {
        compare.BASELINE_YEAR: days(150, 19.0, 30.0, 1.0, noise=0.01),
        "hysteresis": days(13, 22.0, 27.0, 1.0),
        "armax": days(13, 22.0, 27.0, 0.7),
    }
    analysis = compare.degree_day_analysis(samples, "cooling")
    assert analysis.reference == compare.BASELINE_YEAR
    year = analysis.fit_of(compare.BASELINE_YEAR)
    assert year.theta_dd == pytest.approx(1.2, rel=1e-2)
    assert year.solar_ratio == pytest.approx(0.8 / 1.2, rel=1e-2)
    # The same controller as the reference: no saving; 0.7 x the energy: 30 % at any DSD.
    assert analysis.own_days_saving["hysteresis"] == pytest.approx(0.0, abs=2e-3)
    assert analysis.own_days_saving["armax"] == pytest.approx(0.3, abs=2e-3)
    assert analysis.year_saving["armax"] == pytest.approx(0.3, abs=2e-3)
    # The ratio of the noisy reference fit is not exactly that of the runs' exact lines.
    for value in analysis.savings_at["armax"]["hysteresis"].values():
        assert value == pytest.approx(0.3, abs=1e-4)


def test_degree_day_analysis_reports_too_few_days():
    one_day = compare.DailySamples(np.zeros(1), {"total": np.ones(1)}, np.zeros(1), np.ones(1))
    samples = {"hysteresis": one_day}
    analysis = compare.degree_day_analysis(samples, "cooling")
    assert analysis.fit_of("hysteresis") is None
    assert "error" in analysis.to_json()["fits"]["hysteresis"]
    assert analysis.reference is None


def test_training_key_changes_with_its_parameters():
    config = LoopConfig()
    base = compare.CompareOptions()
    keys = {
        compare.training_key(config, base),
        compare.training_key(config, compare.CompareOptions(seed=1)),
        compare.training_key(config, compare.CompareOptions(train_days=300.0)),
        compare.training_key(config, compare.CompareOptions(quick=True, train_days=4.0)),
        compare.training_key(LoopConfig(horizon_steps=14), base),
    }
    assert len(keys) == 5
    # The held-out cut splits the training year around the two evaluation periods.
    assert compare.training_key(config, base).startswith("baseline_2024-01-01_9.95833d+2024-02-12_")
