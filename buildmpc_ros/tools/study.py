"""``buildmpc study``: the paper's sample-efficiency study (section "Numerical case study").

Protocol:

1. Data: a year of normal operation of the simulated apartment under the hysteresis baseline
   (occupant set points, the building's own heating/cooling switch), the shipped weather year
   (:func:`~buildmpc_ros.core.weather.default_weather`); generated with
   :func:`~buildmpc_ros.core.simulation.simulate` and cached as a dataset CSV, or given with
   ``--data``.
2. Weekly folds: week ``w`` holds the rows with ``7 d · w <= t - t_first < 7 d · (w + 1)``;
   weeks with less than half of a full week of rows (the last day of a 365-day year) are not
   used.
3. For each repetition and training size S (weeks): S weeks drawn at random (seeded by the
   study seed, the repetition and S, the same draw for every model), a model fitted on them,
   and validated on all other weeks by the mean squared error of the one-hour open-loop
   prediction (2 steps of 30 min, the mean over both steps, all valid start rows and all rooms;
   the value of :func:`~buildmpc_ros.core.models.evaluation.open_loop_mse` with ``steps=2``),
   driven by the inputs recorded in the validation data.
4. Median and 16/84 % percentiles over the repetitions, per model and size.

``--resume`` reuses the fits recorded in ``OUTPUT/fits.csv`` by an earlier run of the same
study (same data, same model settings, same draws and seeds), so a study can be extended
(more repetitions, more models) or its report rewritten without refitting; as every task is
deterministic, the numbers are those of a fresh run.

``--repetitions-cap MODEL=N`` runs an expensive model for the first N repetitions only (the
same draws as the other models' first N), to fit a study into a time budget.

Every (repetition, size, model) is one task with its own seeds; tasks run in worker
processes (one BLAS and one torch thread each), so the numbers do not depend on ``--jobs``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
import warnings
import zlib
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, Dataset

WEEK_S = 7 * 86400.0
HOUR_STEPS = 2
DEFAULT_SIZES = (1, 2, 4, 8, 16, 32)
DEFAULT_FAMILIES = ("armax", "rf", "picnn")
QUICK_DAYS = 21
QUICK_SIZES = (1, 2)
QUICK_REPETITIONS = 2
PERCENTILES = (16.0, 50.0, 84.0)


@dataclass(frozen=True)
class StudyModel:
    """One model of the study.

    Attributes
    ----------
    name : str
        Key in the tables and files.
    label : str
        Legend text.
    family : str
    hyperparameters : dict
        Keyword arguments of the model class (``seed`` is set per task where the family
        takes one).
    """

    name: str
    label: str
    family: str
    hyperparameters: dict[str, Any] = field(default_factory=dict)

    @property
    def seeded(self) -> bool:
        return self.family != "armax"

    @property
    def cost(self) -> float:
        """Rough relative fit cost per training week (orders the tasks for load balance)."""
        if self.family in ("picnn", "ficnn"):
            return 10.0
        if self.family == "rf":
            return 2.0
        return 2.0 if self.hyperparameters.get("fit_method") == "lasso" else 0.1


def paper_models(quick: bool = False) -> dict[str, StudyModel]:
    """The models of the paper's first figure (and FICNN), keyed by family.

    ARMAX: δ = 3, τ = 9, actuator energy, NNLS (positive coefficients). RF: 200 trees, 200
    samples per leaf, per-step forests up to one hour. PICNN/FICNN: the core's defaults (two
    hidden layers of 12, about 1200 parameters per room; the paper: about 1000). ``quick``:
    small forests and networks for tests.
    """
    rf: dict[str, Any] = {"n_trees": 200, "min_samples_leaf": 200}
    icnn: dict[str, Any] = {}
    if quick:
        rf = {"n_trees": 8, "min_samples_leaf": 50}
        icnn = {"hidden": (6,), "epochs": 15, "patience": 5}
    armax = {"delta": 3, "tau": 9, "actuator": "energy", "fit_method": "nnls"}
    return {
        "armax": StudyModel("armax", "ARMAX (positive, energy)", "armax", armax),
        "rf": StudyModel(
            "rf",
            "RF (linear leaves)",
            "rf",
            {**rf, "horizon_max": HOUR_STEPS, "n_jobs": 1, "actuator": "energy"},
        ),
        "picnn": StudyModel("picnn", "PICNN", "picnn", {**icnn, "actuator": "energy"}),
        "ficnn": StudyModel("ficnn", "FICNN", "ficnn", {**icnn, "actuator": "energy"}),
    }


def armax_variants() -> list[StudyModel]:
    """The paper's second figure (three actuator inputs without positivity, energy with
    positivity) and, beyond the paper, positivity with stability and the positive Lasso."""
    base = {"delta": 3, "tau": 9}
    return [
        StudyModel(
            "armax_energy_lstsq",
            "energy, no positivity",
            "armax",
            {**base, "actuator": "energy", "fit_method": "lstsq"},
        ),
        StudyModel(
            "armax_valve_lstsq",
            "valve, no positivity",
            "armax",
            {**base, "actuator": "valve", "fit_method": "lstsq"},
        ),
        StudyModel(
            "armax_valve_supply_lstsq",
            "valve x (supply - room), no positivity",
            "armax",
            {**base, "actuator": "valve_supply", "fit_method": "lstsq"},
        ),
        StudyModel(
            "armax",
            "energy, positive (NNLS)",
            "armax",
            {**base, "actuator": "energy", "fit_method": "nnls"},
        ),
        StudyModel(
            "armax_stable",
            "energy, positive + stable",
            "armax",
            {**base, "actuator": "energy", "fit_method": "nnls", "stable": True},
        ),
        StudyModel(
            "armax_lasso",
            "energy, positive Lasso",
            "armax",
            {**base, "actuator": "energy", "fit_method": "lasso"},
        ),
    ]


# ---------------------------------------------------------------------- data
@dataclass
class StudyData:
    """The data set of the study and where it came from."""

    dataset: Dataset
    source: dict[str, Any]


def generated_data(
    year_start: str,
    days: float,
    seed: int,
    cache_dir: Path | None,
    progress: bool = False,
) -> StudyData:
    """Normal operation under the hysteresis baseline, from the cache when present."""
    from buildmpc_ros.bags.dataset import load_dataset_csv, save_dataset_csv
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.config import LoopConfig, parse_time
    from buildmpc_ros.core.simulation import simulate
    from buildmpc_ros.core.weather import default_weather

    start_s = parse_time(year_start)
    weather = default_weather()
    source = {
        "kind": "simulated",
        "building": "default apartment (LoopConfig())",
        "controller": "hysteresis baseline, occupant set points, mode auto",
        "start": year_start,
        "days": days,
        "seed": seed,
        "weather": weather.source,
    }
    cache = None
    if cache_dir is not None:
        cache = cache_dir / f"baseline_{year_start[:10]}_{days:g}d_seed{seed}.csv"
        source["cache_file"] = cache.name
        if cache.is_file():
            source["cached"] = True
            return StudyData(load_dataset_csv(cache), source)
    from buildmpc_ros.tools.progress import SimProgress

    config = LoopConfig()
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
    source["cached"] = False
    source["simulation_wall_s"] = time.perf_counter() - began
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        save_dataset_csv(result.dataset, cache)
    return StudyData(result.dataset, source)


def week_index(data: Dataset) -> np.ndarray:
    """(K,) week of every row, counted from the first row; -1 for rows of weeks with less than
    half of a full week of rows (not used)."""
    if len(data) == 0:
        raise ValueError("the data set is empty")
    offset = data.time_s - np.nanmin(data.time_s)
    week = np.floor(offset / WEEK_S).astype(np.int64)
    counts = np.bincount(week)
    full = WEEK_S / data.step_s
    usable = counts >= 0.5 * full
    return np.where(usable[week], week, -1)


def training_weeks(weeks: np.ndarray, size: int, repetition: int, seed: int) -> np.ndarray:
    """The ``size`` training weeks of a repetition (sorted), the same for every model."""
    rng = np.random.default_rng([int(seed), int(repetition), int(size)])
    return np.sort(rng.choice(weeks, size=size, replace=False))


def task_seed(seed: int, repetition: int, size: int, model: str) -> int:
    """Seed of a model fit, from the study seed, the repetition, the size and the model."""
    sequence = np.random.SeedSequence(
        [int(seed), int(repetition), int(size), zlib.crc32(model.encode())]
    )
    return int(sequence.generate_state(1)[0] % (2**31 - 1))


# ---------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class Task:
    model: StudyModel
    size: int
    repetition: int
    weeks: tuple[int, ...]
    seed: int


_WORKER: dict[str, Any] = {}


def _init_worker(data: Dataset, week: np.ndarray, uses_torch: bool) -> None:
    """Worker set-up: the data once per process, one thread for BLAS and torch."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)
    if uses_torch:
        import torch

        torch.set_num_threads(1)
    _WORKER["data"] = data
    _WORKER["week"] = week


