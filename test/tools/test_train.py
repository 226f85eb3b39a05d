"""``buildmpc train``: fits on a simulated data set, saved models, reports, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from buildmpc_ros.bags.dataset import load_dataset_csv, save_dataset_csv
from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.models.armax import ArmaxModel
from buildmpc_ros.core.models.evaluation import open_loop_mse
from buildmpc_ros.core.models.files import load_model
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.tools.cli import main
from buildmpc_ros.tools.train import open_loop_errors, split_holdout

DAYS = 8


@pytest.fixture(scope="module")
def dataset_csv(tmp_path_factory):
    config = LoopConfig()
    result = simulate(config, BaselineController(config), parse_time("2025-01-06"), DAYS, seed=3)
    path = tmp_path_factory.mktemp("train") / "data.csv"
    save_dataset_csv(result.dataset, path)
    return path


def _one_line_error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("buildmpc: error: ")
    assert len(err.splitlines()) == 1, err
    return err


def test_armax_model_is_the_fit_on_the_training_part(dataset_csv, tmp_path, capsys):
    model_file = tmp_path / "armax.npz"
    report_file = tmp_path / "armax.json"
    argv = ["train", str(dataset_csv), "--family", "armax", "--output", str(model_file)]
    assert main([*argv, "--report", str(report_file), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "MSE 1 h" in out and "ARMAX coefficients" in out and "solar period 4" in out

    data = load_dataset_csv(dataset_csv)
    cut = int(round(len(data) * 0.8))
    model = load_model(model_file, room_names=data.room_names, step_s=data.step_s)
    # Independent reference: the same model fitted here on the first 80 % of the rows.
    reference = ArmaxModel(data.room_names, data.step_s)
    reference.fit(data.select(slice(0, cut)))
    np.testing.assert_allclose(model.theta, reference.theta, rtol=0, atol=1e-12)

    report = json.loads(report_file.read_text())
    for key in ("rows", "fit_time_s", "dof", "holdout", "coefficients", "rows_used"):
        assert key in report
    assert report["rows"] == {"total": len(data), "training": cut, "holdout": len(data) - cut}
    assert report["dof"] == 3 * 52  # (δ+1)(4+τ) per room, three rooms with neighbours
    held_out = data.select(slice(cut, None))
    holdout = report["holdout"]
    assert holdout["mse_1step_c2"] == pytest.approx(open_loop_mse(model, held_out, 1), rel=1e-12)
    assert holdout["mse_1h_c2"] == pytest.approx(open_loop_mse(model, held_out, 2), rel=1e-12)
    assert holdout["rmse_1h_c"] == pytest.approx(np.sqrt(holdout["mse_1h_c2"]))
    assert 0 < holdout["mse_1step_c2"] < holdout["mse_1h_c2"] < 1.0
    table = {(c["room"], c["input"], c["lag"]): c["value"] for c in report["coefficients"]}
    for room, name, lag, value in model.coefficient_table():
        assert table[(room, name, lag)] == pytest.approx(value, abs=1e-15)
    assert min(table.values()) >= 0  # NNLS: the paper's positivity


def test_small_forest_trains_saves_and_predicts(dataset_csv, tmp_path, capsys):
    model_file = tmp_path / "rf.npz"
    report_file = tmp_path / "rf.json"
    argv = ["train", str(dataset_csv), "--family", "rf", "--output", str(model_file)]
    argv += ["--trees", "5", "--min-samples-leaf", "40", "--horizon-max", "3", "--seed", "1"]
    assert main([*argv, "--report", str(report_file), "--no-progress"]) == 0
    capsys.readouterr()
    data = load_dataset_csv(dataset_csv)
    model = load_model(model_file)
    assert model.family == "rf" and model.n_trees == 5 and model.horizon_max == 3
    _, held_out = split_holdout(data, 0.2)
    starts = model.valid_starts(held_out, 3)
    predicted = model.predict_windows(held_out, starts, 3)
    measured = held_out.temperature_c[starts[:, None] + np.arange(1, 4)]
    assert predicted.shape == (starts.size, 3, 3)
    assert np.all(np.isfinite(predicted))
    assert np.sqrt(np.mean((predicted - measured) ** 2)) < 1.0  # °C, a sane model
    report = json.loads(report_file.read_text())
    assert report["hyperparameters"]["n_trees"] == 5
    assert report["holdout"]["mse_1h_c2"] == pytest.approx(open_loop_mse(model, held_out, 2))
    assert "coefficients" not in report


def test_holdout_zero_fits_everything_and_reports_no_validation(dataset_csv, tmp_path, capsys):
    report_file = tmp_path / "all.json"
    argv = ["train", str(dataset_csv), "--family", "armax", "--fit-method", "lstsq"]
    argv += ["--output", str(tmp_path / "all.npz"), "--holdout", "0"]
    assert main([*argv, "--report", str(report_file), "--no-progress"]) == 0
    assert "none (--holdout 0)" in capsys.readouterr().out
    report = json.loads(report_file.read_text())
    assert "holdout" not in report
    assert report["rows"]["training"] == len(load_dataset_csv(dataset_csv))


def test_open_loop_errors_average_to_open_loop_mse(dataset_csv):
    data = load_dataset_csv(dataset_csv)
    model = ArmaxModel(data.room_names, data.step_s)
    model.fit(data.select(slice(0, 250)))
    rest = data.select(slice(250, None))
    for steps in (1, 2, 4):
        error = open_loop_errors(model, rest, steps)
        assert error.shape[1:] == (steps, 3)
        assert np.mean(error**2) == pytest.approx(open_loop_mse(model, rest, steps), rel=1e-12)
        end = np.mean(error[:, -1] ** 2)
        assert end == pytest.approx(open_loop_mse(model, rest, steps, last_step_only=True))


def test_no_input_is_a_one_line_error(tmp_path, capsys):
    err = _one_line_error(capsys, ["train", "--family", "armax", "-o", str(tmp_path / "m.npz")])
    assert "no input" in err


def test_folder_that_is_not_a_bag_is_a_one_line_error(tmp_path, capsys):
    folder = tmp_path / "notabag"
    folder.mkdir()
    (folder / "notes.txt").write_text("hello")
    argv = ["train", str(folder), "--family", "armax", "-o", str(tmp_path / "m.npz")]
    assert "not a bag folder" in _one_line_error(capsys, argv)


def test_missing_input_and_mixed_inputs_are_one_line_errors(dataset_csv, tmp_path, capsys):
    out = str(tmp_path / "m.npz")
    err = _one_line_error(
        capsys, ["train", str(tmp_path / "nope.csv"), "--family", "rf", "-o", out]
    )
    assert "not found" in err
    err = _one_line_error(
        capsys, ["train", str(dataset_csv), str(tmp_path), "--family", "rf", "-o", out]
    )
    assert "either one dataset CSV" in err


def test_too_little_data_is_a_one_line_error(dataset_csv, tmp_path, capsys):
    data = load_dataset_csv(dataset_csv)
    small = tmp_path / "small.csv"
    save_dataset_csv(data.select(slice(0, 40)), small)
    argv = ["train", str(small), "--family", "armax", "-o", str(tmp_path / "m.npz")]
    err = _one_line_error(capsys, argv)
    assert "too little data" in err and "need at least 53 rows" in err
    assert not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--family", "armax", "--trees", "10"], "--trees applies to --family rf"),
        (["--family", "rf", "--delta", "2"], "--delta applies to --family armax"),
        (["--family", "armax", "--seed", "1"], "--seed applies to --family rf/picnn/ficnn"),
        (["--family", "picnn", "--stable"], "--stable applies to --family armax"),
        (["--family", "armax", "--alpha", "0.1"], "--alpha applies to --fit-method lasso"),
        (["--family", "armax", "--holdout", "1.5"], "--holdout must be in [0, 1)"),
        (["--output", "x.npz"], "--family is required"),
    ],
)
def test_bad_option_combinations_are_one_line_errors(
    dataset_csv, tmp_path, capsys, options, message
):
    argv = ["train", str(dataset_csv), *options]
    if "--output" not in options:
        argv += ["--output", str(tmp_path / "m.npz")]
    assert message in _one_line_error(capsys, argv)
