"""Data sets and models of the solver and loop sections: simulated, fitted, cached."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from buildmpc_ros.bags.dataset import load_dataset_csv, save_dataset_csv
from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.models.evaluation import make_model, open_loop_mse
from buildmpc_ros.core.models.files import save_model
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.core.types import MODE_HEATING, Dataset
from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.records import FittedModel
from buildmpc_ros.tools.bench.settings import AFFINE_HORIZON, MSE_STEPS, BenchSettings
from buildmpc_ros.tools.common import digest
from buildmpc_ros.tools.progress import SimProgress

#: Rows of history kept before an instant (more than any model's lags).
HISTORY_MARGIN = 8


@dataclass
class Prepared:
    """Files made by :func:`prepare`.

    Attributes
    ----------
    eval_file : Path
        The evaluation period's data set (CSV).
    model_files : dict family -> Path
    models : dict family -> FittedModel
        Fit time, degrees of freedom and open-loop MSE on the evaluation data.
    warmup_row : int
        Row of the untimed warm-up instant (the one before the first timed one).
    rows : list of int
        Rows of the evaluation data set that are the timed control instants.
    """

    eval_file: Path
    model_files: dict[str, Path]
    models: dict[str, FittedModel]
    warmup_row: int
    rows: list[int]


def simulated_dataset(path: Path, start: str, days: float, seed: int, log: Log) -> Dataset:
    """The hysteresis baseline's data set of ``days`` from ``start``: read from ``path`` if
    it is there, else simulated and saved there."""
    if path.is_file():
        log.info(f"data set {path} (cached)")
        return load_dataset_csv(path)
    config = LoopConfig()
    log.info(f"simulating {days:g} days of the hysteresis baseline from {start} ...")
    began = time.perf_counter()
    with SimProgress(enabled=log.progress, desc="baseline") as bar:
        result = simulate(
            config,
            BaselineController(config),
            parse_time(start),
            days,
            seed=seed,
            progress=bar.update,
        )
    save_dataset_csv(result.dataset, path)
    log.info(f"  {len(result.dataset)} rows in {time.perf_counter() - began:.1f} s -> {path}")
    return result.dataset


def control_rows(data: Dataset, horizon: int, count: int) -> tuple[int, list[int]]:
    """The warm-up row and ``count`` consecutive heating instants of a data set.

    An instant needs ``HISTORY_MARGIN`` rows of history before it, ``horizon`` rows after it
    (the perfect forecast) and heating in the step before it.

    Raises
    ------
    ValueError
        If the data set has fewer than ``count + 1`` such consecutive rows.
    """
    last = len(data) - horizon - 1
    eligible = [
        row
        for row in range(HISTORY_MARGIN, last + 1)
        if data.mode[row - 1] == MODE_HEATING
        and np.all(np.isfinite(data.temperature_c[row - HISTORY_MARGIN : row + 1]))
    ]
    for i in range(len(eligible) - count):
        run = eligible[i : i + count + 1]
        if run[-1] - run[0] == count:
            return run[0], run[1:]
    raise ValueError(
        f"the evaluation data set has no {count + 1} consecutive heating instants with "
        f"{horizon} rows of forecast; lengthen the evaluation period"
    )


def _fitted_model(
    family: str, hyper: dict, train: Dataset, evaluation: Dataset, path: Path, log: Log
) -> FittedModel:
    log.info(f"fitting {family} on {len(train)} rows ...")
    model = make_model(family, train.room_names, train.step_s, **hyper)
    report = model.fit(train)
    save_model(model, path)
    try:
        mse = open_loop_mse(model, evaluation, MSE_STEPS)
    except ValueError:
        mse = float("nan")
    log.info(f"  fitted in {report.fit_time_s:.1f} s, {report.dof} parameters")
    return FittedModel(report.fit_time_s, report.dof, len(train), mse)


def prepare(
    settings: BenchSettings, work: Path, families: Sequence[str], fresh: bool, log: Log
) -> Prepared:
    """Simulate (or reuse) the training and evaluation data sets and fit (or reuse) models."""
    work.mkdir(parents=True, exist_ok=True)
    data_key = digest([settings.train_start, settings.train_days, 0])
    eval_key = digest([settings.eval_start, settings.eval_days, 1])
    train_file = work / f"train_{data_key}.csv"
    eval_file = work / f"eval_{eval_key}.csv"
    if fresh:
        for path in (train_file, eval_file):
            path.unlink(missing_ok=True)
    train = simulated_dataset(train_file, settings.train_start, settings.train_days, 0, log)
    evaluation = simulated_dataset(eval_file, settings.eval_start, settings.eval_days, 1, log)
    model_files: dict[str, Path] = {}
    models: dict[str, FittedModel] = {}
    for family in families:
        hyper = settings.hyperparameters.get(family, {})
        key = digest([data_key, family, hyper])
        path = work / f"{family}_{key}.npz"
        info_path = work / f"{family}_{key}.json"
        if fresh:
            path.unlink(missing_ok=True)
        if path.is_file() and info_path.is_file():
            log.info(f"model {family}: {path} (cached)")
            models[family] = FittedModel.from_json(json.loads(info_path.read_text()))
        else:
            models[family] = _fitted_model(family, hyper, train, evaluation, path, log)
            info_path.write_text(json.dumps(models[family].to_json(), indent=1))
        model_files[family] = path
    horizon = max(AFFINE_HORIZON, settings.convex_horizon)
    warmup, rows = control_rows(evaluation, horizon, settings.instants)
    return Prepared(eval_file, model_files, models, warmup, rows)


__all__ = ["HISTORY_MARGIN", "Prepared", "control_rows", "prepare", "simulated_dataset"]