def run_task(task: Task) -> dict[str, Any]:
    """Fit and validate one model on one draw (uses the worker's data)."""
    from buildmpc_ros.core.models.evaluation import make_model
    from buildmpc_ros.tools.train import mean_square, open_loop_errors

    data: Dataset = _WORKER["data"]
    week: np.ndarray = _WORKER["week"]
    is_training = np.isin(week, task.weeks)
    is_validation = (week >= 0) & ~is_training
    parameters = dict(task.model.hyperparameters)
    if task.model.seeded:
        parameters["seed"] = task.seed
    row: dict[str, Any] = {
        "model": task.model.name,
        "size_weeks": task.size,
        "repetition": task.repetition,
        "training_weeks": " ".join(str(w) for w in task.weeks),
        "seed": task.seed if task.model.seeded else "",
        "error": "",
    }
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = make_model(task.model.family, data.room_names, data.step_s, **parameters)
            fit = model.fit(data.select(is_training))
            error = open_loop_errors(model, data.select(is_validation), HOUR_STEPS)
    except (ValueError, RuntimeError) as failure:
        # A fit that fails (too few rows, a solver that gives up) is recorded, not fatal.
        row.update(mse_c2=math.nan, mse_end_c2=math.nan, dof=0, fit_time_s=math.nan)
        row["error"] = str(failure).splitlines()[0]
        for room in data.room_names:
            row[f"mse_c2[{room}]"] = math.nan
        return row
    row["mse_c2"] = mean_square(error)
    row["mse_end_c2"] = mean_square(error[:, -1])
    for i, room in enumerate(data.room_names):
        row[f"mse_c2[{room}]"] = mean_square(error[..., i])
    row["dof"] = int(fit.dof)
    # e.g. a coordinate descent that stopped at its iteration limit
    messages = dict.fromkeys(
        f"{w.category.__name__}: {str(w.message).splitlines()[0]}" for w in caught
    )
    row["warnings"] = " | ".join(messages)
    row["fit_time_s"] = float(fit.fit_time_s)
    row["windows"] = int(error.shape[0])
    return row


