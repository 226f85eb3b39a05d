"""The work of ``buildmpc compare`` in worker processes: model fits and closed-loop runs.

Tasks and results cross the process boundary as plain data (paths, numbers, arrays); they are
units of work of :func:`buildmpc_ros.tools.cluster.run_units`, and the workers write the model
files and run records into the cache themselves.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.tools.cluster import run_units
from buildmpc_ros.tools.common import torch_threads
from buildmpc_ros.tools.compare.cache import (
    RunOutput,
    has_record,
    load_run,
    model_path,
    run_key,
    save_run,
)
from buildmpc_ros.tools.compare.options import (
    MODEL_FAMILIES,
    PERIODS,
    TORCH_FAMILIES,
    CompareOptions,
    model_hyperparameters,
    mpc_settings,
)
from buildmpc_ros.tools.weather_option import WeatherChoice, read_weather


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
    weather_file: str = ""


@dataclass(frozen=True)
class ModelFit:
    """One fitted model: its configuration and how the fit went.

    Attributes
    ----------
    family : str
    hyperparameters : dict
    dof : int
        Degrees of freedom of the model.
    rows_total : int
        Training rows the fit used.
    fit_time_s : float
        Wall time of the fit, s.
    train_rmse_c : dict of str to float
        One-step training RMSE per room, °C.
    cached : bool
        Read from the cache (not fitted by this run).
    """

    family: str
    hyperparameters: dict
    dof: int
    rows_total: int
    fit_time_s: float
    train_rmse_c: dict[str, float]
    cached: bool = False

    @classmethod
    def from_json(cls, record: dict, cached: bool) -> ModelFit:
        return cls(
            family=str(record["family"]),
            hyperparameters=dict(record["hyperparameters"]),
            dof=int(record["dof"]),
            rows_total=int(record["rows_total"]),
            fit_time_s=float(record["fit_time_s"]),
            train_rmse_c={k: float(v) for k, v in record["train_rmse_c"].items()},
            cached=cached,
        )

    def record(self) -> dict:
        """What the model's JSON beside its file holds (everything but ``cached``)."""
        return {
            "family": self.family,
            "hyperparameters": self.hyperparameters,
            "dof": self.dof,
            "rows_total": self.rows_total,
            "fit_time_s": self.fit_time_s,
            "train_rmse_c": self.train_rmse_c,
        }

    def to_json(self) -> dict:
        return self.record() | {"cached": self.cached}


