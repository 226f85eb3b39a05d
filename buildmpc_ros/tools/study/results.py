"""Typed results of the study: one fit, the summary of a model and size, the whole study; their
CSV and JSON forms, and the measured throughput of the fits."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.tools.common import jsonable
from buildmpc_ros.tools.study.models import StudyModel

#: Percentiles over the repetitions: the lower band edge, the median, the upper band edge.
PERCENTILES = (16.0, 50.0, 84.0)


def band_text() -> str:
    """The band of the percentiles as the reports write it ("16-84 %")."""
    return f"{PERCENTILES[0]:g}-{PERCENTILES[-1]:g} %"


#: Identity of a (model, size, repetition, training weeks, seed) fit.
FitKey = tuple[str, int, int, str, str]


@dataclass
class FitRecord:
    """One fit and its validation (a row of ``fits.csv``).

    Attributes
    ----------
    training_weeks : str
        The training weeks, space separated.
    seed : int or None
        The model's seed (None for a family without one).
    error : str
        First line of the failure message; "" for a fit that worked (its numbers NaN then).
    mse_c2, mse_end_c2 : float
        Validation MSE of the 1-hour prediction over both steps and at its end, °C².
    mse_c2_per_room : dict
        ``mse_c2`` per room, °C².
    windows : int or None
        Validation windows (None for a failed fit, or a row of fits.csv without them).
    """

    model: str
    size_weeks: int
    repetition: int
    training_weeks: str
    seed: int | None
    error: str = ""
    mse_c2: float = math.nan
    mse_end_c2: float = math.nan
    mse_c2_per_room: dict[str, float] = field(default_factory=dict)
    dof: int = 0
    warnings: str = ""
    fit_time_s: float = math.nan
    windows: int | None = None

    @property
    def failed(self) -> bool:
        return bool(self.error)

    @property
    def key(self) -> FitKey:
        seed = "" if self.seed is None else str(self.seed)
        return (self.model, self.size_weeks, self.repetition, self.training_weeks, seed)

    def csv_row(self) -> dict[str, Any]:
        """The row of ``fits.csv`` (its columns in the order the study has always written).

        A failed fit has no ``warnings`` or ``windows`` and its per-room columns after
        ``fit_time_s``: the column order of the file is that of its first row.
        """
        row: dict[str, Any] = {
            "model": self.model,
            "size_weeks": self.size_weeks,
            "repetition": self.repetition,
            "training_weeks": self.training_weeks,
            "seed": "" if self.seed is None else self.seed,
            "error": self.error,
        }
        per_room = {f"mse_c2[{room}]": value for room, value in self.mse_c2_per_room.items()}
        row.update(mse_c2=self.mse_c2, mse_end_c2=self.mse_end_c2)
        if self.failed:
            row.update(dof=self.dof, fit_time_s=self.fit_time_s, **per_room)
            return row
        row.update(per_room)
        row.update(dof=self.dof, warnings=self.warnings, fit_time_s=self.fit_time_s)
        if self.windows is not None:
            row["windows"] = self.windows
        return row

    @classmethod
    def from_csv_row(cls, raw: dict[str, str]) -> FitRecord:
        """A row of ``fits.csv`` back as the record :func:`~.tasks.run_task` made."""
        per_room = {
            key[len("mse_c2[") : -1]: float(value)
            for key, value in raw.items()
            if key.startswith("mse_c2[") and key.endswith("]")
        }
        return cls(
            model=raw["model"],
            size_weeks=int(raw["size_weeks"]),
            repetition=int(raw["repetition"]),
            training_weeks=raw["training_weeks"],
            seed=int(raw["seed"]) if raw.get("seed") else None,
            error=raw.get("error", ""),
            mse_c2=float(raw["mse_c2"]),
            mse_end_c2=float(raw["mse_end_c2"]),
            mse_c2_per_room=per_room,
            dof=int(raw["dof"]),
            warnings=raw.get("warnings") or "",
            fit_time_s=float(raw["fit_time_s"]),
            windows=int(raw["windows"]) if raw.get("windows") else None,
        )


@dataclass
class SizeSummary:
    """Validation MSE over the repetitions of one model at one training size, °C².

    The percentiles are NaN when every fit failed.
    """

    model: str
    size_weeks: int
    runs: int
    failed: int
    median_mse_c2: float
    p16_mse_c2: float
    p84_mse_c2: float
    median_mse_end_c2: float

    @property
    def band_c2(self) -> float:
        """Width of the band between the outer :data:`PERCENTILES`, °C²."""
        return self.p84_mse_c2 - self.p16_mse_c2

    def csv_row(self) -> dict[str, Any]:
        """The row of ``summary.csv`` (NaN kept)."""
        return dict(vars(self))

    def to_json(self) -> dict[str, Any]:
        """The entry of ``summary`` in ``study.json`` (NaN as null)."""
        return jsonable(self.csv_row())


def summarise(
    fits: Sequence[FitRecord], models: Sequence[StudyModel], sizes: Sequence[int]
) -> list[SizeSummary]:
    """Median and 16/84 % percentiles of the validation MSE per model and size."""
    summary = []
    for model in models:
        for size in sizes:
            group = [f for f in fits if f.model == model.name and f.size_weeks == size]
            values = np.array([f.mse_c2 for f in group], dtype=float)
            end = np.array([f.mse_end_c2 for f in group], dtype=float)
            finite = values[np.isfinite(values)]
            p16 = p50 = p84 = median_end = math.nan
            if finite.size:
                p16, p50, p84 = (float(p) for p in np.percentile(finite, PERCENTILES))
                median_end = float(np.median(end[np.isfinite(end)]))
            summary.append(
                SizeSummary(
                    model=model.name,
                    size_weeks=size,
                    runs=int(values.size),
                    failed=int(values.size - finite.size),
                    median_mse_c2=p50,
                    p16_mse_c2=p16,
                    p84_mse_c2=p84,
                    median_mse_end_c2=median_end,
                )
            )
    return summary


def find_summary(summary: Sequence[SizeSummary], model: str, size: int) -> SizeSummary | None:
    """The entry of ``model`` at ``size``, None if the study has none."""
    for entry in summary:
        if entry.model == model and entry.size_weeks == size:
            return entry
    return None


@dataclass
class StudyTiming:
    """Wall times of a study run, s; with ``--resume`` the total includes the earlier run."""

    wall_s: float
    fits: int
    fits_run: int
    wall_total_s: float


@dataclass
class StudyResult:
    """Everything ``study.json`` holds."""

    command: str
    data: dict[str, Any]
    repetitions: int
    repetitions_per_model: dict[str, int]
    sizes_weeks: list[int]
    prediction_steps: int
    models: Sequence[StudyModel]
    timing: StudyTiming
    jobs: int
    summary: Sequence[SizeSummary]
    engine: str = ""
    throughput: Sequence[Throughput] = ()

    def to_json(self) -> dict[str, Any]:
        return {
            "command": self.command,
            "data": self.data,
            "repetitions": self.repetitions,
            "repetitions_per_model": self.repetitions_per_model,
            "sizes_weeks": list(self.sizes_weeks),
            "prediction_steps": self.prediction_steps,
            "models": {m.name: m.to_json() for m in self.models},
            "wall_time_s": self.timing.wall_s,
            "wall_time_total_s": self.timing.wall_total_s,
            "fits": self.timing.fits,
            "fits_run": self.timing.fits_run,
            "jobs": self.jobs,
            "engine": self.engine,
            "summary": [entry.to_json() for entry in self.summary],
            "throughput": [entry.to_json() for entry in self.throughput],
        }


def write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """``rows`` as CSV, the columns in order of first appearance, floats as ``repr``."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return path