def run_tasks(
    tasks: Sequence[Task], data: Dataset, week: np.ndarray, jobs: int, progress: bool
) -> list[dict[str, Any]]:
    """Run ``tasks`` on ``jobs`` processes (``jobs == 1``: in this process); results in the
    order of ``tasks``."""
    from tqdm import tqdm

    if not tasks:
        return []
    uses_torch = any(t.model.family in ("picnn", "ficnn") for t in tasks)
    order = sorted(range(len(tasks)), key=lambda i: -tasks[i].model.cost * tasks[i].size)
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    tty = sys.stderr.isatty()
    bar = tqdm(
        total=len(tasks),
        desc="fits",
        unit="fit",
        disable=not progress,
        mininterval=0.5 if tty else 30.0,
    )
    with bar:
        if jobs == 1:
            from threadpoolctl import threadpool_limits

            previous = _set_torch_threads(1) if uses_torch else None
            try:
                with threadpool_limits(limits=1):
                    _init_worker(data, week, False)
                    for i in order:
                        results[i] = run_task(tasks[i])
                        bar.update(1)
            finally:
                _WORKER.clear()
                if previous is not None:
                    _set_torch_threads(previous)
        else:
            import multiprocessing

            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(
                max_workers=jobs,
                mp_context=context,
                initializer=_init_worker,
                initargs=(data, week, uses_torch),
            ) as pool:
                futures = {pool.submit(run_task, tasks[i]): i for i in order}
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    bar.update(1)
    return [r for r in results if r is not None]


def _set_torch_threads(count: int) -> int:
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(count)
    return previous


# ---------------------------------------------------------------------- summary
def summarise(
    rows: Sequence[dict[str, Any]], models: Sequence[StudyModel], sizes: Sequence[int]
) -> list[dict[str, Any]]:
    """Median and 16/84 % percentiles of the validation MSE per model and size."""
    summary = []
    for model in models:
        for size in sizes:
            values = np.array(
                [r["mse_c2"] for r in rows if r["model"] == model.name and r["size_weeks"] == size],
                dtype=float,
            )
            end = np.array(
                [
                    r["mse_end_c2"]
                    for r in rows
                    if r["model"] == model.name and r["size_weeks"] == size
                ],
                dtype=float,
            )
            finite = values[np.isfinite(values)]
            entry: dict[str, Any] = {
                "model": model.name,
                "size_weeks": size,
                "runs": int(values.size),
                "failed": int(values.size - finite.size),
            }
            if finite.size:
                p16, p50, p84 = np.percentile(finite, PERCENTILES)
                end_finite = end[np.isfinite(end)]
                entry.update(
                    median_mse_c2=float(p50),
                    p16_mse_c2=float(p16),
                    p84_mse_c2=float(p84),
                    median_mse_end_c2=float(np.median(end_finite)),
                )
            else:
                entry.update(
                    median_mse_c2=math.nan,
                    p16_mse_c2=math.nan,
                    p84_mse_c2=math.nan,
                    median_mse_end_c2=math.nan,
                )
            summary.append(entry)
    return summary


def _lookup(summary: Sequence[dict[str, Any]], model: str, size: int) -> dict[str, Any] | None:
    for entry in summary:
        if entry["model"] == model and entry["size_weeks"] == size:
            return entry
    return None


