"""--weather FILE on the simulating commands, and the held-out evaluation of compare."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.units import HOUR_S
from buildmpc_ros.core.weather import typical_year_phase
from buildmpc_ros.tools import cli, compare
from buildmpc_ros.tools.weather_option import check_same_site, read_weather

EPW = "725650TYCST.epw"


def _packaged(name: str) -> Path:
    return Path(str(resources.files("buildmpc_ros").joinpath("data", "weather", name)))


@pytest.fixture
def broken(tmp_path) -> Path:
    path = tmp_path / "broken.epw"
    path.write_text("LOCATION,Nowhere,,,,,not-a-number,8,1,250\n1,2,3\n")
    return path


@pytest.mark.parametrize(
    "command",
    [
        ["run", "--days", "1"],
        ["study", "--quick"],
        ["compare", "--quick"],
        ["faults", "--quick"],
        ["soak", "--days", "1"],
        ["validate"],
    ],
)
def test_a_bad_weather_file_is_one_line_and_exit_2(command, broken, tmp_path, capsys):
    out = ["--output", str(tmp_path / "out")]
    code = cli.main([*command, *out, "--weather", str(broken)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "broken.epw" in err


def test_compare_train_weather_bad_file_is_one_line(broken, tmp_path, capsys):
    code = cli.main(
        ["compare", "--quick", "--output", str(tmp_path), "--train-weather", str(broken)]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--train-weather" in err


def test_weather_sets_the_building_site_from_the_file():
    choice = read_weather(_packaged(EPW))
    config = choice.apply(LoopConfig())
    series = config.weather()
    assert config.building.weather_file == choice.path
    assert config.building.latitude_deg == pytest.approx(series.latitude_deg)
    assert config.building.longitude_deg == pytest.approx(series.longitude_deg)
    assert abs(config.building.latitude_deg - LoopConfig().building.latitude_deg) > 1.0
    assert read_weather(None).apply(LoopConfig()) == LoopConfig()


def test_train_weather_of_another_site_is_refused():
    with pytest.raises(ValueError, match="not the site") as error:
        check_same_site(read_weather(None), read_weather(_packaged(EPW)), "--train-weather")
    assert "\n" not in str(error.value)


def test_run_refuses_a_model_of_another_site_in_one_line(tmp_path, capsys):
    model = Path(__file__).parents[2] / "bags" / "models" / "armax_apartment_year.npz"
    command = ["run", "--days", "1", "--controller", "mpc", "--model", str(model)]
    code = cli.main([*command, "--output", str(tmp_path / "run"), "--weather", str(_packaged(EPW))])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert "train a model on this site's data" in err


def test_cache_keys_change_with_the_weather_file(tmp_path):
    epw = read_weather(_packaged(EPW))
    copy = tmp_path / "edited.epw"
    copy.write_bytes(_packaged(EPW).read_bytes().replace(b"COMMENTS 1,", b"COMMENTS 1,edited ", 1))
    edited = read_weather(copy)
    options = compare.CompareOptions()
    config = LoopConfig()
    keys = {compare.training_key(config, options, w) for w in (None, epw, edited)}
    assert len(keys) == 3
    task = compare.RunTask("hysteresis", "heating", 0.0, 1.0, 1, None)
    assert len({compare.run_key(config, task, w) for w in (None, epw, edited)}) == 3


def _rows(start_s: float, days: float, step_s: float) -> np.ndarray:
    return start_s + step_s * np.arange(1, int(round(days * 86400.0 / step_s)) + 1)


def _hours(rows: np.ndarray, step_s: float) -> set[int]:
    """Typical-year hours a row's weather (the mean over the step ending at it) is read from."""
    hours = set()
    for edge in (rows - step_s, rows):
        phase = typical_year_phase(edge) / HOUR_S
        hours |= set(np.floor(phase).astype(int)) | set(np.ceil(phase).astype(int) % 8760)
    return hours


@pytest.mark.parametrize("quick", [False, True])
def test_training_and_evaluation_share_no_instant_and_no_weather_hour(quick):
    options = compare.CompareOptions(
        quick=quick, train_days=4.0 if quick else 365.0, days=1.0 if quick else 28.0
    )
    step_s = LoopConfig().step_s
    train = np.concatenate([_rows(s, d, step_s) for s, d in options.training_chunks()])
    evaluation = np.concatenate(
        [_rows(options.period_start_s(p), options.days, step_s) for p in compare.PERIODS]
    )
    assert not set(train) & set(evaluation)
    assert not _hours(train, step_s) & _hours(evaluation, step_s)
    covered = sum(d for _, d in options.training_chunks())
    # The cut removes the two periods and their margins, not much more.
    if not quick:
        assert 365.0 - 2 * (28.0 + 4 * compare.HOLDOUT_MARGIN_DAYS) - 1.0 < covered < 365.0 - 56.0


def test_the_training_set_leaves_out_the_evaluation_weather(tmp_path):
    options = compare.CompareOptions(quick=True, train_days=1.5, days=1.0, cache=tmp_path)
    data, training = compare.training_dataset(LoopConfig(), options, log=lambda _: None)
    step_s = data.step_s
    evaluation = np.concatenate(
        [_rows(options.period_start_s(p), options.days, step_s) for p in compare.PERIODS]
    )
    assert not _hours(data.time_s, step_s) & _hours(evaluation, step_s)
    # The warm-up rows are dropped: each chunk's first row is its start (+ a step at most).
    starts = [s for s, _ in options.training_chunks()]
    for start in starts:
        first = data.time_s[data.time_s >= start - 1e-6][0]
        assert first - start <= step_s + 1e-6
    assert data.time_s.min() >= min(starts) - 1e-6
    assert training.rows == len(data)
