"""``buildmpc study``: the quick sample-efficiency study end to end, and its building blocks."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from study_datasets import constant_dataset

from buildmpc_ros.bags.dataset import load_dataset_csv, save_dataset_csv
from buildmpc_ros.core.models.evaluation import make_model, open_loop_mse
from buildmpc_ros.tools.cli import main
from buildmpc_ros.tools.study import armax_variants, paper_models

FAMILIES = ("armax", "rf", "picnn")
VARIANTS = tuple(m.name for m in armax_variants())
SIZES = (1, 2)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The quick study with one process (families) and with two (families and variants, the
    slow Lasso variant capped at one repetition), sharing one generated data set."""
    root = tmp_path_factory.mktemp("study")
    cache = root / "cache"
    common = ["study", "--quick", "--cache-dir", str(cache), "--no-progress"]
    assert main([*common, "--jobs", "1", "--output", str(root / "one")]) == 0
    # --no-resume: the fits of the first run (same cache) must be computed again here.
    two = ["--jobs", "2", "--no-resume", "--armax-variants", "--repetitions-cap", "armax_lasso=1"]
    assert main([*common, *two, "--output", str(root / "two")]) == 0
    return root


def _rows(path):
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def test_outputs_exist_and_figures_are_png(runs):
    for name in ("families.png", "fits.csv", "summary.csv", "study.json", "report.md"):
        assert (runs / "one" / name).is_file(), name
    assert not (runs / "one" / "armax_variants.png").exists()
    for path in (runs / "one" / "families.png", runs / "two" / "armax_variants.png"):
        content = path.read_bytes()
        assert content.startswith(PNG_MAGIC) and len(content) > 10_000


def test_summary_has_every_model_and_size_with_ordered_finite_positive_numbers(runs):
    for folder, models in (("one", FAMILIES), ("two", FAMILIES + VARIANTS)):
        summary = _rows(runs / folder / "summary.csv")
        keys = {(r["model"], int(r["size_weeks"])) for r in summary}
        assert keys == {(m, s) for m in set(models) for s in SIZES}
        for row in summary:
            p16, p50, p84 = (float(row[k]) for k in ("p16_mse_c2", "median_mse_c2", "p84_mse_c2"))
            assert all(math.isfinite(v) and v > 0 for v in (p16, p50, p84)), row
            assert p16 <= p50 <= p84
            assert p50 < 1.0  # °C²: a sane 1-hour prediction error
            runs_expected = 1 if row["model"] == "armax_lasso" else 2  # capped in run "two"
            assert int(row["runs"]) == runs_expected and int(row["failed"]) == 0


def test_results_do_not_depend_on_the_number_of_processes(runs):
    one = {(r["model"], r["size_weeks"], r["repetition"]): r for r in _rows(runs / "one/fits.csv")}
    two = {(r["model"], r["size_weeks"], r["repetition"]): r for r in _rows(runs / "two/fits.csv")}
    assert set(one) <= set(two) and len(one) == len(FAMILIES) * len(SIZES) * 2
    for key, row in one.items():
        other = two[key]
        for column in row:
            if column != "fit_time_s":
                assert row[column] == other[column], (key, column)


def test_draws_are_shared_by_the_models_and_differ_between_repetitions(runs):
    fits = _rows(runs / "two" / "fits.csv")
    draws = {}
    for row in fits:
        weeks = tuple(int(w) for w in row["training_weeks"].split())
        assert len(weeks) == len(set(weeks)) == int(row["size_weeks"])
        draws.setdefault((row["size_weeks"], row["repetition"]), set()).add(weeks)
    assert all(len(v) == 1 for v in draws.values())
    seeds = {r["seed"] for r in fits if r["model"] == "rf"}
    assert len(seeds) == len(SIZES) * 2  # a seed per task


def test_one_fit_recomputed_with_the_core_gives_the_recorded_error(runs):
    """Independent reference: refit one recorded task directly and evaluate it."""
    data = load_dataset_csv(next((runs / "cache").glob("*.csv")))
    week = np.floor((data.time_s - data.time_s[0]) / (7 * 86400)).astype(int)
    models = paper_models(quick=True)
    fits = _rows(runs / "one" / "fits.csv")
    for name in ("armax", "rf"):
        row = next(r for r in fits if r["model"] == name and r["size_weeks"] == "2")
        train_weeks = [int(w) for w in row["training_weeks"].split()]
        spec = models[name]
        extra = {"seed": int(row["seed"])} if name == "rf" else {}
        model = make_model(
            spec.family, data.room_names, data.step_s, **spec.hyperparameters, **extra
        )
        model.fit(data.select(np.isin(week, train_weeks)))
        expected = open_loop_mse(model, data.select(~np.isin(week, train_weeks)), 2)
        assert float(row["mse_c2"]) == pytest.approx(expected, rel=1e-9)


def test_report_states_command_data_and_claims(runs):
    report = (runs / "two" / "report.md").read_text()
    payload = json.loads((runs / "two" / "study.json").read_text())
    assert payload["command"] in report
    assert "--armax-variants" in payload["command"] and "--quick" in payload["command"]
    assert "--repetitions-cap armax_lasso=1" in payload["command"]
    assert payload["repetitions_per_model"]["armax_lasso"] == 1
    assert payload["repetitions_per_model"]["armax_stable"] == 2
    assert payload["data"]["weeks"] == 3 and payload["data"]["days"] == 21
    assert "pvgis_tmy" in report and "2025-01-01" in report
    assert "## Compared with the paper's claims" in report
    assert "ARMAX better than RF" in report and "Positivity improves" in report
    assert "| valve, no positivity (`armax_valve_lstsq`) | " in report  # results table
    assert "| armax_valve_lstsq | 156 | 156 |" in report  # fitted parameters table
    assert len(payload["summary"]) == len(set(FAMILIES + VARIANTS)) * len(SIZES)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--sizes", "1,3"], "sizes [3] leave no validation week"),
        (["--repetitions-cap", "rf=2", "--families", "armax", "--sizes", "1"], "not in this"),
        (["--data", "missing.csv"], "dataset file not found"),
        (["--days", "30"], "--days applies to the simulated data"),
    ],
)
def test_bad_study_options_are_one_line_errors(tmp_path, capsys, options, message):
    data = tmp_path / "data.csv"
    save_dataset_csv(constant_dataset(1.7e9 + 1800.0 * np.arange(3 * 336)), data)
    argv = ["study", "--output", str(tmp_path / "o"), *options]
    if "--data" not in options:
        argv += ["--data", str(data)]
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert message in err


def test_resume_reuses_every_fit_and_adds_notes(runs, tmp_path, capsys):
    folder = tmp_path / "again"
    folder.mkdir()
    for name in ("fits.csv", "study.json"):
        (folder / name).write_bytes((runs / "one" / name).read_bytes())
    notes = tmp_path / "notes.md"
    notes.write_text("The numbers above are from a tiny data set.\n")
    argv = ["study", "--quick", "--cache-dir", str(runs / "cache"), "--no-progress"]
    argv += ["--jobs", "2", "--resume", "--notes", str(notes), "--output", str(folder)]
    assert main(argv) == 0
    assert "(12 reused)" in capsys.readouterr().out
    assert _rows(folder / "summary.csv") == _rows(runs / "one" / "summary.csv")
    report = (folder / "report.md").read_text()
    assert "## Notes\n\nThe numbers above are from a tiny data set." in report
    assert "ran 0 of them" in report