def markdown_table(
    summary: Sequence[dict[str, Any]], models: Sequence[StudyModel], sizes: Sequence[int]
) -> str:
    """Models in rows, training sizes in columns, cells ``median [p16, p84]`` in °C²."""
    header = "| model | " + " | ".join(f"{s} wk" for s in sizes) + " |"
    lines = [header, "|---|" + "---:|" * len(sizes)]
    for model in models:
        cells = []
        for size in sizes:
            entry = _lookup(summary, model.name, size)
            if entry is None or not math.isfinite(entry["median_mse_c2"]):
                cells.append("n/a")
                continue
            cell = (
                f"{entry['median_mse_c2']:.4f} [{entry['p16_mse_c2']:.4f}, "
                f"{entry['p84_mse_c2']:.4f}]"
            )
            if entry["failed"]:
                cell += f" ({entry['failed']} failed)"
            cells.append(cell)
        lines.append(f"| {model.label} (`{model.name}`) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_study(
    summary: Sequence[dict[str, Any]],
    models: Sequence[StudyModel],
    sizes: Sequence[int],
    path: Path,
    title: str,
) -> Path:
    """MSE versus training weeks, log y: median line and 16-84 % band per model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.4))
    styles = ["-", "--", "-.", ":"]
    markers = ["o", "s", "^", "D", "v", "P"]
    for index, model in enumerate(models):
        entries = [_lookup(summary, model.name, s) for s in sizes]
        x = np.array([s for s, e in zip(sizes, entries, strict=True) if e], dtype=float)
        med = np.array([e["median_mse_c2"] for e in entries if e], dtype=float)
        low = np.array([e["p16_mse_c2"] for e in entries if e], dtype=float)
        high = np.array([e["p84_mse_c2"] for e in entries if e], dtype=float)
        ok = np.isfinite(med) & (med > 0)
        if not ok.any():
            continue
        # Line style and marker vary too, so that coinciding curves stay visible.
        (line,) = axes.plot(
            x[ok],
            med[ok],
            linestyle=styles[index % len(styles)],
            marker=markers[index % len(markers)],
            label=model.label,
        )
        axes.fill_between(x[ok], low[ok], high[ok], color=line.get_color(), alpha=0.2, lw=0)
    axes.set_xscale("log", base=2)
    axes.set_xticks(list(sizes), [str(s) for s in sizes])
    axes.set_yscale("log")
    axes.set_xlabel("training data, weeks")
    axes.set_ylabel("MSE of the 1-hour open-loop prediction, °C²")
    axes.set_title(title, fontsize=10)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


# ---------------------------------------------------------------------- claims
def paper_comparison(summary: Sequence[dict[str, Any]], sizes: Sequence[int]) -> list[str]:
    """Statements, with the numbers, on the paper's claims that the models run can test."""

    def med(model: str, size: int) -> float:
        entry = _lookup(summary, model, size)
        return math.nan if entry is None else entry["median_mse_c2"]

    def band(model: str, size: int) -> float:
        entry = _lookup(summary, model, size)
        return math.nan if entry is None else entry["p84_mse_c2"] - entry["p16_mse_c2"]

    def have(model: str) -> bool:
        return any(math.isfinite(med(model, s)) for s in sizes)

    lines = []
    small = [s for s in sizes if s <= 2]
    large = max(sizes)
    others = [m for m in ("rf", "picnn", "ficnn") if have(m)]
    if have("armax") and others:
        for other in others:
            wins = [s for s in sizes if med("armax", s) < med(other, s)]
            losses = [s for s in sizes if med("armax", s) >= med(other, s)]
            verdict = (
                "holds at every size"
                if not losses
                else (
                    "does not hold at every size: ARMAX's median is lower at "
                    f"{_weeks(wins)} and not lower at {_weeks(losses)}"
                )
            )
            ratios = ", ".join(f"{s} wk {med(other, s) / med('armax', s):.2f}" for s in sizes)
            lines.append(
                f"- *ARMAX better than {other.upper()} at every size* (median MSE): {verdict}. "
                f"Ratio {other.upper()} / ARMAX of the medians: {ratios}."
            )
    for net in ("picnn", "ficnn"):
        if have(net) and small and any(s >= 4 for s in sizes):
            mid = min(s for s in sizes if s >= 4)
            parts = ", ".join(f"{s} wk {med(net, s):.4f}" for s in sizes)
            rivals = [m for m in ("armax", "rf") if have(m)]
            versus = "; ".join(
                f"at {s} wk its median is "
                + " and ".join(f"{med(net, s) / med(r, s):.2f}x {r.upper()}'s" for r in rivals)
                for s in small
            )
            lines.append(
                f"- *{net.upper()} poor at 1-2 weeks, much better after 4 weeks*: medians {parts}; "
                f"the {small[0]}-week median is {med(net, small[0]) / med(net, mid):.1f}x the "
                f"{mid}-week one; {versus}."
            )
    first = sizes[0]
    ranked = [m for m in ("armax", "rf", "picnn", "ficnn") if have(m)]
    if have("rf") and len(sizes) > 1 and len(ranked) > 1:
        order = sorted(ranked, key=lambda m: med(m, first))
        gains = ", ".join(f"{m.upper()} {med(m, first) / med(m, large):.1f}x" for m in ranked)
        lines.append(
            f"- *RF relatively good with one week but improving little with more data*: at "
            f"{first} wk RF ranks {order.index('rf') + 1} of {len(order)} by median "
            f"(order: {', '.join(m.upper() for m in order)}); from {first} to {large} wk the "
            f"medians fall by {gains}."
        )
    if have("armax") and any(have(m) for m in ("rf", "picnn")):
        parts = [f"ARMAX {med('armax', large):.4f} (band {band('armax', large):.4f})"]
        parts += [
            f"{m.upper()} {med(m, large):.4f} (band {band(m, large):.4f})"
            for m in ("rf", "picnn")
            if have(m)
        ]
        verdicts = []
        if have("rf") and have("picnn"):
            verdicts.append(f"RF / PICNN median ratio {med('rf', large) / med('picnn', large):.2f}")
        for m in ("rf", "picnn"):
            if have(m):
                lower = med("armax", large) < med(m, large)
                verdicts.append(
                    f"ARMAX's median is {'lower' if lower else 'higher'} than {m.upper()}'s"
                )
        lines.append(
            f"- *With the most data ({large} wk) ICNN and RF converge to a similar median, "
            f"ARMAX to a much lower one with less variance*: medians "
            + ", ".join(parts)
            + " (band = p84 - p16); "
            + "; ".join(verdicts)
            + "."
        )
    if have("armax") and have("armax_energy_lstsq"):
        better = [s for s in sizes if med("armax", s) < med("armax_energy_lstsq", s)]
        narrower = [s for s in sizes if band("armax", s) < band("armax_energy_lstsq", s)]
        ratios = ", ".join(
            f"{s} wk {med('armax_energy_lstsq', s) / med('armax', s):.2f}" for s in sizes
        )
        lines.append(
            "- *Positivity improves sample efficiency (lower median and variance)*: the "
            f"positive fit has the lower median at {_weeks(better) or 'no size'} and the "
            f"narrower 16-84 % band at {_weeks(narrower) or 'no size'}; ratio unconstrained / "
            f"positive of the medians: {ratios}."
        )
    unconstrained = [
        m
        for m in ("armax_energy_lstsq", "armax_valve_lstsq", "armax_valve_supply_lstsq")
        if have(m)
    ]
    if len(unconstrained) > 1:
        parts = "; ".join(
            f"{s} wk " + ", ".join(f"{m.split('_', 1)[1]} {med(m, s):.4f}" for m in unconstrained)
            for s in sizes
        )
        lines.append(
            "- *The three actuator inputs (without positivity) perform similarly*: medians "
            f"{parts}."
        )
    for extra, text in (("armax_stable", "positive + stable"), ("armax_lasso", "positive Lasso")):
        if have(extra) and have("armax"):
            ratios = ", ".join(f"{s} wk {med(extra, s) / med('armax', s):.2f}" for s in sizes)
            lines.append(
                f"- Beyond the paper, ARMAX {text}: ratio of its median to the NNLS median: "
                f"{ratios}."
            )
    return lines


