"""The study's data: a simulated baseline year (cached) or a dataset file, and its weekly folds."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, Dataset
from buildmpc_ros.core.units import WEEK_S

#: A week with fewer rows than this fraction of a full week (the last day of a 365-day year)
#: is not used.
MIN_WEEK_FRACTION = 0.5


@dataclass
class DataSource:
    """Where the study's data came from: ``kind`` "simulated" (the other fields but ``file``
    set) or "file" (only ``file`` set)."""

    kind: str
    file: str | None = None
    building: str | None = None
    controller: str | None = None
    start: str | None = None
    days: float | None = None
    seed: int | None = None
    weather: str | None = None
    weather_sha256: str | None = None
    cache_file: str | None = None
    cached: bool | None = None
    simulation_wall_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        """The fields that are set, in the order of ``study.json``'s ``data``."""
        return {k: v for k, v in vars(self).items() if v is not None}


@dataclass
class DataDescription:
    """Size and span of the data set and of its usable weeks."""

    rows: int
    rows_used: int
    weeks: int
    first_row: str
    last_row: str
    rooms: list[str]
    step_s: float
    heating_rows: int
    cooling_rows: int

    @classmethod
    def of(cls, data: Dataset, week: np.ndarray) -> DataDescription:
        """The description of ``data`` with its (K,) week index ``week``."""
        from buildmpc_ros.core.config import format_time

        used = week >= 0
        return cls(
            rows=len(data),
            rows_used=int(used.sum()),
            weeks=int(np.unique(week[used]).size),
            first_row=format_time(float(data.time_s[0])),
            last_row=format_time(float(data.time_s[-1])),
            rooms=list(data.room_names),
            step_s=data.step_s,
            heating_rows=int(np.sum(data.mode == MODE_HEATING)),
            cooling_rows=int(np.sum(data.mode == MODE_COOLING)),
        )

    def to_json(self) -> dict[str, Any]:
        return dict(vars(self))


@dataclass
class StudyData:
    """The data set of the study and where it came from."""

    dataset: Dataset
    source: DataSource


def file_data(path: Path) -> StudyData:
    """The dataset CSV ``path`` (``--data``)."""
    from buildmpc_ros.bags.dataset import load_dataset_csv

    return StudyData(load_dataset_csv(path), DataSource(kind="file", file=path.name))


def generated_data(
    year_start: str,
    days: float,
    seed: int,
    cache_dir: Path | None,
    progress: bool = False,
    weather_file: Path | None = None,
) -> StudyData:
    """Normal operation under the hysteresis baseline, from the cache when present.

    ``weather_file`` (``--weather``): another weather file, whose site becomes the building's;
    its content's digest is part of the cache file's name.
    """
    from buildmpc_ros.bags.dataset import load_dataset_csv, save_dataset_csv
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.config import LoopConfig, parse_time
    from buildmpc_ros.core.simulation import simulate
    from buildmpc_ros.tools.weather_option import read_weather

    start_s = parse_time(year_start)
    choice = read_weather(weather_file)
    config = choice.apply(LoopConfig())
    weather = config.weather()
    source = DataSource(
        kind="simulated",
        building="default apartment (LoopConfig())",
        controller="hysteresis baseline, occupant set points, mode auto",
        start=year_start,
        days=days,
        seed=seed,
        weather=weather.source,
        weather_sha256=choice.sha256 or None,
    )
    cache = None
    if cache_dir is not None:
        tag = f"_{choice.sha256[:12]}" if choice.sha256 else ""
        cache = cache_dir / f"baseline_{year_start[:10]}_{days:g}d_seed{seed}{tag}.csv"
        source.cache_file = cache.name
        if cache.is_file():
            source.cached = True
            return StudyData(load_dataset_csv(cache), source)
    from buildmpc_ros.tools.progress import SimProgress

    began = time.perf_counter()
    with SimProgress(enabled=progress, desc="simulating the baseline year") as bar:
        result = simulate(
            config,
            BaselineController(config),
            start_s,
            days,
            seed,
            weather=weather,
            progress=bar.update,
        )
    source.cached = False
    source.simulation_wall_s = time.perf_counter() - began
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        save_dataset_csv(result.dataset, cache)
    return StudyData(result.dataset, source)


def week_index(data: Dataset) -> np.ndarray:
    """(K,) week of every row, counted from the first row; -1 for rows of weeks with less than
    ``MIN_WEEK_FRACTION`` of a full week of rows (not used)."""
    if len(data) == 0:
        raise ValueError("the data set is empty")
    offset = data.time_s - np.nanmin(data.time_s)
    week = np.floor(offset / WEEK_S).astype(np.int64)
    counts = np.bincount(week)
    full = WEEK_S / data.step_s
    usable = counts >= MIN_WEEK_FRACTION * full
    return np.where(usable[week], week, -1)


def training_weeks(weeks: np.ndarray, size: int, repetition: int, seed: int) -> np.ndarray:
    """The ``size`` training weeks of a repetition (sorted), the same for every model."""
    rng = np.random.default_rng([int(seed), int(repetition), int(size)])
    return np.sort(rng.choice(weeks, size=size, replace=False))
