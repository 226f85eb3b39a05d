"""``buildmpc compare``: the closed-loop comparison of the controllers, as in the paper.

What it does (paper, sections "Example closed-loop experiments" and "Energy consumption"):

1. a training set from normal operation: the building under its hysteresis baseline for a year
   of sim time (cached as a data set CSV, keyed by its parameters);
2. the models of the paper, trained on it: ARMAX (δ = 3, τ = 9, actuator energy, NNLS), the
   random forest with linear leaves (200 trees, 200 samples per leaf, one forest per horizon
   step up to the MPC horizon), PICNN and FICNN (their defaults); cached as model files;
3. closed-loop runs of every controller for a heating and a cooling period: the two hysteresis
   baselines (occupant set point, comfort-schedule set point), MPC with each model, and the
   oracle MPC (the plant's own linearised model, perfect forecast), in parallel processes;
4. KPIs per controller and period (energy as the meters see it and as truly delivered,
   savings against each baseline, comfort violation, solve times, fallbacks, distance to the
   oracle), the HDSD/CDSD regressions of daily energy, and figures like the paper's;
5. ``report.md``, ``results.json``, ``summary.csv`` and PNG figures in the output folder.

Seeds: the training run uses ``--seed``; every evaluation run uses ``--seed + 1`` (the same
sensor and meter noise stream for every controller, another one than in training).

Cache (``--cache``, default ``results/tmp/compare``, not committed): the training set
(``datasets/``), the model files (``models/``) and a record of every closed-loop run
(``runs/``: its data set CSV and a JSON of the rest), each keyed by a digest of what it
depends on. Training sets and models are reused whenever their key matches; run records only
with ``--reuse-runs`` (to redo the analysis of an identical run without running it again),
since a record does not know which version of the code made it. Everything crosses the
process boundary as plain data, and nothing read from the cache can execute code.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import re
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig, format_time, parse_time
from buildmpc_ros.core.metrics import J_PER_KWH, DegreeSolarDayFit
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_NAMES, MODE_OFF, Dataset

DAY_S = 86400.0

#: Every controller ``compare`` knows, in the order of the tables.
CONTROLLERS = ("hysteresis", "hysteresis_schedule", "armax", "rf", "picnn", "ficnn", "oracle")
#: Controllers that need a trained model (named after the model family).
MODEL_FAMILIES = ("armax", "rf", "picnn", "ficnn")
#: The references of the savings.
BASELINES = ("hysteresis", "hysteresis_schedule")
#: The controllers of ``--quick`` unless ``--controllers`` is given.
QUICK_CONTROLLERS = ("hysteresis", "hysteresis_schedule", "armax", "oracle")
PERIODS = ("heating", "cooling")
#: The training run's days (the baseline's normal operation, a year by default) in the
#: regressions: the paper's many baseline days beside the few experiment days.
BASELINE_YEAR = "training_baseline"
PERIOD_MODES = {"heating": MODE_HEATING, "cooling": MODE_COOLING}

#: Base temperatures of the degree days, °C. With the regression's constant c the fit does
#: not depend on them as long as no day of a period crosses the base (paper, footnote on
#: eq. HDD2); 18 °C is the usual base of both.
DEGREE_DAY_BASE_C = {"heating": 18.0, "cooling": 18.0}
#: A line in report.md below which hand-written notes are kept when the report is rewritten.
NOTES_MARKER = "<!-- notes: everything below this line is kept when the report is regenerated -->"
#: Degree solar days at which the regressions' savings are quoted (the paper's 5 and 15).
SAVINGS_AT_DSD = (5.0, 15.0)

#: ``--quick``: training days per period (two baseline runs, one before each period),
#: evaluation days per period.
QUICK_TRAIN_DAYS = 4.0
QUICK_DAYS = 1.0

DEFAULTS = {
    "train_start": "2024-01-01",
    "train_days": 365.0,
    "seed": 0,
    "heating_start": "2025-01-13",
    "cooling_start": "2025-07-07",
    "days": 28.0,
    "output": Path("results/comparison"),
    "cache": Path("results/tmp/compare"),
    "jobs": 2,
}


# ----------------------------------------------------------------------------------- options
@dataclass(frozen=True)
class CompareOptions:
    """What ``buildmpc compare`` runs.

    Attributes
    ----------
    train_start : str
        ISO date the training run starts at (ignored with ``quick``).
    train_days : float
        Sim days of the training run (with ``quick``: of each of the two short runs).
    seed : int
        Seed of the training run's noise; the evaluation runs use ``seed + 1``.
    heating_start, cooling_start : str
        ISO dates the heating and the cooling evaluation periods start at.
    days : float
        Sim days of each evaluation period.
    controllers : tuple of str
        Subset of :data:`CONTROLLERS`.
    output : Path
        Folder of the report, figures and numbers.
    cache : Path
        Folder of the cached training set and model files.
    quick : bool
        Short training (two runs of ``train_days`` ending at each period's start), small
        forest and few ICNN epochs: for tests and CI.
    jobs : int
        Worker processes for training and closed-loop runs (1: in this process).
    progress : bool
        Show progress bars (on a terminal).
    reuse_runs : bool
        Take closed-loop runs from the records of an earlier, identical run (same
        configuration, period, seed, settings and model file) instead of running them again.
        Off by default: a record does not know the version of the code that made it.
    """

    train_start: str = DEFAULTS["train_start"]
    train_days: float = DEFAULTS["train_days"]
    seed: int = DEFAULTS["seed"]
    heating_start: str = DEFAULTS["heating_start"]
    cooling_start: str = DEFAULTS["cooling_start"]
    days: float = DEFAULTS["days"]
    controllers: tuple[str, ...] = CONTROLLERS
    output: Path = DEFAULTS["output"]
    cache: Path = DEFAULTS["cache"]
    quick: bool = False
    jobs: int = DEFAULTS["jobs"]
    progress: bool = True
    reuse_runs: bool = False

    def __post_init__(self) -> None:
        for name in ("train_start", "heating_start", "cooling_start"):
            parse_time(getattr(self, name))  # ValueError naming the text
        for name in ("train_days", "days"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {value}")
        if not self.controllers:
            raise ValueError("--controllers must name at least one controller")
        unknown = [c for c in self.controllers if c not in CONTROLLERS]
        if unknown:
            raise ValueError(f"unknown controller {unknown[0]!r}; known: {', '.join(CONTROLLERS)}")
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError(f"--controllers names a controller twice: {self.controllers}")
        if isinstance(self.jobs, bool) or int(self.jobs) != self.jobs or self.jobs < 1:
            raise ValueError(f"--jobs must be a positive integer, got {self.jobs}")

    @property
    def eval_seed(self) -> int:
        return int(self.seed) + 1

    def period_start_s(self, period: str) -> float:
        return parse_time(self.heating_start if period == "heating" else self.cooling_start)

    def training_chunks(self) -> list[tuple[float, float]]:
        """(start_s, days) of the baseline runs that make the training set."""
        if not self.quick:
            return [(parse_time(self.train_start), float(self.train_days))]
        # Both modes must be in the training data, or a model has no actuator gain for one.
        return [
            (self.period_start_s(period) - self.train_days * DAY_S, float(self.train_days))
            for period in PERIODS
        ]

    @property
    def families(self) -> list[str]:
        return [c for c in self.controllers if c in MODEL_FAMILIES]


def model_hyperparameters(family: str, quick: bool, horizon_steps: int, seed: int) -> dict:
    """The paper's configuration of each model family (small versions with ``quick``)."""
    if family == "armax":
        return {"delta": 3, "tau": 9, "actuator": "energy", "fit_method": "nnls"}
    if family == "rf":
        # One forest per horizon step up to the MPC's horizon; n_jobs=1: one process each.
        size = {"n_trees": 10, "min_samples_leaf": 20} if quick else {}
        return {
            "n_trees": 200,
            "min_samples_leaf": 200,
            **size,
            "horizon_max": int(horizon_steps),
            "n_jobs": 1,
            "seed": int(seed),
        }
    if family in ("picnn", "ficnn"):
        short = {"epochs": 5, "patience": 3} if quick else {}
        return {**short, "seed": int(seed)}
    raise ValueError(f"unknown model family {family!r}")


def mpc_settings() -> Any:
    """The paper's experiments: R = 1, λ = 100 (horizon: the loop's default, 12 × 30 min)."""
    from buildmpc_ros.core.mpc.policy import MpcSettings

    return MpcSettings(input_weight=1.0, slack_weight=100.0)


# ------------------------------------------------------------------------------ caching keys
def _digest(payload: Any) -> str:
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def training_key(config: LoopConfig, options: CompareOptions) -> str:
    """File stem of the cached training set: its parameters, readable, and a digest of them
    and of the building configuration."""
    chunks = options.training_chunks()
    digest = _digest(
        {
            "config": config.to_dict(),
            "chunks": chunks,
            "seed": options.seed,
            "controller": "hysteresis",
        }
    )
    parts = "+".join(f"{format_time(start)[:10]}_{days:g}d" for start, days in chunks)
    return f"baseline_{parts}_seed{options.seed}_{digest}"


def training_dataset(
    config: LoopConfig, options: CompareOptions, log: Callable[[str], None] = print
) -> tuple[Dataset, dict]:
    """The training set: the hysteresis baseline's runs, from the cache when there.

    Returns
    -------
    Dataset
        The runs' rows in time order (one run, or two separated by a gap with ``quick``).
    dict
        ``path``, ``cached`` (bool) and ``wall_s``.
    """
    from buildmpc_ros.bags.dataset import load_dataset_csv, save_dataset_csv
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.simulation import simulate

    path = options.cache / "datasets" / f"{training_key(config, options)}.csv"
    started = time.perf_counter()
    if path.is_file():
        data = load_dataset_csv(path)
        log(f"training set  {path} (cached, {len(data)} rows)")
        return data, {"path": str(path), "cached": True, "wall_s": time.perf_counter() - started}
    parts = []
    for start_s, days in options.training_chunks():
        log(f"training set  simulating the baseline for {days:g} days from {format_time(start_s)}")
        result = simulate(config, BaselineController(config), start_s, days, options.seed)
        parts.append(result.dataset)
    data = concatenate(parts)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    save_dataset_csv(data, partial)
    os.replace(partial, path)
    wall = time.perf_counter() - started
    log(f"training set  {path} ({len(data)} rows, {wall:.0f} s)")
    return data, {"path": str(path), "cached": False, "wall_s": wall}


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


# --------------------------------------------------------------------------------- workers
@dataclass(frozen=True)
class TrainTask:
    family: str
    hyperparameters: dict
    dataset_path: str
    model_path: str


@dataclass(frozen=True)
class RunTask:
    controller: str
    period: str
    start_s: float
    days: float
    seed: int
    model_path: str | None
    record_path: str | None = None


@dataclass
class RunOutput:
    """What one closed-loop run returns (from a worker process)."""

    controller: str
    period: str
    dataset: Dataset
    duty_commanded: np.ndarray
    decisions: list[dict]
    true_energy_j: np.ndarray
    wall_s: float


class _TorchThreads:
    """One torch thread while a model trains or an ICNN MPC runs: the same floating-point
    reductions in every process, so ``--jobs 1`` and ``--jobs N`` give the same numbers."""

    def __init__(self, needed: bool) -> None:
        self.needed = needed
        self.previous: int | None = None

    def __enter__(self) -> _TorchThreads:
        if self.needed:
            import torch

            self.previous = torch.get_num_threads()
            torch.set_num_threads(1)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.previous is not None:
            import torch

            torch.set_num_threads(self.previous)


def train_task(task: TrainTask) -> dict:
    """Fit one model on the cached training set and save it (runs in a worker)."""
    from buildmpc_ros.bags.dataset import load_dataset_csv
    from buildmpc_ros.core.models.evaluation import make_model
    from buildmpc_ros.core.models.files import save_model

    data = load_dataset_csv(task.dataset_path)
    model = make_model(task.family, list(data.room_names), data.step_s, **task.hyperparameters)
    started = time.perf_counter()
    with _TorchThreads(task.family in ("picnn", "ficnn")):
        report = model.fit(data)
    wall = time.perf_counter() - started
    path = Path(task.model_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_model(model, path)
    summary = {
        "family": task.family,
        "hyperparameters": task.hyperparameters,
        "dof": int(report.dof),
        "rows_total": int(report.rows_total),
        "fit_time_s": wall,
        "train_rmse_c": {k: float(v) for k, v in report.train_rmse_c.items()},
    }
    path.with_suffix(".json").write_text(json.dumps(summary, indent=2))
    return summary


def build_controller(name: str, config: LoopConfig, model_path: str | None) -> Any:
    """The controller ``name`` of :data:`CONTROLLERS` for ``config``."""
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.mpc.policy import MpcPolicy, OraclePolicy

    if name == "hysteresis":
        return BaselineController(config)
    if name == "hysteresis_schedule":
        return BaselineController(config, setpoint_source="schedule")
    if name == "oracle":
        return OraclePolicy(config, mpc_settings())
    if name in MODEL_FAMILIES:
        from buildmpc_ros.core.models.files import load_model

        if model_path is None:
            raise ValueError(f"controller {name} needs a model file")
        model = load_model(model_path, room_names=config.room_names, step_s=config.step_s)
        return MpcPolicy(config, model, mpc_settings())
    raise ValueError(f"unknown controller {name!r}")


def run_task(task: RunTask) -> RunOutput:
    """One closed-loop run of one controller over one period (runs in a worker)."""
    from buildmpc_ros.core.simulation import simulate

    config = LoopConfig()
    with _TorchThreads(task.controller in ("picnn", "ficnn")):
        controller = build_controller(task.controller, config, task.model_path)
        started = time.perf_counter()
        result = simulate(config, controller, task.start_s, task.days, task.seed)
        wall = time.perf_counter() - started
    output = RunOutput(
        controller=task.controller,
        period=task.period,
        dataset=result.dataset,
        duty_commanded=result.duty_commanded,
        decisions=[dict(d) for d in result.decisions],
        true_energy_j=np.asarray(result.true_energy_j, dtype=float),
        wall_s=wall,
    )
    if task.record_path is not None:
        save_run(output, Path(task.record_path))
    return output


def run_key(config: LoopConfig, task: RunTask) -> str:
    """File stem of a run's record: controller, period and a digest of everything the run
    depends on (configuration, period, seed, MPC settings, the model file's bytes)."""
    model = None
    if task.model_path is not None:
        model = hashlib.sha256(Path(task.model_path).read_bytes()).hexdigest()
    digest = _digest(
        {
            "config": config.to_dict(),
            "controller": task.controller,
            "start_s": task.start_s,
            "days": task.days,
            "seed": task.seed,
            "model": model,
            "mpc": repr(mpc_settings()),
        }
    )
    return (
        f"{task.controller}_{task.period}_{format_time(task.start_s)[:10]}_{task.days:g}d_{digest}"
    )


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


def _cost_rank(controller: str) -> int:
    """Longest runs first, so that the pool's last task is a short one."""
    order = ("picnn", "ficnn", "oracle", "rf", "armax", "hysteresis_schedule", "hysteresis")
    return order.index(controller)


def run_parallel(
    function: Callable[[Any], Any],
    tasks: Sequence[Any],
    jobs: int,
    desc: str,
    progress: bool,
) -> list[Any]:
    """``[function(t) for t in tasks]``, in ``jobs`` spawned processes (1: in this one)."""
    from tqdm import tqdm

    bar = tqdm(total=len(tasks), desc=desc, unit="run", disable=not (progress and _tty()))
    results: list[Any] = [None] * len(tasks)
    try:
        if jobs == 1 or len(tasks) <= 1:
            for index, task in enumerate(tasks):
                results[index] = function(task)
                bar.update()
            return results
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawn, not fork: the parent may hold torch's or OpenMP's threads.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=context) as pool:
            futures = {pool.submit(function, task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update()
        return results
    finally:
        bar.close()


def _tty() -> bool:
    return sys.stderr.isatty()


# -------------------------------------------------------------------------------- analysis
def mode_counts(data: Dataset) -> dict[str, int]:
    """Rows per mode of the heat meter, by mode name."""
    return {
        MODE_NAMES[m]: int(np.sum(data.mode == m)) for m in (MODE_OFF, MODE_HEATING, MODE_COOLING)
    }


def _finite(values: Sequence[float]) -> np.ndarray:
    array = np.asarray([v for v in values if v is not None], dtype=float)
    return array[np.isfinite(array)]


def _reason_key(reason: str) -> str:
    """Group fallback reasons that differ only in numbers ("got 2", "got 3")."""
    return re.sub(r"\d+(\.\d+)?", "#", reason)


def run_summary(output: RunOutput, config: LoopConfig) -> dict:
    """KPIs of one run: energies, comfort, solve times, fallbacks."""
    from buildmpc_ros.tools.report import run_kpis

    data = output.dataset
    kpis = run_kpis(data, config.comfort)
    below, above = violation_sides_kh(data, config)
    true = output.true_energy_j
    times = _finite([d.get("solve_time_s") for d in output.decisions])
    fallbacks = [d for d in output.decisions if d.get("fallback")]
    reasons = Counter(_reason_key(str(d.get("fallback_reason", ""))) for d in fallbacks)
    duty = np.asarray(output.duty_commanded, dtype=float)
    return {
        "controller": output.controller,
        "period": output.period,
        "start": format_time(float(data.time_s[0])),
        "days": float(len(data) * data.step_s / DAY_S),
        "mode_rows": mode_counts(data),
        "heating_kwh": kpis.total_heating_energy_kwh,
        "cooling_kwh": kpis.total_cooling_energy_kwh,
        "true_heating_kwh": float(np.maximum(true, 0.0).sum() / J_PER_KWH),
        "true_cooling_kwh": float(np.maximum(-true, 0.0).sum() / J_PER_KWH),
        "violation_kh": kpis.total_comfort_violation_kh,
        "max_violation_k": kpis.total_max_violation_k,
        "violation_below_kh": float(below.sum()),
        "violation_above_kh": float(above.sum()),
        "share_in_bounds": kpis.total_share_in_bounds,
        "rooms": kpis.to_dict()
        | {"violation_below_kh": below.tolist(), "violation_above_kh": above.tolist()},
        "control_steps": len(output.decisions),
        "solve_time_median_s": float(np.median(times)) if times.size else None,
        "solve_time_p99_s": float(np.percentile(times, 99)) if times.size else None,
        "solve_time_max_s": float(times.max()) if times.size else None,
        "fallback_steps": len(fallbacks),
        "fallback_reasons": dict(reasons.most_common()),
        "duty_min": float(np.nanmin(duty)) if duty.size else None,
        "duty_max": float(np.nanmax(duty)) if duty.size else None,
        "wall_s": output.wall_s,
    }


def violation_sides_kh(data: Dataset, config: LoopConfig) -> tuple[np.ndarray, np.ndarray]:
    """Comfort violation below the lower bound and above the upper bound per room, K·h.

    They add up to the total violation: at any instant at most one side is violated. Below
    is what heating (or too much cooling) must prevent; above is, in heating, mostly solar
    overheating that a heating-only system cannot remove.
    """
    from buildmpc_ros.core.metrics import comfort_violation_kh
    from buildmpc_ros.tools.report import comfort_bounds

    lower, upper = comfort_bounds(data, config.comfort)
    # A bound far away stands for "no bound" on the other side.
    far = np.full_like(lower, 1e3)
    args = (data.time_s, data.temperature_c)
    below = comfort_violation_kh(*args, lower, far, step_s=data.step_s)
    above = comfort_violation_kh(*args, -far, upper, step_s=data.step_s)
    return below, above


def period_energy(summary: dict, period: str, true: bool = False) -> float:
    """The energy that matters in the period: heating in heating, cooling in cooling, kWh."""
    prefix = "true_" if true else ""
    return float(summary[f"{prefix}{period}_kwh"])


def _saving(energy: float, reference: float) -> float | None:
    from buildmpc_ros.core.metrics import savings

    try:
        return savings(energy, reference)
    except ValueError:
        return None  # no reference energy: a saving is undefined


def add_comparisons(summaries: dict[tuple[str, str], dict]) -> None:
    """Savings against each baseline and the distance to the oracle, in place."""
    for (controller, period), summary in summaries.items():
        energy = period_energy(summary, period)
        true_energy = period_energy(summary, period, true=True)
        summary["savings"] = {}
        summary["true_savings"] = {}
        for baseline in BASELINES:
            reference = summaries.get((baseline, period))
            if reference is None or baseline == controller:
                continue
            summary["savings"][baseline] = _saving(energy, period_energy(reference, period))
            summary["true_savings"][baseline] = _saving(
                true_energy, period_energy(reference, period, true=True)
            )
        oracle = summaries.get(("oracle", period))
        if oracle is not None and controller != "oracle":
            oracle_energy = period_energy(oracle, period)
            summary["vs_oracle"] = {
                "energy_kwh": energy - oracle_energy,
                "energy_rel": (energy / oracle_energy - 1.0) if oracle_energy > 0 else None,
                "violation_kh": summary["violation_kh"] - oracle["violation_kh"],
                "max_violation_k": summary["max_violation_k"] - oracle["max_violation_k"],
            }


@dataclass
class DailySamples:
    """Complete local days of a run: the samples of the HDSD/CDSD regressions.

    Attributes
    ----------
    day_start_s : (D,) array
        Local midnight of each day, UNIX s.
    energy_kwh : dict scope -> (D,) array
        Heating (or cooling, positive) energy per day of the unit ("total") and each room.
    ambient_c : (D,) array
        Daily mean ambient temperature, °C.
    ghi_kwh_m2 : (D,) array
        Daily global horizontal irradiation, kWh/m².
    """

    day_start_s: np.ndarray
    energy_kwh: dict[str, np.ndarray]
    ambient_c: np.ndarray
    ghi_kwh_m2: np.ndarray

    def to_dict(self) -> dict:
        return {
            "day_start": [format_time(t) for t in self.day_start_s],
            "energy_kwh": {k: v.tolist() for k, v in self.energy_kwh.items()},
            "ambient_c": self.ambient_c.tolist(),
            "ghi_kwh_m2": self.ghi_kwh_m2.tolist(),
        }


def daily_samples(data: Dataset, mode: int, timezone: str) -> DailySamples:
    """Daily energy, mean ambient temperature and irradiation of the complete local days.

    Row k's energy is that of the step starting at ``time_s[k]``, while its weather is the
    mean over the step ending there; the weather of row k + 1 is therefore paired with the
    energy of row k. Days with fewer than a full day of steps (the first and last, partial in
    local time) and days not entirely in ``mode`` (the seasonal switch) are left out.
    """
    from buildmpc_ros.core.metrics import daily_aggregate

    if len(data) < 2:
        empty = np.zeros(0)
        return DailySamples(empty, {"total": empty}, empty, empty)
    sign = 1.0 if mode == MODE_HEATING else -1.0
    energy = np.maximum(sign * np.nan_to_num(data.energy_j[:-1], nan=0.0), 0.0) / J_PER_KWH
    time_s = data.time_s[:-1]
    in_mode = (data.mode[:-1] == mode).astype(float)
    ambient, ghi = data.ambient_c[1:], data.ghi_w_m2[1:]
    days, per_room = daily_aggregate(time_s, energy, "sum", timezone)
    _, total = daily_aggregate(time_s, energy.sum(axis=1), "sum", timezone)
    _, mean_ambient = daily_aggregate(time_s, ambient, "mean", timezone)
    _, irradiation = daily_aggregate(time_s, ghi * data.step_s / J_PER_KWH, "sum", timezone)
    _, count = daily_aggregate(time_s, np.ones_like(time_s), "sum", timezone)
    _, share_in_mode = daily_aggregate(time_s, in_mode, "mean", timezone)
    complete = count * data.step_s >= _day_lengths_s(days, timezone) - 1e-6
    complete &= share_in_mode == 1.0
    energies = {"total": total[complete]}
    for index, room in enumerate(data.room_names):
        energies[room] = per_room[complete, index]
    return DailySamples(days[complete], energies, mean_ambient[complete], irradiation[complete])


def _day_lengths_s(day_start_s: np.ndarray, timezone: str) -> np.ndarray:
    """Length of each local day (23 or 25 h at a daylight saving switch), s."""
    import pandas as pd

    starts = pd.to_datetime(day_start_s, unit="s", utc=True).tz_convert(timezone)
    ends = (starts + pd.Timedelta(hours=36)).normalize()
    return (ends.as_unit("ns").asi8 - starts.as_unit("ns").asi8) / 1e9


def _fit_to_dict(fit: DegreeSolarDayFit) -> dict:
    return {
        "theta_dd_kwh_per_kd": fit.theta_dd,
        "theta_sol_kwh_per_kwh_m2": fit.theta_sol,
        "c_kwh": fit.c,
        "r2": fit.r2,
        "days": fit.n,
        "solar_ratio": fit.solar_ratio,
    }


def degree_day_analysis(
    samples: dict[str, DailySamples], period: str, scope: str = "total"
) -> dict:
    """The paper's HDSD (heating) or CDSD (cooling) regressions of the controllers' days.

    Each entry of ``samples`` (a controller's days, and optionally :data:`BASELINE_YEAR`: the
    days of the training year in this mode, the baseline's normal operation) gets the full fit
    ``Q = θ_DD·DD + θ_sol·I + c``. To compare them on one axis (the paper's figures), the
    degree solar days are those of the reference fit (the baseline year, else the hysteresis
    run, else the first entry that can be fitted): ``DSD = DD + θ_sol,ref/θ_DD,ref·I``, and
    every entry's days are regressed on it, ``Q = a·DSD + b``. The savings compare those
    lines at :data:`SAVINGS_AT_DSD` and, like the paper's estimate over its whole measurement
    period, summed over the baseline year's days.

    Returns
    -------
    dict
        ``reference``, ``base_c``, ``fits`` (entry -> full fit or ``error``), ``lines``
        (entry -> a, b, R², DSD range), ``savings_at`` (entry -> reference entry ->
        {DSD: saving}), ``own_days_saving`` (entry -> saving against the reference's
        regression over the entry's own days), ``year_saving`` (entry -> saving of the
        entry's line against the reference's over the baseline year's days),
        ``dsd`` (entry -> per-day DSD on the common axis).
    """
    from buildmpc_ros.core.metrics import degree_days, fit_degree_solar_days

    mode = PERIOD_MODES[period]
    base = DEGREE_DAY_BASE_C[period]
    fits: dict[str, Any] = {}
    for name, days in samples.items():
        try:
            fits[name] = fit_degree_solar_days(
                days.energy_kwh[scope], days.ambient_c, days.ghi_kwh_m2, mode, base
            )
        except ValueError as error:
            fits[name] = str(error)
    usable = [c for c, f in fits.items() if isinstance(f, DegreeSolarDayFit)]
    preferred = [c for c in (BASELINE_YEAR, "hysteresis") if c in usable]
    reference = preferred[0] if preferred else (usable[0] if usable else None)
    result: dict[str, Any] = {
        "scope": scope,
        "base_c": base,
        "reference": reference,
        "fits": {
            c: (_fit_to_dict(f) if isinstance(f, DegreeSolarDayFit) else {"error": f})
            for c, f in fits.items()
        },
        "lines": {},
        "dsd": {},
        "savings_at": {},
        "own_days_saving": {},
        "year_saving": {},
    }
    if reference is None:
        return result
    ratio = fits[reference].solar_ratio
    lines = {}
    for name, days in samples.items():
        dsd = degree_days(days.ambient_c, base, mode) + ratio * days.ghi_kwh_m2
        energy = days.energy_kwh[scope]
        result["dsd"][name] = dsd.tolist()
        if dsd.size < 2 or np.ptp(dsd) <= 0:
            result["lines"][name] = {"error": "fewer than two distinct days"}
            continue
        slope, intercept = np.polyfit(dsd, energy, 1)
        residual = energy - (slope * dsd + intercept)
        ss_tot = float(np.sum((energy - energy.mean()) ** 2))
        r2 = 1.0 - float(np.sum(residual**2)) / ss_tot if ss_tot > 0 else math.nan
        lines[name] = (float(slope), float(intercept))
        result["lines"][name] = {
            "slope_kwh_per_dsd": float(slope),
            "intercept_kwh": float(intercept),
            "r2": r2,
            "dsd_min": float(dsd.min()),
            "dsd_max": float(dsd.max()),
            "days": int(dsd.size),
        }
    # Against the reference's regression on the entry's own days: no extrapolation of the
    # entry's line, only of the reference's (fitted on many days).
    for name, days in samples.items():
        dsd = np.asarray(result["dsd"][name], dtype=float)
        if name == reference or dsd.size == 0:
            continue
        expected = float(np.sum(fits[reference].predict(dsd)))
        measured = float(np.sum(days.energy_kwh[scope]))
        result["own_days_saving"][name] = 1.0 - measured / expected if expected > 0 else None
    year_dsd = np.asarray(result["dsd"].get(BASELINE_YEAR, []), dtype=float)
    for name, (slope, intercept) in lines.items():
        result["savings_at"][name] = {}
        for other in (BASELINE_YEAR, *BASELINES):
            if other == name or other not in lines:
                continue
            ref_slope, ref_intercept = lines[other]
            values = {}
            for point in SAVINGS_AT_DSD:
                reference_energy = ref_slope * point + ref_intercept
                energy = slope * point + intercept
                values[f"{point:g}"] = (
                    1.0 - energy / reference_energy if reference_energy > 0 else None
                )
            result["savings_at"][name][other] = values
        if BASELINE_YEAR in lines and name != BASELINE_YEAR and year_dsd.size:
            ref_slope, ref_intercept = lines[BASELINE_YEAR]
            reference_total = float(np.sum(ref_slope * year_dsd + ref_intercept))
            total = float(np.sum(slope * year_dsd + intercept))
            result["year_saving"][name] = (
                1.0 - total / reference_total if reference_total > 0 else None
            )
    return result


# ---------------------------------------------------------------------------------- figures
def representative_window(start_s: float, days: float) -> tuple[float, float]:
    """The week shown in the trajectory figures: the second week of the period (the first
    holds the start-up from the plant's initial state), or the whole period if shorter than
    two weeks."""
    if days >= 14.0:
        return start_s + 7.0 * DAY_S, start_s + 14.0 * DAY_S
    return start_s, start_s + days * DAY_S


def _window(data: Dataset, start_s: float, end_s: float) -> Dataset:
    rows = (data.time_s >= start_s) & (data.time_s < end_s)
    return data.select(rows)


_COLOURS = {
    BASELINE_YEAR: "lightsteelblue",
    "hysteresis": "tab:blue",
    "hysteresis_schedule": "tab:cyan",
    "armax": "tab:orange",
    "rf": "tab:green",
    "picnn": "tab:purple",
    "ficnn": "tab:pink",
    "oracle": "black",
}
_MARKERS = {
    BASELINE_YEAR: ".",
    "hysteresis": "o",
    "hysteresis_schedule": "s",
    "armax": "^",
    "rf": "v",
    "picnn": "D",
    "ficnn": "P",
    "oracle": "*",
}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_bedroom(
    runs: dict[str, Dataset],
    config: LoopConfig,
    room: str,
    window: tuple[float, float],
    path: Path,
    title: str,
) -> Path:
    """One room under every controller over ``window``: temperature with the comfort bounds,
    relative input, ambient temperature and GHI (the paper's experiment figures)."""
    import matplotlib.dates as mdates

    from buildmpc_ros.tools.report import comfort_bounds

    plt = _pyplot()
    figure, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True, height_ratios=[3, 2, 1.3, 1.3])
    weather = None
    for controller, data in runs.items():
        part = _window(data, *window)
        if len(part) == 0:
            continue
        when = (part.time_s * 1e3).astype("datetime64[ms]")
        index = part.room_index(room)
        colour = _COLOURS.get(controller)
        axes[0].plot(when, part.temperature_c[:, index], lw=1.1, color=colour, label=controller)
        axes[1].step(when, part.duty[:, index], where="post", lw=0.9, color=colour)
        if weather is None:
            weather = part
    if weather is not None:
        when = (weather.time_s * 1e3).astype("datetime64[ms]")
        lower, upper = comfort_bounds(weather, config.comfort)
        axes[0].step(when, lower[:, 0], "k--", where="post", lw=0.9, label="bounds")
        axes[0].step(when, upper[:, 0], "k--", where="post", lw=0.9)
        axes[2].plot(when, weather.ambient_c, color="tab:red", lw=1.0)
        axes[3].plot(when, weather.ghi_w_m2, color="tab:orange", lw=1.0)
    axes[0].set_ylabel(f"(a) {room} [°C]")
    axes[0].legend(loc="best", ncol=4, fontsize=8, framealpha=0.6)
    axes[1].set_ylabel("(b) relative input [-]")
    axes[1].set_ylim(-0.05, 1.05)
    axes[2].set_ylabel("(c) ambient [°C]")
    axes[3].set_ylabel("(d) GHI [W/m²]")
    locator = mdates.AutoDateLocator()
    axes[3].xaxis.set_major_locator(locator)
    axes[3].xaxis.set_major_formatter(mdates.ConciseDateFormatter(locator))
    for axis in axes:
        axis.grid(alpha=0.3)
    axes[0].set_title(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def plot_energy(
    samples: dict[str, DailySamples],
    analyses: dict[str, dict],
    period: str,
    path: Path,
) -> Path:
    """Daily energy against the degree solar days with each controller's regression line, one
    panel per scope (the paper's energy figures)."""
    plt = _pyplot()
    scopes = list(analyses)
    figure, axes = plt.subplots(1, len(scopes), figsize=(6.0 * len(scopes), 4.8), squeeze=False)
    label = "HDSD" if period == "heating" else "CDSD"
    for axis, scope in zip(axes[0], scopes, strict=True):
        analysis = analyses[scope]
        for controller in samples:
            dsd = np.asarray(analysis["dsd"].get(controller, []), dtype=float)
            energy = samples[controller].energy_kwh[scope]
            if dsd.size == 0:
                continue
            colour, marker = _COLOURS.get(controller), _MARKERS.get(controller, "o")
            size = 8 if controller == BASELINE_YEAR else 22
            axis.scatter(dsd, energy, s=size, color=colour, marker=marker, label=controller)
            line = analysis["lines"].get(controller, {})
            if "slope_kwh_per_dsd" in line:
                xs = np.array([line["dsd_min"], line["dsd_max"]])
                axis.plot(xs, line["slope_kwh_per_dsd"] * xs + line["intercept_kwh"], color=colour)
        reference = analysis.get("reference")
        axis.set_xlabel(f"{label} [K·d] (solar ratio of {reference or 'none'})")
        axis.set_ylabel(f"daily {period} energy, {scope} [kWh]")
        axis.set_title(f"{period}: {scope}")
        axis.grid(alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(fontsize=8)
        else:
            axis.text(0.5, 0.5, "no complete day", ha="center", transform=axis.transAxes)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def plot_summary(summaries: dict[tuple[str, str], dict], controllers: Sequence[str], path: Path):
    """Bars of period energy and comfort violation per controller and period."""
    plt = _pyplot()
    figure, axes = plt.subplots(2, 2, figsize=(11, 6.5), squeeze=False)
    for column, period in enumerate(PERIODS):
        names = [c for c in controllers if (c, period) in summaries]
        energy = [period_energy(summaries[(c, period)], period) for c in names]
        violation = [summaries[(c, period)]["violation_kh"] for c in names]
        colours = [_COLOURS.get(c) for c in names]
        axes[0][column].bar(names, energy, color=colours)
        axes[0][column].set_ylabel(f"{period} energy [kWh]")
        axes[1][column].bar(names, violation, color=colours)
        axes[1][column].set_ylabel("comfort violation [K·h]")
        for axis in (axes[0][column], axes[1][column]):
            axis.tick_params(axis="x", rotation=30, labelsize=8)
            axis.grid(alpha=0.3, axis="y")
        axes[0][column].set_title(period)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


# ----------------------------------------------------------------------------------- report
def _pct(value: float | None) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{100.0 * value:+.1f} %"


def _num(value: float | None, digits: int = 2) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _ms(value: float | None) -> str:
    return "–" if value is None else f"{1e3 * value:.1f}"


def command_line(explicit: Sequence[str]) -> str:
    """The command that reproduces the run (the options that differ from the defaults)."""
    return " ".join(["buildmpc", "compare", *explicit])


def kpi_table(summaries: dict[tuple[str, str], dict], controllers: Sequence[str], period: str):
    rows = [
        "| controller | energy kWh (meter) | energy kWh (true) | saving vs hysteresis "
        "| saving vs hysteresis_schedule | violation K·h (below / above) | max violation K "
        "| in bounds "
        "| solve median ms | solve p99 ms | fallback steps | run s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for controller in controllers:
        s = summaries.get((controller, period))
        if s is None:
            continue
        rows.append(
            f"| {controller} | {_num(period_energy(s, period))} "
            f"| {_num(period_energy(s, period, true=True))} "
            f"| {_pct(s['savings'].get('hysteresis'))} "
            f"| {_pct(s['savings'].get('hysteresis_schedule'))} "
            f"| {_num(s['violation_kh'])} ({_num(s['violation_below_kh'], 1)} / "
            f"{_num(s['violation_above_kh'], 1)}) | {_num(s['max_violation_k'])} "
            f"| {100.0 * s['share_in_bounds']:.1f} % "
            f"| {_ms(s['solve_time_median_s'])} | {_ms(s['solve_time_p99_s'])} "
            f"| {s['fallback_steps']} / {s['control_steps']} | {s['wall_s']:.0f} |"
        )
    return "\n".join(rows)


def oracle_table(summaries: dict[tuple[str, str], dict], controllers: Sequence[str], period: str):
    rows = [
        "| controller | energy − oracle kWh | relative | violation − oracle K·h "
        "| max violation − oracle K |",
        "|---|---:|---:|---:|---:|",
    ]
    for controller in controllers:
        s = summaries.get((controller, period))
        if s is None or "vs_oracle" not in s or controller in BASELINES:
            continue
        gap = s["vs_oracle"]
        rows.append(
            f"| {controller} | {gap['energy_kwh']:+.2f} | {_pct(gap['energy_rel'])} "
            f"| {gap['violation_kh']:+.2f} | {gap['max_violation_k']:+.2f} |"
        )
    return "\n".join(rows) if len(rows) > 2 else ""


def room_table(summaries: dict[tuple[str, str], dict], controllers: Sequence[str], period: str):
    """Energy and violation (below / above the bounds) per room."""
    first = next((summaries[(c, period)] for c in controllers if (c, period) in summaries), None)
    if first is None:
        return ""
    rooms = first["rooms"]["room_names"]
    key = f"{period}_energy_kwh"
    rows = [
        "| controller | " + " | ".join(f"{r} kWh, K·h below / above" for r in rooms) + " |",
        "|---|" + "---:|" * len(rooms),
    ]
    for controller in controllers:
        s = summaries.get((controller, period))
        if s is None:
            continue
        room = s["rooms"]
        cells = [
            f"{room[key][i]:.1f}, {room['violation_below_kh'][i]:.1f} / "
            f"{room['violation_above_kh'][i]:.1f}"
            for i in range(len(rooms))
        ]
        rows.append(f"| {controller} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def fallback_table(summaries: dict[tuple[str, str], dict], controllers: Sequence[str]) -> str:
    rows = ["| controller | period | reason | steps |", "|---|---|---|---:|"]
    for controller in controllers:
        for period in PERIODS:
            s = summaries.get((controller, period))
            if s is None:
                continue
            for reason, count in s["fallback_reasons"].items():
                rows.append(f"| {controller} | {period} | {reason} | {count} |")
    return "\n".join(rows) if len(rows) > 2 else "No fallback step in any run."


def regression_table(analysis: dict, controllers: Sequence[str], period: str) -> str:
    label = "HDD" if period == "heating" else "CDD"
    dsd = "HDSD" if period == "heating" else "CDSD"
    points = [f"{p:g}" for p in SAVINGS_AT_DSD]
    reference = analysis["reference"]
    header = (
        f"| controller | days | θ_{label} kWh/(K·d) | θ_sol kWh/(kWh/m²) | c kWh | R² "
        f"| {dsd} range (common axis) | R² (common axis) "
        + "".join(f"| saving vs {reference} at {p} {dsd} " for p in points)
        + f"| saving vs {reference} regression on the run's days "
        + f"| saving over {reference}'s days |"
    )
    rows = [header, "|---|" + "---:|" * (9 + len(points))]
    for controller in (BASELINE_YEAR, *controllers):
        fit = analysis["fits"].get(controller)
        if fit is None:
            continue
        line = analysis["lines"].get(controller, {})
        saving = analysis["savings_at"].get(controller, {}).get(reference, {})
        if "error" in fit:
            cells = f"| {controller} | – | – | – | – | – "
        else:
            cells = (
                f"| {controller} | {fit['days']} | {fit['theta_dd_kwh_per_kd']:.3f} "
                f"| {fit['theta_sol_kwh_per_kwh_m2']:.3f} | {fit['c_kwh']:.2f} "
                f"| {_num(fit['r2'])} "
            )
        if "slope_kwh_per_dsd" in line:
            span = f"{line['dsd_min']:.1f} – {line['dsd_max']:.1f}"
            cells += f"| {span} | {_num(line['r2'])} "
        else:
            cells += "| – | – "
        for point in points:
            value = saving.get(point)
            extrapolated = "slope_kwh_per_dsd" in line and not (
                line["dsd_min"] <= float(point) <= line["dsd_max"]
            )
            cells += f"| {_pct(value)}{' (extrap.)' if value is not None and extrapolated else ''} "
        cells += f"| {_pct(analysis['own_days_saving'].get(controller))} "
        cells += f"| {_pct(analysis['year_saving'].get(controller))} "
        rows.append(cells + "|")
    return "\n".join(rows)


def reading(
    summaries: dict[tuple[str, str], dict],
    analyses: dict[str, dict],
    controllers: Sequence[str],
) -> list[str]:
    """Sentences that read the numbers (generated, so a rerun keeps them true)."""
    lines: list[str] = []
    mpcs = [c for c in controllers if c in MODEL_FAMILIES or c == "oracle"]
    for period in PERIODS:
        parts = []
        for controller in mpcs:
            s = summaries.get((controller, period))
            if s is None:
                continue
            saving = s["savings"].get("hysteresis")
            schedule = s["savings"].get("hysteresis_schedule")
            parts.append(
                f"{controller} {_pct(saving)} vs hysteresis / {_pct(schedule)} vs "
                f"hysteresis_schedule at {_num(s['violation_kh'])} K·h"
            )
        base = summaries.get(("hysteresis", period))
        if parts and base is not None:
            sched = summaries.get(("hysteresis_schedule", period))
            sched_text = (
                f", hysteresis_schedule {_num(period_energy(sched, period))} kWh at "
                f"{_num(sched['violation_kh'])} K·h"
                if sched is not None
                else ""
            )
            lines.append(
                f"- **{period.capitalize()}** (baseline hysteresis "
                f"{_num(period_energy(base, period))} kWh at {_num(base['violation_kh'])} K·h"
                f"{sched_text}); savings (positive: less energy than the baseline): "
                + "; ".join(parts)
                + "."
            )
    if any(("oracle", p) in summaries for p in PERIODS) and any(
        c in MODEL_FAMILIES for c in controllers
    ):
        lines.append(
            "- Distance to the oracle ('close' means within ±10 % of its energy and at most "
            "0.5 K·h/day more comfort violation than it):"
        )
    for period in PERIODS:
        oracle = summaries.get(("oracle", period))
        if oracle is None:
            continue
        for controller in controllers:
            s = summaries.get((controller, period))
            if s is None or controller not in MODEL_FAMILIES:
                continue
            gap = s["vs_oracle"]
            per_day = gap["violation_kh"] / max(s["days"], 1e-9)
            close = (
                gap["energy_rel"] is not None and abs(gap["energy_rel"]) <= 0.10 and per_day <= 0.5
            )
            verdict = "close to the oracle" if close else "not close to the oracle"
            lines.append(
                f"  - {period}, {controller}: {verdict} (energy {_pct(gap['energy_rel'])}, "
                f"violation {gap['violation_kh']:+.2f} K·h = {per_day:+.2f} K·h/day)."
            )
    for period in PERIODS:
        analysis = analyses.get(period)
        if not analysis:
            continue
        label = "HDSD" if period == "heating" else "CDSD"
        r2 = [
            (c, f["r2"])
            for c, f in analysis["fits"].items()
            if c != BASELINE_YEAR and f.get("r2") is not None and math.isfinite(f["r2"])
        ]
        if not r2:
            lines.append(f"- {period}: too few complete days for the {label} regressions.")
            continue
        weakest = min(r2, key=lambda item: item[1])
        reference = analysis["reference"]
        ref_fit = analysis["fits"].get(reference, {})
        lines.append(
            f"- {period} {label} regressions: R² of the controllers' full fits from "
            f"{_num(weakest[1])} ({weakest[0]}) to {_num(max(v for _, v in r2))} over "
            f"{analysis['fits'][weakest[0]]['days']} days; the common axis takes the solar "
            f"ratio of {reference} ({ref_fit.get('days', '–')} days, R² "
            f"{_num(ref_fit.get('r2'))}). A few weeks of one season span a narrow range of "
            "degree days, in which daily degree days and irradiation go together, so θ_DD "
            "and θ_sol of a short run are poorly separated (even of the wrong sign) and "
            "savings at fixed degree solar days outside the observed range are "
            "extrapolations."
        )
        own = analysis.get("own_days_saving", {})
        if own:
            lines.append(
                f"  - Against the {reference} regression on each run's own days: "
                + "; ".join(f"{c} {_pct(v)}" for c, v in own.items() if c in controllers)
                + ". The hysteresis run is the same controller as the training baseline: "
                "its value is the error of this estimate, not a saving."
            )
        year = analysis.get("year_saving", {})
        if year:
            lines.append(
                f"  - Applied to every {period} day of {reference} (the paper's estimate "
                "over its whole measurement period): "
                + "; ".join(f"{c} {_pct(v)}" for c, v in year.items() if c in controllers)
                + f" against {reference}. This extrapolates each run's line, fitted on a "
                "few days, over the whole season; the hysteresis entry (the same controller) "
                "shows how far off that can be."
            )
    for family in ("picnn", "ficnn"):
        s = summaries.get((family, "heating"))
        oracle = summaries.get(("oracle", "heating"))
        if s is None or oracle is None:
            continue
        cool = summaries.get((family, "cooling"))
        cool_gap = cool["vs_oracle"]["violation_kh"] if cool and "vs_oracle" in cool else None
        lines.append(
            f"- {family} in heating: violation {s['vs_oracle']['violation_kh']:+.2f} K·h and "
            f"energy {_pct(s['vs_oracle']['energy_rel'])} against the oracle (cooling: "
            f"{_num(cool_gap)} K·h, energy "
            f"{_pct(cool['vs_oracle']['energy_rel']) if cool and 'vs_oracle' in cool else '–'}"
            "). In heating the binding lower comfort bound is a non-convex constraint for an "
            "ICNN (the convexity caveat); the solver replaces it by its tangent, a convex inner "
            "restriction, and iterates (convex-concave procedure), so a plan is feasible for "
            "the model but may heat more than the model's optimum and ends at a stationary "
            "point, not necessarily the optimum. The paper ran no ICNN heating experiments "
            "for this reason."
        )
    return lines


def write_report(
    path: Path,
    options: CompareOptions,
    command: str,
    wall: dict[str, float],
    training: dict,
    models: dict[str, dict],
    summaries: dict[tuple[str, str], dict],
    analyses: dict[str, dict[str, dict]],
    figures: dict[str, Any],
    controllers: Sequence[str],
) -> Path:
    """``report.md``: command, wall time, tables, figures and a reading of the numbers."""
    out = path.parent
    rel = lambda p: Path(p).relative_to(out).as_posix()  # noqa: E731
    count = int(wall.get("runs_reused", 0))
    reused = (
        f" ({count} of {len(summaries)} runs taken from the records of an identical earlier "
        "run with `--reuse-runs`)"
        if count
        else ""
    )
    lines = [
        "# Closed-loop comparison of the controllers",
        "",
        "Generated by `buildmpc compare` (paper: sections *Example closed-loop experiments* "
        "and *Energy consumption*).",
        "",
        "```",
        command,
        "```",
        "",
        f"Wall time: {wall['total_s']:.0f} s in total (training set "
        f"{wall['training_set_s']:.0f} s{' from the cache' if training['cached'] else ''}, "
        f"models {wall['models_s']:.0f} s"
        f"{' from the cache' if models and all(m.get('cached') for m in models.values()) else ''}"
        f", closed-loop runs {wall['runs_s']:.0f} s{reused}, analysis and figures "
        f"{wall['analysis_s']:.0f} s) with {options.jobs} worker process(es) on "
        f"{os.cpu_count()} cores. The wall time of each run is in the column *run s*.",
        "",
        "## Setup",
        "",
    ]
    chunks = ", ".join(
        f"{days:g} days from {format_time(start)}" for start, days in options.training_chunks()
    )
    lines += [
        f"- Training set: the building under its hysteresis baseline (occupant set points), "
        f"{chunks}, seed {options.seed}; {training['rows']} rows of 30 min; heat-meter mode "
        f"rows: {training['mode_rows']}.",
        f"- Evaluation: {options.days:g} days from {options.heating_start} (heating) and "
        f"{options.days:g} days from {options.cooling_start} (cooling), seed "
        f"{options.eval_seed}, every controller from the same initial plant state and "
        "weather. The mode is the building's own seasonal switch (auto); the heat meter "
        "reported, in rows per mode: "
        + "; ".join(
            f"{p} {summaries[(c, p)]['mode_rows']}"
            for p in PERIODS
            for c in controllers[:1]
            if (c, p) in summaries
        )
        + ".",
        "- The weather is one typical meteorological year read periodically, so the training "
        "year and the evaluation periods share the weather file (the same days of the year "
        "repeat); they do not share the closed-loop trajectories, which depend on the "
        "controller.",
        "- Forecasts are perfect (error model none) for every MPC, as for the oracle; the "
        "paper's experiments used real forecasts.",
        "- MPC: horizon 12 steps × 30 min = 6 h, R = 1, λ = 100 (the paper's experiments); "
        "the comfort bounds and set points are the defaults of the building configuration "
        "(nothing tuned here).",
        "- Oracle: the same MPC problem with the plant's own linearised model from the true "
        "state; the bound on what a data-driven MPC can reach in this loop.",
        "- hysteresis: the building's baseline (occupant set point 22 °C heating, 24 °C "
        "cooling, band 1 K); hysteresis_schedule: the same law following the comfort "
        "schedule, which tells savings from prediction apart from savings from the relaxed "
        "daytime bounds.",
        "- Energies: *meter* is the per-room estimate of the energy estimator (what the "
        "heat meter sees, split by design mass flow); *true* is the hydronic energy the "
        "plant really delivered. Savings use the meter energy of the period's mode.",
        "",
        "## Models",
        "",
        "| model | hyperparameters | degrees of freedom | fit time s | one-step training RMSE °C |",
        "|---|---|---:|---:|---|",
    ]
    for family, info in models.items():
        rmse = ", ".join(f"{k} {v:.3f}" for k, v in info["train_rmse_c"].items())
        hyper = ", ".join(f"{k}={v}" for k, v in info["hyperparameters"].items())
        cached = " (cached)" if info.get("cached") else ""
        lines.append(
            f"| {family} | {hyper} | {info['dof']} | {info['fit_time_s']:.1f}{cached} | {rmse} |"
        )
    for period in PERIODS:
        if not any((c, period) in summaries for c in controllers):
            continue
        lines += [
            "",
            f"## {period.capitalize()} period",
            "",
            kpi_table(summaries, controllers, period),
        ]
        lines += ["", "Per room:", "", room_table(summaries, controllers, period)]
        table = oracle_table(summaries, controllers, period)
        if table:
            lines += ["", "Distance to the oracle:", "", table]
        for scope, analysis in analyses.get(period, {}).items():
            if analysis["reference"] is None:
                lines += [
                    "",
                    f"No degree-solar-day regression ({scope}): fewer than 3 complete local "
                    "days, or days too alike to fit.",
                ]
                continue
            lines += [
                "",
                f"{'HDSD' if period == 'heating' else 'CDSD'} regression of the daily energy "
                f"({scope}; base {analysis['base_c']:g} °C; common axis with the solar ratio "
                f"of {analysis['reference'] or 'none'}):",
                "",
                regression_table(analysis, controllers, period),
            ]
        if period in figures.get("energy", {}):
            lines += ["", f"![{period} energy]({rel(figures['energy'][period])})"]
        if period in figures.get("bedroom", {}):
            lines += [
                "",
                f"Representative week ({figures['window'][period]}), bedroom_1 under every "
                "controller:",
                "",
                f"![{period} bedroom_1]({rel(figures['bedroom'][period])})",
            ]
        runs = figures.get("runs", {}).get(period, {})
        if runs:
            lines += [
                "",
                "Every room, per controller: "
                + ", ".join(f"[{c}]({rel(p)})" for c, p in runs.items()),
            ]
    lines += ["", "## Fallbacks", "", fallback_table(summaries, controllers)]
    if "summary" in figures:
        lines += ["", f"![summary]({rel(figures['summary'])})"]
    lines += [
        "",
        "## Reading",
        "",
        "The paper measured 26-49 % savings of MPC against its baseline (HDSD/CDSD "
        "regressions over 156 experiment days in two bedrooms). Here, on the simulated "
        "apartment:",
        "",
        *reading(summaries, {p: a.get("total") for p, a in analyses.items()}, controllers),
        "",
        "Numbers: `results.json` (everything, per room), `summary.csv` (one row per "
        "controller and period).",
        "",
    ]
    text = "\n".join(lines)
    # Notes written by hand below the marker survive a regeneration of the report.
    if path.is_file():
        previous = path.read_text()
        if NOTES_MARKER in previous:
            text += "\n" + previous[previous.index(NOTES_MARKER) :]
    path.write_text(text)
    return path


def write_csv(path: Path, summaries: dict[tuple[str, str], dict], controllers: Sequence[str]):
    columns = [
        "controller",
        "period",
        "days",
        "heating_kwh",
        "cooling_kwh",
        "true_heating_kwh",
        "true_cooling_kwh",
        "saving_vs_hysteresis",
        "saving_vs_hysteresis_schedule",
        "violation_kh",
        "violation_below_kh",
        "violation_above_kh",
        "max_violation_k",
        "share_in_bounds",
        "solve_time_median_s",
        "solve_time_p99_s",
        "fallback_steps",
        "control_steps",
        "energy_minus_oracle_kwh",
        "violation_minus_oracle_kh",
        "wall_s",
    ]
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        for period in PERIODS:
            for controller in controllers:
                s = summaries.get((controller, period))
                if s is None:
                    continue
                gap = s.get("vs_oracle", {})
                values = {
                    **s,
                    "saving_vs_hysteresis": s["savings"].get("hysteresis"),
                    "saving_vs_hysteresis_schedule": s["savings"].get("hysteresis_schedule"),
                    "energy_minus_oracle_kwh": gap.get("energy_kwh"),
                    "violation_minus_oracle_kh": gap.get("violation_kh"),
                }
                writer.writerow(["" if values[c] is None else values[c] for c in columns])
    return path


# ------------------------------------------------------------------------------------- main
@dataclass
class CompareResult:
    summaries: dict[tuple[str, str], dict]
    analyses: dict[str, dict[str, dict]]
    models: dict[str, dict]
    report: Path
    wall: dict[str, float] = field(default_factory=dict)


def compare(
    options: CompareOptions, command: str = "buildmpc compare", log: Callable[[str], None] = print
) -> CompareResult:
    """Train, run, analyse and report (see the module documentation)."""
    from buildmpc_ros.tools.report import plot_run

    started = time.perf_counter()
    config = LoopConfig()
    output = options.output
    output.mkdir(parents=True, exist_ok=True)
    figures_dir = output / "figures"
    # Figures of an earlier run with other controllers must not linger beside the new ones.
    for pattern in ("run_*.png", "energy_*.png", "bedroom_1_*.png", "summary.png"):
        for stale in figures_dir.glob(pattern):
            stale.unlink()
    wall: dict[str, float] = {}

    phase = time.perf_counter()
    train_data, training = training_dataset(config, options, log)
    training["rows"] = len(train_data)
    training["mode_rows"] = mode_counts(train_data)
    wall["training_set_s"] = time.perf_counter() - phase

    phase = time.perf_counter()
    models, model_paths = train_models(config, options, training["path"], log)
    wall["models_s"] = time.perf_counter() - phase

    phase = time.perf_counter()
    tasks = [
        RunTask(
            controller=controller,
            period=period,
            start_s=options.period_start_s(period),
            days=float(options.days),
            seed=options.eval_seed,
            model_path=model_paths.get(controller),
        )
        for controller in options.controllers
        for period in PERIODS
    ]
    tasks = [
        replace(t, record_path=str(options.cache / "runs" / run_key(config, t))) for t in tasks
    ]
    reused = [t for t in tasks if options.reuse_runs and _has_record(t)]
    todo = sorted((t for t in tasks if t not in reused), key=lambda t: _cost_rank(t.controller))
    if reused:
        log(f"closed loop   {len(reused)} runs reused from {options.cache / 'runs'}")
    log(f"closed loop   {len(todo)} runs of {options.days:g} days, {options.jobs} job(s)")
    outputs = [load_run(Path(t.record_path)) for t in reused]
    outputs += run_parallel(run_task, todo, options.jobs, "closed-loop runs", options.progress)
    wall["runs_s"] = time.perf_counter() - phase
    wall["runs_reused"] = len(reused)

    phase = time.perf_counter()
    runs = {(o.controller, o.period): o for o in outputs}
    summaries = {key: run_summary(runs[key], config) for key in _table_order(runs, options)}
    add_comparisons(summaries)
    timezone = config.comfort.timezone or "UTC"
    analyses: dict[str, dict[str, dict]] = {}
    samples_json: dict[str, dict] = {}
    figures: dict[str, Any] = {"energy": {}, "bedroom": {}, "runs": {}, "window": {}}
    for period in PERIODS:
        present = [c for c in options.controllers if (c, period) in runs]
        samples = {BASELINE_YEAR: daily_samples(train_data, PERIOD_MODES[period], timezone)}
        samples |= {
            c: daily_samples(runs[(c, period)].dataset, PERIOD_MODES[period], timezone)
            for c in present
        }
        samples_json[period] = {c: s.to_dict() for c, s in samples.items()}
        analyses[period] = {
            scope: degree_day_analysis(samples, period, scope) for scope in ("total", "bedroom_1")
        }
        figures["energy"][period] = plot_energy(
            samples, analyses[period], period, figures_dir / f"energy_{period}.png"
        )
        window = representative_window(options.period_start_s(period), options.days)
        figures["window"][period] = (
            f"{format_time(window[0])[:16]} to {format_time(window[1])[:16]} UTC"
        )
        figures["bedroom"][period] = plot_bedroom(
            {c: runs[(c, period)].dataset for c in present},
            config,
            "bedroom_1",
            window,
            figures_dir / f"bedroom_1_{period}.png",
            f"bedroom_1, {period}, every controller",
        )
        figures["runs"][period] = {}
        for controller in present:
            part = _window(runs[(controller, period)].dataset, *window)
            if len(part) == 0:
                continue
            figures["runs"][period][controller] = plot_run(
                part,
                config.comfort,
                figures_dir / f"run_{period}_{controller}.png",
                title=f"{controller}, {period}, {figures['window'][period]}",
            )
    figures["summary"] = plot_summary(summaries, options.controllers, figures_dir / "summary.png")
    wall["analysis_s"] = time.perf_counter() - phase
    wall["total_s"] = time.perf_counter() - started

    payload = {
        "command": command,
        "options": {
            "train_start": options.train_start,
            "train_days": options.train_days,
            "seed": options.seed,
            "eval_seed": options.eval_seed,
            "heating_start": options.heating_start,
            "cooling_start": options.cooling_start,
            "days": options.days,
            "controllers": list(options.controllers),
            "quick": options.quick,
            "jobs": options.jobs,
            "training_chunks": [
                {"start": format_time(s), "days": d} for s, d in options.training_chunks()
            ],
            "mpc": {"input_weight": 1.0, "slack_weight": 100.0, "horizon_steps": 12},
            "degree_day_base_c": DEGREE_DAY_BASE_C,
        },
        "wall_s": wall,
        "training_set": {k: v for k, v in training.items() if k != "path"}
        | {"file": Path(training["path"]).name},
        "models": models,
        "runs": [summaries[key] for key in summaries],
        "degree_solar_days": analyses,
        "daily": samples_json,
    }
    (output / "results.json").write_text(json.dumps(_jsonable(payload), indent=1) + "\n")
    write_csv(output / "summary.csv", summaries, options.controllers)
    report = write_report(
        output / "report.md",
        options,
        command,
        wall,
        training,
        models,
        summaries,
        analyses,
        figures,
        options.controllers,
    )
    log(f"report        {report} ({wall['total_s']:.0f} s)")
    return CompareResult(summaries, analyses, models, report, wall)


def _has_record(task: RunTask) -> bool:
    stem = Path(task.record_path)
    return stem.with_suffix(".csv").is_file() and stem.with_suffix(".json").is_file()


def _table_order(runs: dict[tuple[str, str], RunOutput], options: CompareOptions):
    return [(c, p) for p in PERIODS for c in options.controllers if (c, p) in runs]


def train_models(
    config: LoopConfig, options: CompareOptions, dataset_path: str, log: Callable[[str], None]
) -> tuple[dict[str, dict], dict[str, str]]:
    """Fit (or take from the cache) the model of every MPC controller.

    Returns the fit summaries by family and the model file of each family.
    """
    data_key = Path(dataset_path).stem.rsplit("_", 1)[-1]
    tasks, summaries, paths = [], {}, {}
    for family in options.families:
        hyper = model_hyperparameters(family, options.quick, config.horizon_steps, options.seed)
        path = options.cache / "models" / f"{family}_{data_key}_{_digest(hyper)}.npz"
        paths[family] = str(path)
        info = path.with_suffix(".json")
        if path.is_file() and info.is_file():
            summaries[family] = json.loads(info.read_text()) | {"cached": True}
            log(f"model         {family}: {path} (cached)")
            continue
        tasks.append(TrainTask(family, hyper, dataset_path, str(path)))
    if tasks:
        names = ", ".join(t.family for t in tasks)
        log(f"models        training {names}, {options.jobs} job(s)")
        # The forest is the longest fit: first, so that the others share the other worker.
        tasks.sort(key=lambda t: ("rf", "picnn", "ficnn", "armax").index(t.family))
        for summary in run_parallel(train_task, tasks, options.jobs, "training", options.progress):
            summaries[summary["family"]] = summary | {"cached": False}
    return {f: summaries[f] for f in options.families}, paths


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# -------------------------------------------------------------------------------------- CLI
def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compare",
        help="closed-loop comparison of the controllers (energy, comfort, HDSD/CDSD)",
        description="Train the paper's models on a year of baseline operation, run every "
        "controller in closed loop for a heating and a cooling period, and write a report "
        "(tables, HDSD/CDSD regressions, figures) to the output folder.",
    )
    parser.add_argument(
        "--train-start", help=f"training run start (default {DEFAULTS['train_start']})"
    )
    parser.add_argument(
        "--train-days",
        type=float,
        help=f"training days (default {DEFAULTS['train_days']:g}; "
        f"{QUICK_TRAIN_DAYS:g} per period with --quick)",
    )
    parser.add_argument("--seed", type=int, help="training noise seed; evaluation uses seed + 1")
    parser.add_argument(
        "--heating-start",
        help=f"start of the heating period, ISO date (default {DEFAULTS['heating_start']})",
    )
    parser.add_argument(
        "--cooling-start",
        help=f"start of the cooling period, ISO date (default {DEFAULTS['cooling_start']})",
    )
    parser.add_argument(
        "--days",
        type=float,
        help=f"days per evaluation period (default {DEFAULTS['days']:g}; "
        f"{QUICK_DAYS:g} with --quick)",
    )
    parser.add_argument(
        "--controllers",
        help=f"comma-separated subset of {','.join(CONTROLLERS)} (default all; with --quick "
        f"{','.join(QUICK_CONTROLLERS)})",
    )
    parser.add_argument("--output", type=Path, help=f"report folder (default {DEFAULTS['output']})")
    parser.add_argument(
        "--cache",
        type=Path,
        help=f"folder of the cached training set and models (default {DEFAULTS['cache']})",
    )
    parser.add_argument(
        "--quick", action="store_true", help="short training and periods, small models (tests)"
    )
    parser.add_argument("--jobs", type=int, help=f"worker processes (default {DEFAULTS['jobs']})")
    parser.add_argument(
        "--reuse-runs",
        action="store_true",
        help="take closed-loop runs from the records of an identical earlier run in the cache "
        "(the records do not know the code version that made them)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(handler=handle)


_FLAGS = (
    "train_start",
    "train_days",
    "seed",
    "heating_start",
    "cooling_start",
    "days",
    "controllers",
    "output",
    "cache",
    "jobs",
)


def options_from_args(args: argparse.Namespace) -> tuple[CompareOptions, list[str]]:
    """The options, and the command-line words that set them (for the report)."""
    quick = bool(args.quick)
    values: dict[str, Any] = {}
    explicit: list[str] = ["--quick"] if quick else []
    for name in _FLAGS:
        value = getattr(args, name)
        if value is None:
            continue
        text = f"{value:g}" if isinstance(value, float) else str(value)
        explicit += [f"--{name.replace('_', '-')}", text]
        values[name] = value
    if "controllers" in values:
        values["controllers"] = tuple(
            c.strip() for c in values["controllers"].split(",") if c.strip()
        )
    elif quick:
        values["controllers"] = QUICK_CONTROLLERS
    if quick:
        values.setdefault("train_days", QUICK_TRAIN_DAYS)
        values.setdefault("days", QUICK_DAYS)
    options = CompareOptions(
        quick=quick, progress=not args.no_progress, reuse_runs=bool(args.reuse_runs), **values
    )
    return options, explicit


def handle(args: argparse.Namespace) -> int:
    options, explicit = options_from_args(args)
    compare(options, command=command_line(explicit))
    return 0