def _weeks(sizes: Sequence[int]) -> str:
    if not sizes:
        return ""
    return ", ".join(str(s) for s in sizes) + " wk"


# ---------------------------------------------------------------------- command
def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "study",
        help="sample efficiency: 1-hour prediction error versus weeks of training data",
        description="The paper's numerical case study: weekly folds of a year of baseline "
        "operation, models trained on random subsets of weeks and validated on the rest "
        "(MSE of the 1-hour open-loop prediction); median and 16/84 %% percentiles over "
        "repetitions, figures, tables and a report.",
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--data", type=Path, help="dataset CSV to use instead of simulating")
    source.add_argument(
        "--year-start",
        default=None,
        help="start of the simulated year, ISO date UTC (default 2025-01-01)",
    )
    parser.add_argument("--days", type=float, help="simulated days (default 365; --quick 21)")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the simulation and of the draws"
    )
    parser.add_argument("--repetitions", type=int, help="repetitions (default 100; --quick 2)")
    parser.add_argument(
        "--repetitions-cap",
        type=_caps,
        metavar="MODEL=N[,MODEL=N]",
        help="run these models for their first N repetitions only (e.g. picnn=5)",
    )
    parser.add_argument(
        "--sizes", type=_sizes, help="training sizes in weeks (default 1,2,4,8,16,32)"
    )
    parser.add_argument(
        "--families",
        type=_families,
        help="model families of the first figure (default armax,rf,picnn)",
    )
    parser.add_argument(
        "--armax-variants",
        action="store_true",
        help="also the ARMAX input / positivity variants (the paper's second figure)",
    )
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument(
        "--output",
        type=Path,
        default=Path("results/sample_efficiency"),
        help="folder for figures, tables and the report",
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        help="folder of the generated data set (default OUTPUT/cache)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="tiny study for tests: 21 days, 2 repetitions, sizes 1,2, small RF and ICNN",
    )
    parser.add_argument(
        "--notes",
        type=Path,
        help="Markdown file whose text report.md includes as its section Notes",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="reuse the fits of an earlier run of the same study in OUTPUT (fits.csv)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(handler=handle)


def _sizes(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not sizes or any(s < 1 for s in sizes) or len(set(sizes)) != len(sizes):
        raise argparse.ArgumentTypeError(f"sizes must be distinct positive integers, got {text!r}")
    return tuple(sorted(sizes))


def _caps(text: str) -> dict[str, int]:
    caps: dict[str, int] = {}
    for part in text.split(","):
        name, _, value = part.partition("=")
        try:
            count = int(value)
        except ValueError:
            count = 0
        if not name.strip() or count < 1 or name.strip() in caps:
            raise argparse.ArgumentTypeError(
                f"expected MODEL=N pairs with N >= 1, each model once, got {text!r}"
            )
        caps[name.strip()] = count
    return caps


def _families(text: str) -> tuple[str, ...]:
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    known = ("armax", "rf", "picnn", "ficnn")
    unknown = [n for n in names if n not in known]
    if not names or unknown or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f"families must be distinct names from {','.join(known)}, got {text!r}"
        )
    return names


@dataclass
class StudyOptions:
    """Effective options of a study run (after ``--quick`` defaults)."""

    data: Path | None
    year_start: str
    days: float
    seed: int
    repetitions: int
    caps: dict[str, int]
    sizes: tuple[int, ...]
    families: tuple[str, ...]
    armax_variants: bool
    jobs: int
    output: Path
    cache_dir: Path
    quick: bool
    progress: bool
    resume: bool = False
    notes: Path | None = None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> StudyOptions:
        quick = bool(args.quick)
        options = cls(
            data=args.data,
            year_start=args.year_start or "2025-01-01",
            days=args.days if args.days is not None else (QUICK_DAYS if quick else 365.0),
            seed=args.seed,
            repetitions=args.repetitions or (QUICK_REPETITIONS if quick else 100),
            caps=dict(args.repetitions_cap or {}),
            sizes=args.sizes or (QUICK_SIZES if quick else DEFAULT_SIZES),
            families=args.families or DEFAULT_FAMILIES,
            armax_variants=bool(args.armax_variants),
            jobs=args.jobs,
            output=args.output,
            cache_dir=args.cache_dir or args.output / "cache",
            quick=quick,
            progress=not args.no_progress,
            resume=bool(args.resume),
            notes=args.notes,
        )
        if options.notes is not None and not options.notes.is_file():
            raise ValueError(f"--notes file not found: {options.notes}")
        if args.repetitions is not None and args.repetitions < 1:
            raise ValueError(f"--repetitions must be >= 1, got {args.repetitions}")
        if not 1 <= options.jobs <= 64:
            raise ValueError(f"--jobs must be in [1, 64], got {options.jobs}")
        if not (math.isfinite(options.days) and options.days >= 7):
            raise ValueError(f"--days must be at least 7 (one week), got {options.days}")
        if args.data is not None and args.days is not None:
            raise ValueError("--days applies to the simulated data, not to --data")
        return options

    def command(self) -> str:
        """The command line that reproduces this run, every option spelled out."""
        parts = ["buildmpc", "study"]
        if self.data is not None:
            parts += ["--data", str(self.data)]
        else:
            parts += ["--year-start", self.year_start, "--days", f"{self.days:g}"]
        parts += [
            "--seed",
            str(self.seed),
            "--repetitions",
            str(self.repetitions),
        ]
        if self.caps:
            parts += ["--repetitions-cap", ",".join(f"{k}={v}" for k, v in self.caps.items())]
        parts += [
            "--sizes",
            ",".join(str(s) for s in self.sizes),
            "--families",
            ",".join(self.families),
        ]
        if self.armax_variants:
            parts.append("--armax-variants")
        parts += ["--jobs", str(self.jobs), "--output", str(self.output)]
        if self.notes is not None:
            parts += ["--notes", str(self.notes)]
        if self.quick:
            parts.append("--quick")
        return " ".join(parts)


def study_models(options: StudyOptions) -> tuple[list[StudyModel], list[StudyModel]]:
    """The models of the first figure and of the variants figure (possibly empty)."""
    catalogue = paper_models(options.quick)
    families = [catalogue[f] for f in options.families]
    variants = armax_variants() if options.armax_variants else []
    return families, variants


def handle(args: argparse.Namespace) -> int:
    options = StudyOptions.from_args(args)
    began = time.perf_counter()
    if options.data is not None:
        from buildmpc_ros.bags.dataset import load_dataset_csv

        study_data = StudyData(
            load_dataset_csv(options.data), {"kind": "file", "file": options.data.name}
        )
    else:
        study_data = generated_data(
            options.year_start, options.days, options.seed, options.cache_dir, options.progress
        )
    data = study_data.dataset
    week = week_index(data)
    weeks = np.unique(week[week >= 0])
    if weeks.size < 2:
        raise ValueError(f"the data hold {weeks.size} usable week(s); the study needs at least 2")
    too_large = [s for s in options.sizes if s >= weeks.size]
    if too_large:
        raise ValueError(
            f"training sizes {too_large} leave no validation week: the data hold "
            f"{weeks.size} weeks, so sizes must be below {weeks.size}"
        )
    families, variants = study_models(options)
    models: list[StudyModel] = []
    for model in [*families, *variants]:  # "armax" is in both lists: run it once
        if model.name not in {m.name for m in models}:
            models.append(model)
    unknown = sorted(set(options.caps) - {m.name for m in models})
    if unknown:
        raise ValueError(
            f"--repetitions-cap names models not in this study: {unknown}; "
            f"models: {[m.name for m in models]}"
        )
    tasks = [
        Task(
            model,
            size,
            repetition,
            tuple(int(w) for w in training_weeks(weeks, size, repetition, options.seed)),
            task_seed(options.seed, repetition, size, model.name),
        )
        for repetition in range(options.repetitions)
        for size in options.sizes
        for model in models
        if repetition < options.caps.get(model.name, options.repetitions)
    ]
    info = {**study_data.source, **data_description(data, week)}
    previous, previous_wall_s = (
        previous_fits(options.output, info, models) if options.resume else ({}, 0.0)
    )
    todo = [t for t in tasks if task_key(t) not in previous]
    computed = {row_key(r): r for r in run_tasks(todo, data, week, options.jobs, options.progress)}
    rows = [previous.get(task_key(t)) or computed[task_key(t)] for t in tasks]
    summary = summarise(rows, models, options.sizes)
    wall_s = time.perf_counter() - began
    options.output.mkdir(parents=True, exist_ok=True)
    timing = {
        "wall_s": wall_s,
        "fits": len(tasks),
        "fits_run": len(todo),
        "wall_total_s": wall_s + (previous_wall_s if len(todo) < len(tasks) else 0.0),
    }
    files = write_outputs(
        options, study_data, week, families, variants, models, rows, summary, timing
    )
    print(markdown_table(summary, models, options.sizes))
    print(
        f"wall time  {wall_s:.0f} s for {len(todo)} fits on {options.jobs} process(es)"
        + (f" ({len(tasks) - len(todo)} reused)" if len(todo) < len(tasks) else "")
    )
    for path in files:
        print(f"wrote      {path}")
    return 0


def task_key(task: Task) -> tuple[str, int, int, str, str]:
    seed = str(task.seed) if task.model.seeded else ""
    return (task.model.name, task.size, task.repetition, " ".join(map(str, task.weeks)), seed)


def row_key(row: dict[str, Any]) -> tuple[str, int, int, str, str]:
    return (
        row["model"],
        int(row["size_weeks"]),
        int(row["repetition"]),
        row["training_weeks"],
        str(row["seed"]),
    )


DATA_IDENTITY = ("kind", "start", "days", "seed", "weather", "file", "rows", "first_row")


def previous_fits(
    output: Path, data_info: dict[str, Any], models: Sequence[StudyModel]
) -> tuple[dict[tuple[str, int, int, str, str], dict[str, Any]], float]:
    """Fits of an earlier run in ``output`` that this run can reuse, and that run's total
    wall time; ``ValueError`` when ``output`` holds a study of other data."""
    meta, fits = output / "study.json", output / "fits.csv"
    if not (meta.is_file() and fits.is_file()):
        return {}, 0.0
    try:
        payload = json.loads(meta.read_text())
        before = payload["data"]
        settings = payload["models"]
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"--resume: cannot read {meta}: {error}") from None
    differs = [k for k in DATA_IDENTITY if before.get(k) != data_info.get(k)]
    if differs:
        raise ValueError(
            f"--resume: {output} holds a study of other data (differs in {differs}); "
            "choose another --output"
        )
    same = {
        m.name
        for m in models
        if settings.get(m.name, {}).get("family") == m.family
        and settings.get(m.name, {}).get("hyperparameters") == _plain(m.hyperparameters)
    }
    rows = {}
    with fits.open(newline="", encoding="utf-8") as handle:
        for raw in csv.DictReader(handle):
            if raw.get("model") in same:
                row = _parse_row(raw)
                rows[row_key(row)] = row
    return rows, float(payload.get("wall_time_total_s", payload.get("wall_time_s", 0.0)))


