"""The study's typed results: fits and summaries, their CSV and JSON forms."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from buildmpc_ros.tools.study.models import paper_models
from buildmpc_ros.tools.study.results import (
    PERCENTILES,
    FitRecord,
    SizeSummary,
    StudyResult,
    StudyTiming,
    band_text,
    summarise,
    throughput,
    write_csv,
)

SUMMARY_KEYS = [
    "model",
    "size_weeks",
    "runs",
    "failed",
    "median_mse_c2",
    "p16_mse_c2",
    "p84_mse_c2",
    "median_mse_end_c2",
]


def _fit(model="armax", size=1, repetition=0, mse=0.01, error=""):
    record = FitRecord(model, size, repetition, "0", seed=None if model == "armax" else 7)
    if error:
        record.error = error
        record.mse_c2_per_room = {"a": math.nan, "b": math.nan}
        return record
    record.mse_c2, record.mse_end_c2 = mse, 2 * mse
    record.mse_c2_per_room = {"a": mse, "b": mse / 2}
    record.dof, record.fit_time_s, record.windows = 10, 0.5, 100
    return record


def test_fits_csv_keeps_the_column_order_and_reads_back_the_same_records(tmp_path):
    fits = [_fit(), _fit("rf", error="too few rows"), _fit("rf", repetition=1, mse=0.03)]
    path = write_csv(tmp_path / "fits.csv", [f.csv_row() for f in fits])
    with path.open(newline="") as handle:
        reader = csv.DictReader(handle)
        rows = list(reader)
    assert reader.fieldnames == [
        "model", "size_weeks", "repetition", "training_weeks", "seed", "error", "mse_c2",
        "mse_end_c2", "mse_c2[a]", "mse_c2[b]", "dof", "warnings", "fit_time_s", "windows",
    ]  # fmt: skip
    assert rows[1]["error"] == "too few rows" and rows[1]["windows"] == ""
    assert rows[0]["seed"] == "" and rows[2]["seed"] == "7"
    back = [FitRecord.from_csv_row(row) for row in rows]
    assert [b.key for b in back] == [f.key for f in fits]
    assert back[0] == fits[0] and back[2] == fits[2]
    assert back[1].failed and math.isnan(back[1].mse_c2) and back[1].windows is None


def test_a_failed_first_fit_puts_its_columns_first_as_before():
    row = _fit(error="solver gave up").csv_row()
    assert list(row)[6:] == ["mse_c2", "mse_end_c2", "dof", "fit_time_s", "mse_c2[a]", "mse_c2[b]"]


def test_summary_percentiles_failures_and_json():
    values = [0.01, 0.02, 0.04, 0.08]
    fits = [_fit(repetition=i, mse=v) for i, v in enumerate(values)]
    fits.append(_fit(repetition=9, error="bad"))
    model = paper_models(quick=True)["armax"]
    (entry,) = summarise(fits, [model], [1])
    p16, p50, p84 = np.percentile(values, PERCENTILES)
    assert (entry.runs, entry.failed) == (5, 1)
    assert entry.median_mse_c2 == pytest.approx(p50)
    assert entry.band_c2 == pytest.approx(p84 - p16)
    assert entry.median_mse_end_c2 == pytest.approx(2 * np.median(values))
    assert list(entry.to_json()) == SUMMARY_KEYS
    (empty,) = summarise([_fit(error="bad")], [model], [1])
    assert empty.to_json()["median_mse_c2"] is None and math.isnan(empty.csv_row()["p16_mse_c2"])


def test_study_json_has_the_keys_of_study_json():
    models = list(paper_models(quick=True).values())[:2]
    entry = SizeSummary("armax", 1, 2, 0, 0.01, 0.009, 0.011, 0.02)
    result = StudyResult(
        command="buildmpc study",
        data={"kind": "file", "file": "d.csv"},
        repetitions=2,
        repetitions_per_model={"armax": 2, "rf": 2},
        sizes_weeks=[1],
        prediction_steps=2,
        models=models,
        timing=StudyTiming(wall_s=1.0, fits=4, fits_run=4, wall_total_s=1.0),
        jobs=1,
        summary=[entry],
    )
    payload = result.to_json()
    assert list(payload) == [
        "command", "data", "repetitions", "repetitions_per_model", "sizes_weeks",
        "prediction_steps", "models", "wall_time_s", "wall_time_total_s", "fits", "fits_run",
        "jobs", "engine", "summary", "throughput",
    ]  # fmt: skip
    assert payload["models"]["armax"] == {
        "label": models[0].label,
        "family": "armax",
        "hyperparameters": {"delta": 3, "tau": 9, "actuator": "energy", "fit_method": "nnls"},
    }
    assert payload["summary"] == [entry.to_json()]


def test_throughput_and_projection_follow_the_measured_walls():
    models = list(paper_models(quick=True).values())[:2]  # armax, rf
    fits = [_fit(size=s) for s in (1, 1, 2)] + [_fit("rf", size=s) for s in (1, 2)]
    walls_s = [1.0, 3.0, 4.0, 30.0, 90.0]
    armax, rf, both = throughput(fits, walls_s, models, [1, 2], repetitions=100)
    assert armax.fits == 3 and armax.mean_fit_wall_s == pytest.approx(8.0 / 3)
    assert armax.fits_per_min_per_worker == pytest.approx(60 / (8.0 / 3))
    # 100 repetitions x (mean 2 s at size 1 + 4 s at size 2) = 600 fit-seconds
    assert armax.work_s == pytest.approx(600.0)
    assert armax.projected_wall_s[2] == pytest.approx(300.0)
    assert armax.projected_wall_s[64] == pytest.approx(600.0 / 64)
    assert rf.work_s == pytest.approx(12000.0)
    # never less than the longest fit
    assert rf.projected_wall_s[64] == pytest.approx(max(12000.0 / 64, 90.0))
    assert both.model == "all" and both.fits == 5
    assert both.projected_wall_s[16] == pytest.approx(12600.0 / 16)
    assert list(both.to_json()["projected_wall_s"]) == ["2", "16", "64"]
    assert armax.basis == "wall" and math.isnan(armax.mean_fit_cpu_s)
    # With every fit's CPU time, the projection uses it (a core of its own per worker).
    cpu_s = [w / 2 for w in walls_s]
    armax, *_ = throughput(fits, walls_s, models, [1, 2], repetitions=100, cpu_s=cpu_s)
    assert armax.basis == "cpu" and armax.mean_fit_cpu_s == pytest.approx(4.0 / 3)
    assert armax.mean_fit_wall_s == pytest.approx(8.0 / 3)
    assert armax.projected_wall_s[2] == pytest.approx(150.0)


def test_band_text_quotes_the_percentiles():
    assert band_text() == f"{PERCENTILES[0]:g}-{PERCENTILES[-1]:g} %" == "16-84 %"