def earlier_wall_s(output: Path) -> float:
    """The total wall time of the study last written to ``output`` (0 if none), s."""
    try:
        earlier = json.loads((output / "study.json").read_text())
        return float(earlier.get("wall_time_total_s", earlier.get("wall_time_s", 0.0)))
    except (OSError, json.JSONDecodeError, AttributeError, TypeError, ValueError):
        return 0.0


#: Workers of the projected wall times.
PROJECTED_WORKERS = (2, 16, 64)


@dataclass
class Throughput:
    """Measured speed of one model's fits and the wall time it projects for a study.

    Attributes
    ----------
    model : str
    fits : int
        Fits whose time was measured (on a worker, fit and validation).
    mean_fit_wall_s, mean_fit_cpu_s : float
        Their mean wall time and mean CPU time (NaN if not measured), s.
    basis : str
        "cpu" or "wall": the time the throughput and projection use.
    fits_per_min_per_worker : float
        60 over the mean fit time: fits one worker does per minute.
    repetitions : int
        Repetitions of the projection (the paper's 100).
    work_s : float
        Fit-seconds of ``repetitions`` repetitions at this run's sizes: ``repetitions`` times
        the sum over sizes of the mean fit time, s.
    longest_fit_s : float
        The longest fit measured, s.
    projected_wall_s : dict of int to float
        Wall time of ``repetitions`` repetitions on that many workers, s: ``work_s`` over the
        workers, but never less than the longest fit.
    """

    model: str
    fits: int
    mean_fit_wall_s: float
    mean_fit_cpu_s: float
    basis: str
    fits_per_min_per_worker: float
    repetitions: int
    work_s: float
    longest_fit_s: float
    projected_wall_s: dict[int, float]

    def to_json(self) -> dict[str, Any]:
        return jsonable(dict(vars(self)))