def _plain(hyperparameters: dict[str, Any]) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in hyperparameters.items()}


def _parse_row(raw: dict[str, str]) -> dict[str, Any]:
    """A row of fits.csv with the types that :func:`run_task` gives."""
    row: dict[str, Any] = {}
    for key, value in raw.items():
        if key in ("model", "training_weeks", "error", "warnings"):
            row[key] = value
        elif key in ("size_weeks", "repetition", "dof"):
            row[key] = int(value)
        elif key == "seed":
            row[key] = int(value) if value else ""
        elif key == "windows":
            if value:
                row[key] = int(value)
        else:
            row[key] = float(value)
    return row


def write_outputs(
    options: StudyOptions,
    study_data: StudyData,
    week: np.ndarray,
    families: Sequence[StudyModel],
    variants: Sequence[StudyModel],
    models: Sequence[StudyModel],
    rows: Sequence[dict[str, Any]],
    summary: Sequence[dict[str, Any]],
    timing: dict[str, Any],
) -> list[Path]:
    """Figures, the per-fit and summary CSVs, the JSON and report.md into ``options.output``."""
    out = options.output
    files = []
    if families:
        files.append(
            plot_study(
                summary,
                families,
                options.sizes,
                out / "families.png",
                f"1-hour prediction error, {_repetition_text(options, families)}",
            )
        )
    if variants:
        files.append(
            plot_study(
                summary,
                variants,
                options.sizes,
                out / "armax_variants.png",
                f"ARMAX inputs and constraints, {_repetition_text(options, variants)}",
            )
        )
    files.append(_write_csv(out / "fits.csv", rows))
    files.append(_write_csv(out / "summary.csv", summary))
    data = study_data.dataset
    info = data_description(data, week)
    payload = {
        "command": options.command(),
        "data": {**study_data.source, **info},
        "repetitions": options.repetitions,
        "repetitions_per_model": {
            m.name: min(options.repetitions, options.caps.get(m.name, options.repetitions))
            for m in models
        },
        "sizes_weeks": list(options.sizes),
        "prediction_steps": HOUR_STEPS,
        "models": {
            m.name: {
                "label": m.label,
                "family": m.family,
                "hyperparameters": {
                    k: (list(v) if isinstance(v, tuple) else v)
                    for k, v in m.hyperparameters.items()
                },
            }
            for m in models
        },
        "wall_time_s": timing["wall_s"],
        "wall_time_total_s": timing["wall_total_s"],
        "fits": timing["fits"],
        "fits_run": timing["fits_run"],
        "jobs": options.jobs,
        "summary": [_clean(entry) for entry in summary],
    }
    study_json = out / "study.json"
    study_json.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n")
    files.append(study_json)
    report = out / "report.md"
    report.write_text(report_markdown(options, payload, families, variants, rows, summary, timing))
    files.append(report)
    return files