def train_task(task: TrainTask) -> ModelFit:
    """Fit one model on the cached training set and save it (runs in a worker)."""
    from buildmpc_ros.bags.dataset import load_dataset_csv
    from buildmpc_ros.core.models.evaluation import make_model
    from buildmpc_ros.core.models.files import save_model

    data = load_dataset_csv(task.dataset_path)
    model = make_model(task.family, list(data.room_names), data.step_s, **task.hyperparameters)
    started = time.perf_counter()
    with torch_threads(1, needed=task.family in TORCH_FAMILIES):
        report = model.fit(data)
    wall = time.perf_counter() - started
    path = Path(task.model_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_model(model, path)
    fit = ModelFit(
        family=task.family,
        hyperparameters=task.hyperparameters,
        dof=int(report.dof),
        rows_total=int(report.rows_total),
        fit_time_s=wall,
        train_rmse_c={k: float(v) for k, v in report.train_rmse_c.items()},
    )
    path.with_suffix(".json").write_text(json.dumps(fit.record(), indent=2))
    return fit


def train_models(
    config: LoopConfig, options: CompareOptions, dataset_path: str, log: Callable[[str], None]
) -> tuple[dict[str, ModelFit], dict[str, str]]:
    """Fit (or take from the cache) the model of every MPC controller.

    Returns the fits by family and the model file of each family.
    """
    tasks, fits, paths = [], {}, {}
    for family in options.families:
        hyper = model_hyperparameters(family, options.quick, config.horizon_steps, options.seed)
        path = model_path(options.cache, family, dataset_path, hyper)
        paths[family] = str(path)
        info = path.with_suffix(".json")
        if options.reuse_runs and path.is_file() and info.is_file():
            fits[family] = ModelFit.from_json(json.loads(info.read_text()), cached=True)
            log(f"model         {family}: {path} (cached)")
            continue
        tasks.append(TrainTask(family, hyper, dataset_path, str(path)))
    if tasks:
        names = ", ".join(t.family for t in tasks)
        engine = options.engine
        log(f"models        training {names} on {engine.describe()}")
        # The forest is the longest fit: first, so that the others share the other worker.
        tasks.sort(key=lambda t: ("rf", "picnn", "ficnn", "armax").index(t.family))
        trained = run_units(
            train_task,
            tasks,
            [Path(t.model_path).stem for t in tasks],
            engine,
            desc="training",
            uses_torch=any(t.family in TORCH_FAMILIES for t in tasks),
        )
        for fit in trained.results:
            fits[fit.family] = fit
    return {f: fits[f] for f in options.families}, paths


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
        from buildmpc_ros.core.models.files import load_model_for

        if model_path is None:
            raise ValueError(f"controller {name} needs a model file")
        model = load_model_for(model_path, config)
        return MpcPolicy(config, model, mpc_settings())
    raise ValueError(f"unknown controller {name!r}")


def run_task(task: RunTask) -> RunOutput:
    """One closed-loop run of one controller over one period (runs in a worker)."""
    from buildmpc_ros.core.simulation import simulate
    from buildmpc_ros.tools.weather_option import read_weather

    config = read_weather(task.weather_file).apply(LoopConfig())
    with torch_threads(1, needed=task.controller in TORCH_FAMILIES):
        controller = build_controller(task.controller, config, task.model_path)
        started = time.perf_counter()
        result = simulate(
            config, controller, task.start_s, task.days, task.seed, weather=config.weather()
        )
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


def cost_rank(controller: str) -> int:
    """Longest runs first, so that the pool's last task is a short one."""
    order = ("picnn", "ficnn", "oracle", "rf", "armax", "hysteresis_schedule", "hysteresis")
    return order.index(controller)


def closed_loop_runs(
    config: LoopConfig,
    options: CompareOptions,
    model_paths: dict[str, str],
    log: Callable[[str], None],
    weather: WeatherChoice | None = None,
) -> tuple[list[RunOutput], int]:
    """Every controller over every period: run on the engine, or read from the cache's records
    with ``--resume``.

    Returns the runs' outputs and how many of them were taken from records.
    """
    weather = weather if weather is not None else read_weather(None)
    tasks = [
        RunTask(
            controller=controller,
            period=period,
            start_s=options.period_start_s(period),
            days=float(options.days),
            seed=options.eval_seed,
            model_path=model_paths.get(controller),
            weather_file=weather.path,
        )
        for controller in options.controllers
        for period in PERIODS
    ]
    tasks = [
        replace(t, record_path=str(options.cache / "runs" / run_key(config, t, weather)))
        for t in tasks
    ]
    reused = [t for t in tasks if options.reuse_runs and has_record(t)]
    todo = sorted((t for t in tasks if t not in reused), key=lambda t: cost_rank(t.controller))
    if reused:
        log(f"closed loop   {len(reused)} runs reused from {options.cache / 'runs'}")
    engine = options.engine
    log(f"closed loop   {len(todo)} runs of {options.days:g} days on {engine.describe()}")
    outputs = [load_run(Path(t.record_path)) for t in reused]
    ran = run_units(
        run_task,
        todo,
        [Path(t.record_path).name for t in todo],
        engine,
        desc="closed-loop runs",
        uses_torch=any(t.controller in TORCH_FAMILIES for t in todo),
    )
    outputs += ran.results
    return outputs, len(reused)