def throughput(
    fits: Sequence[FitRecord],
    walls_s: Sequence[float],
    models: Sequence[StudyModel],
    sizes: Sequence[int],
    repetitions: int,
    workers: Sequence[int] = PROJECTED_WORKERS,
    cpu_s: Sequence[float] | None = None,
) -> list[Throughput]:
    """Per model, the throughput of its fits and the projected wall time of ``repetitions``
    repetitions at ``sizes``, that model alone on the workers (and, for more than one model,
    the whole study as model "all").

    ``walls_s`` and ``cpu_s`` are each fit's wall and CPU time, s. With the CPU times of all of
    a model's fits the projection uses them (a worker with a core of its own: the fair measure
    on a machine shared with other work), otherwise the wall times.
    """
    cpu_s = [math.nan] * len(fits) if cpu_s is None else list(cpu_s)
    rows = []
    for model in models:
        mine = [
            (f.size_weeks, w, c)
            for f, w, c in zip(fits, walls_s, cpu_s, strict=True)
            if f.model == model.name and f.size_weeks in sizes and w > 0
        ]
        if not mine:
            continue
        on_cpu = all(math.isfinite(c) and c > 0 for _, _, c in mine)
        times = {size: [c if on_cpu else w for s, w, c in mine if s == size] for size in sizes}
        measured = [t for values in times.values() for t in values]
        mean_s = float(np.mean(measured))
        # A size without a measurement (none can be, with the tasks of a study): the mean.
        per_repetition_s = sum(float(np.mean(v)) if v else mean_s for v in times.values())
        longest_s = max(measured)
        rows.append(
            Throughput(
                model=model.name,
                fits=len(measured),
                mean_fit_wall_s=float(np.mean([w for _, w, _ in mine])),
                mean_fit_cpu_s=mean_s if on_cpu else math.nan,
                basis="cpu" if on_cpu else "wall",
                fits_per_min_per_worker=60.0 / mean_s,
                repetitions=repetitions,
                work_s=repetitions * per_repetition_s,
                longest_fit_s=longest_s,
                projected_wall_s={
                    n: max(repetitions * per_repetition_s / n, longest_s) for n in workers
                },
            )
        )
    if len(rows) > 1:
        rows.append(_all_models(rows, workers))
    return rows


def _all_models(rows: Sequence[Throughput], workers: Sequence[int]) -> Throughput:
    """The whole study: the models' fit-seconds together over the workers (model "all")."""
    fits = sum(r.fits for r in rows)
    on_cpu = all(r.basis == "cpu" for r in rows)
    mean_wall_s = sum(r.fits * r.mean_fit_wall_s for r in rows) / fits
    mean_cpu_s = sum(r.fits * r.mean_fit_cpu_s for r in rows) / fits
    mean_s = mean_cpu_s if on_cpu else mean_wall_s
    work_s = sum(r.work_s for r in rows)
    longest_s = max(r.longest_fit_s for r in rows)
    return Throughput(
        model="all",
        fits=fits,
        mean_fit_wall_s=mean_wall_s,
        mean_fit_cpu_s=mean_cpu_s if on_cpu else math.nan,
        basis="cpu" if on_cpu else "wall",
        fits_per_min_per_worker=60.0 / mean_s,
        repetitions=rows[0].repetitions,
        work_s=work_s,
        longest_fit_s=longest_s,
        projected_wall_s={n: max(work_s / n, longest_s) for n in workers},
    )