def data_description(data: Dataset, week: np.ndarray) -> dict[str, Any]:
    from buildmpc_ros.core.config import format_time

    used = week >= 0
    return {
        "rows": len(data),
        "rows_used": int(used.sum()),
        "weeks": int(np.unique(week[used]).size),
        "first_row": format_time(float(data.time_s[0])),
        "last_row": format_time(float(data.time_s[-1])),
        "rooms": list(data.room_names),
        "step_s": data.step_s,
        "heating_rows": int(np.sum(data.mode == MODE_HEATING)),
        "cooling_rows": int(np.sum(data.mode == MODE_COOLING)),
    }


def _clean(entry: dict[str, Any]) -> dict[str, Any]:
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in entry.items()
    }


def _write_csv(path: Path, rows: Sequence[dict[str, Any]]) -> Path:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return path


def report_markdown(
    options: StudyOptions,
    payload: dict[str, Any],
    families: Sequence[StudyModel],
    variants: Sequence[StudyModel],
    rows: Sequence[dict[str, Any]],
    summary: Sequence[dict[str, Any]],
    timing: dict[str, Any],
) -> str:
    data = payload["data"]
    sizes = options.sizes
    unique = {m.name: m for m in [*families, *variants]}
    lines = [
        "# Sample efficiency: 1-hour open-loop prediction error versus training weeks",
        "",
        "Produced by",
        "",
        "```",
        options.command(),
        "```",
        "",
        _timing_text(options, data, timing),
        "",
        "## Data",
        "",
    ]
    if data["kind"] == "simulated":
        lines += [
            f"- Simulated {data['building']}, rooms {', '.join(data['rooms'])}, under the "
            f"{data['controller']}: {data['days']:g} days from {data['start']} (UTC), "
            f"noise seed {data['seed']}.",
            f"- Weather: the shipped typical year `{data['weather']}` (PVGIS, 45°N 8°E; "
            "hourly ambient temperature and global horizontal irradiance).",
        ]
    else:
        lines.append(f"- Dataset file `{data['file']}`, rooms {', '.join(data['rooms'])}.")
    lines += [
        f"- {data['rows']} rows of {data['step_s'] / 60:g} min from {data['first_row']} to "
        f"{data['last_row']}; {data['heating_rows']} rows in heating mode, "
        f"{data['cooling_rows']} in cooling mode.",
        f"- {data['weeks']} weekly folds ({data['rows_used']} rows); rows of a last, partial "
        "week (less than half a week) are not used.",
        "",
        "## Protocol",
        "",
        f"- {_repetition_text(options, list(unique.values()))}; in each, for every training "
        f"size S in {', '.join(str(s) for s in sizes)} weeks, S weeks are drawn at random "
        "(the same draw for all models) for training, and all other weeks are the validation set.",
        "- Validation error: mean squared error of the open-loop prediction over 1 hour "
        "(2 steps of 30 min; the mean over both steps), from every row of the validation weeks "
        "that has the model's lags and both steps inside the validation data, over all "
        f"{len(data['rooms'])} rooms, driven by the inputs recorded in the data (estimated "
        "energies, or valve duties) and the measured weather "
        "(`open_loop_mse(model, data, steps=2)`). `fits.csv` also has the error at the end of "
        "the hour and per room.",
        "- Shown: median and 16 % / 84 % percentiles over the repetitions (linear "
        "interpolation between the sorted values).",
        f"- The paper ran 100 repetitions; this run has "
        f"{_repetition_text(options, list(unique.values()))}; `--repetitions 100` without "
        "`--repetitions-cap` runs the paper's number.",
        "",
        "Models:",
        "",
    ]
    for name, model in payload["models"].items():
        params = ", ".join(f"{k}={v}" for k, v in model["hyperparameters"].items())
        defaults = ", ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in class_defaults(model["family"]).items()
            if k not in model["hyperparameters"] and k != "seed"
        )
        lines.append(
            f"- `{name}`: {model['label']}; {model['family']} with {params}"
            + (f" (core defaults: {defaults})" if defaults else "")
            + "."
        )
    dof = _dof_by_model(rows)
    if dof:
        lines += ["", "Fitted parameters (median over the fits, all rooms together):", ""]
        lines.append("| model | " + " | ".join(f"{s} wk" for s in sizes) + " |")
        lines.append("|---|" + "---:|" * len(sizes))
        for model in unique.values():
            cells = [str(dof.get((model.name, s), "n/a")) for s in sizes]
            lines.append(f"| {model.name} | " + " | ".join(cells) + " |")
    lines += ["", "## Results", "", "MSE of the 1-hour prediction, °C²: median [p16, p84].", ""]
    if families:
        lines += [
            "Model families (figure `families.png`):",
            "",
            markdown_table(summary, families, sizes),
            "",
            "![families](families.png)",
            "",
        ]
    if variants:
        lines += [
            "ARMAX inputs and constraints (figure `armax_variants.png`):",
            "",
            markdown_table(summary, variants, sizes),
            "",
            "![ARMAX variants](armax_variants.png)",
            "",
        ]
    warned = [r for r in rows if r.get("warnings")]
    if warned:
        names = sorted({r["model"] for r in warned})
        lines += [
            f"{len(warned)} fits raised warnings ({', '.join(names)}; see `fits.csv`), e.g.: "
            f"{warned[0]['warnings']}",
            "",
        ]
    failures = [r for r in rows if r["error"]]
    if failures:
        lines += [f"{len(failures)} fits failed (see `fits.csv`), e.g.: {failures[0]['error']}", ""]
    times = _fit_times(rows)
    if times:
        lines += [
            "Median fit time per model, s: "
            + ", ".join(f"{name} {value:.2f}" for name, value in times.items())
            + ".",
            "",
        ]
    lines += ["## Compared with the paper's claims", ""]
    lines += paper_comparison(summary, sizes) or [
        "- No claim of the paper is testable with the models run."
    ]
    if options.notes is not None:
        lines += ["", "## Notes", "", options.notes.read_text(encoding="utf-8").strip()]
    lines += [
        "",
        "## Files",
        "",
        "- `summary.csv`: median, p16, p84 per model and size (and the median error at the end "
        "of the hour).",
        "- `fits.csv`: one row per fit: training weeks, seed, validation MSE (overall, at the end "
        "of the hour, per room), fitted parameters, fit time.",
        "- `study.json`: the command, data, models and summary.",
        "",
    ]
    return "\n".join(lines)


