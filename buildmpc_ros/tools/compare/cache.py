"""The cache of ``buildmpc compare``: keys of the cached artefacts, the training set, run records.

Each artefact is keyed by a digest of what it depends on (:func:`buildmpc_ros.tools.common.digest`:
SHA-256 of canonical JSON, 12 hex digits). Everything is plain data (CSV, JSON, the model
files' own format): nothing read from the cache can execute code.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_NAMES, MODE_OFF, Dataset
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools.common import code_digest, digest
from buildmpc_ros.tools.compare.options import WARMUP_DAYS, CompareOptions, mpc_settings
from buildmpc_ros.tools.weather_option import WeatherChoice

if TYPE_CHECKING:
    from buildmpc_ros.tools.compare.runs import RunTask


@dataclass
class RunOutput:
    """What one closed-loop run returns (from a worker process), and what its record holds.

    Attributes
    ----------
    controller, period : str
    dataset : Dataset
        The run's rows (K of them).
    duty_commanded : (K, R) array
        Duty the controller commanded, 0..1.
    decisions : list of dict
        One entry per control step (solve time, fallback and its reason).
    true_energy_j : (K, R) array
        Hydronic energy the plant really delivered per row, J.
    wall_s : float
        Wall time of the run, s.
    """

    controller: str
    period: str
    dataset: Dataset
    duty_commanded: np.ndarray
    decisions: list[dict]
    true_energy_j: np.ndarray
    wall_s: float


@dataclass(frozen=True)
class TrainingSet:
    """Where the training set came from.

    Attributes
    ----------
    path : str
        Its CSV in the cache.
    cached : bool
        Read from the cache (not simulated by this run).
    wall_s : float
        Time to simulate or read it, s.
    rows : int
        Its rows (control steps).
    mode_rows : dict of str to int
        Its rows per heat-meter mode, by mode name.
    """

    path: str
    cached: bool
    wall_s: float
    rows: int
    mode_rows: dict[str, int]

    @classmethod
    def of(cls, data: Dataset, path: Path, cached: bool, wall_s: float) -> TrainingSet:
        return cls(str(path), cached, wall_s, len(data), mode_counts(data))

    def to_json(self) -> dict:
        """The ``training_set`` entry of ``results.json`` (the file's name, not its path)."""
        return {
            "cached": self.cached,
            "wall_s": self.wall_s,
            "rows": self.rows,
            "mode_rows": self.mode_rows,
            "file": Path(self.path).name,
        }


def mode_counts(data: Dataset) -> dict[str, int]:
    """Rows per mode of the heat meter, by mode name."""
    return {
        MODE_NAMES[m]: int(np.sum(data.mode == m)) for m in (MODE_OFF, MODE_HEATING, MODE_COOLING)
    }


# ------------------------------------------------------------------------------ training set
def training_key(
    config: LoopConfig, options: CompareOptions, weather: WeatherChoice | None = None
) -> str:
    """File stem of the cached training set: its parameters, readable, and a digest of them,
    of the building configuration and of the weather file's bytes."""
    chunks = options.training_chunks()
    key = digest(
        {
            "config": config.to_dict(),
            "chunks": chunks,
            "warmup_days": WARMUP_DAYS,
            "seed": options.seed,
            "controller": "hysteresis",
            "code": code_digest(),
            **_weather_key(weather),
        }
    )
    parts = "+".join(f"{format_time(start)[:10]}_{days:g}d" for start, days in chunks)
    return f"baseline_{parts}_seed{options.seed}_{key}"


def training_dataset(
    config: LoopConfig,
    options: CompareOptions,
    log: Callable[[str], None] = print,
    weather: WeatherChoice | None = None,
) -> tuple[Dataset, TrainingSet]:
    """The training set: the hysteresis baseline's runs, from the cache when there.

    Each chunk of :meth:`CompareOptions.training_chunks` is simulated from
    :data:`WARMUP_DAYS` before its start and the warm-up rows are dropped; the rows after
    each gap have no history, so the models' windows (``window_starts``) do not start there.

    Parameters
    ----------
    config : LoopConfig
        The training runs' configuration (its building's weather file and site).
    weather : WeatherChoice, optional
        The weather file of ``config`` (its digest keys the cache); None: the packaged year.

    Returns
    -------
    Dataset
        The chunks' rows in time order, with a gap between chunks.
    TrainingSet
        Its file, whether it was cached, and the time it took.
    """
    from buildmpc_ros.bags.dataset import load_dataset_csv, save_dataset_csv
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.simulation import simulate
    from buildmpc_ros.tools.weather_option import read_weather

    weather = weather if weather is not None else read_weather(None)
    path = options.cache / "datasets" / f"{training_key(config, options, weather)}.csv"
    started = time.perf_counter()
    if path.is_file():
        data = load_dataset_csv(path)
        log(f"training set  {path} (cached, {len(data)} rows)")
        return data, TrainingSet.of(data, path, True, time.perf_counter() - started)
    parts = []
    series = config.weather()
    for start_s, days in options.training_chunks():
        log(f"training set  simulating the baseline for {days:g} days from {format_time(start_s)}")
        warmup_s = WARMUP_DAYS * DAY_S
        result = simulate(
            config,
            BaselineController(config),
            start_s - warmup_s,
            days + WARMUP_DAYS,
            options.seed,
            weather=series,
        )
        rows = result.dataset.time_s >= start_s - 1e-6
        parts.append(result.dataset.select(np.flatnonzero(rows)))
    data = concatenate(parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    save_dataset_csv(data, partial)
    os.replace(partial, path)
    wall = time.perf_counter() - started
    log(f"training set  {path} ({len(data)} rows, {wall:.0f} s)")
    return data, TrainingSet.of(data, path, False, wall)


def concatenate(parts: Sequence[Dataset]) -> Dataset:
    """Rows of several data sets of the same rooms and step, in time order (gaps kept)."""
    if not parts:
        raise ValueError("need at least one data set")
    first = parts[0]
    for part in parts[1:]:
        if part.room_names != first.room_names or part.step_s != first.step_s:
            raise ValueError("data sets to concatenate must share rooms and step")
    if len(parts) == 1:
        return first
    columns = ("time_s", "temperature_c", "ambient_c", "ghi_w_m2")
    columns += ("energy_j", "duty", "supply_c", "mode")
    merged = {name: np.concatenate([getattr(p, name) for p in parts]) for name in columns}
    if np.any(np.diff(merged["time_s"]) <= 0):
        raise ValueError("data sets to concatenate must follow each other in time")
    return replace(first, **merged)


# ----------------------------------------------------------------------------------- models
def model_path(cache: Path, family: str, dataset_path: str, hyperparameters: dict) -> Path:
    """The cached model file of ``family`` fitted on the training set at ``dataset_path``:
    keyed by the training set's digest and a digest of the hyperparameters."""
    data_key = Path(dataset_path).stem.rsplit("_", 1)[-1]
    key = digest({"hyperparameters": hyperparameters, "code": code_digest()})
    return cache / "models" / f"{family}_{data_key}_{key}.npz"


# -------------------------------------------------------------------------------------- runs
def _weather_key(weather: WeatherChoice | None) -> dict[str, str]:
    """The weather's part of a cache key: nothing for the packaged year (the keys of earlier
    caches stay valid), the file's digest for a ``--weather`` file."""
    return weather.key() if weather is not None and weather.sha256 else {}


def run_key(config: LoopConfig, task: RunTask, weather: WeatherChoice | None = None) -> str:
    """File stem of a run's record: controller, period and a digest of everything the run
    depends on (configuration, period, seed, MPC settings, the model file's and the weather
    file's bytes)."""
    model = None
    if task.model_path is not None:
        model = hashlib.sha256(Path(task.model_path).read_bytes()).hexdigest()
    key = digest(
        {
            "config": config.to_dict(),
            "controller": task.controller,
            "start_s": task.start_s,
            "days": task.days,
            "seed": task.seed,
            "model": model,
            "mpc": repr(mpc_settings()),
            "code": code_digest(),
            **_weather_key(weather),
        }
    )
    return f"{task.controller}_{task.period}_{format_time(task.start_s)[:10]}_{task.days:g}d_{key}"


def has_record(task: RunTask) -> bool:
    """Whether the cache holds the record of ``task`` (both of its files)."""
    stem = Path(task.record_path)
    return stem.with_suffix(".csv").is_file() and stem.with_suffix(".json").is_file()


def save_run(output: RunOutput, stem: Path) -> None:
    """Write a run's record: its data set (CSV) and the rest (JSON), beside each other."""
    from buildmpc_ros.bags.dataset import save_dataset_csv

    stem.parent.mkdir(parents=True, exist_ok=True)
    partial = stem.with_name(f".{stem.name}.{os.getpid()}.tmp")
    save_dataset_csv(output.dataset, partial)
    os.replace(partial, stem.with_suffix(".csv"))
    record = {
        "controller": output.controller,
        "period": output.period,
        "duty_commanded": np.asarray(output.duty_commanded, dtype=float).tolist(),
        "decisions": output.decisions,
        "true_energy_j": output.true_energy_j.tolist(),
        "wall_s": output.wall_s,
    }
    partial.write_text(json.dumps(record))
    os.replace(partial, stem.with_suffix(".json"))


def load_run(stem: Path) -> RunOutput:
    """Read a record written by :func:`save_run`."""
    from buildmpc_ros.bags.dataset import load_dataset_csv

    record = json.loads(stem.with_suffix(".json").read_text())
    return RunOutput(
        controller=str(record["controller"]),
        period=str(record["period"]),
        dataset=load_dataset_csv(stem.with_suffix(".csv")),
        duty_commanded=np.asarray(record["duty_commanded"], dtype=float),
        decisions=list(record["decisions"]),
        true_energy_j=np.asarray(record["true_energy_j"], dtype=float),
        wall_s=float(record["wall_s"]),
    )