def class_defaults(family: str) -> dict[str, Any]:
    """Keyword defaults of the model class of ``family`` (what a study does not set)."""
    import inspect

    from buildmpc_ros.core.models.files import model_class

    signature = inspect.signature(model_class(family).__init__)
    return {
        name: (list(p.default) if isinstance(p.default, tuple) else p.default)
        for name, p in signature.parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
        and p.default is not inspect.Parameter.empty
        and name not in ("kind", "keep_forests")
    }


def _timing_text(options: StudyOptions, data: dict[str, Any], timing: dict[str, Any]) -> str:
    loading = "loading" if data.get("cached", True) else "simulating"
    if timing["fits_run"] == timing["fits"]:
        return (
            f"Wall time: {timing['wall_s'] / 60:.1f} min for {timing['fits']} fits on "
            f"{options.jobs} worker process(es), including {loading} the data."
        )
    return (
        f"Wall time: {timing['wall_total_s'] / 60:.1f} min in total for {timing['fits']} fits "
        f"on {options.jobs} worker process(es); the last invocation (`--resume`) ran "
        f"{timing['fits_run']} of them in {timing['wall_s'] / 60:.1f} min and reused the rest."
    )


def _repetition_text(options: StudyOptions, models: Sequence[StudyModel]) -> str:
    capped = {
        m.name: options.caps[m.name]
        for m in models
        if options.caps.get(m.name, options.repetitions) < options.repetitions
    }
    text = f"{options.repetitions} repetition{'s' if options.repetitions != 1 else ''}"
    if capped:
        text += " (" + ", ".join(f"{k} {v}" for k, v in capped.items()) + ")"
    return text


def _dof_by_model(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, int], int]:
    groups: dict[tuple[str, int], list[int]] = {}
    for r in rows:
        if not r["error"]:
            groups.setdefault((r["model"], r["size_weeks"]), []).append(int(r["dof"]))
    return {k: int(np.median(v)) for k, v in groups.items()}


def _fit_times(rows: Sequence[dict[str, Any]]) -> dict[str, float]:
    groups: dict[str, list[float]] = {}
    for r in rows:
        if not r["error"]:
            groups.setdefault(r["model"], []).append(float(r["fit_time_s"]))
    return {k: float(np.median(v)) for k, v in groups.items()}
