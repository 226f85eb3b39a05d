"""The closed-loop runs of the fault study (in worker processes) and the ARMAX they use."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.faults import FaultScenario
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools.common import run_pool
from buildmpc_ros.tools.fault_report.options import FaultOptions

#: The paper's ARMAX configuration: δ = 3, τ = 9, energy input, NNLS.
ARMAX_PARAMETERS = {"delta": 3, "tau": 9, "actuator": "energy", "fit_method": "nnls"}


@dataclass(frozen=True)
class RunTask:
    """One closed-loop run (picklable: the model travels as a model file)."""

    name: str
    controller: str
    model_path: str | None
    config: dict[str, Any]
    mpc: dict[str, Any]
    start_s: float
    days: float
    seed: int
    scenario: dict[str, Any]


def run_task(task: RunTask) -> tuple[str, Any, float]:
    """Run one task; returns (name, SimulationResult, wall seconds)."""
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.simulation import simulate

    started = time.perf_counter()
    config = LoopConfig.from_dict(task.config)
    if task.controller == "hysteresis":
        controller = BaselineController(config)
    else:
        from buildmpc_ros.core.models.files import load_model
        from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings

        model = load_model(task.model_path, room_names=config.room_names, step_s=config.step_s)
        controller = MpcPolicy(config, model, MpcSettings.from_dict(task.mpc))
    scenario = FaultScenario.from_dict(task.scenario)
    result = simulate(
        config,
        controller,
        task.start_s,
        task.days,
        task.seed,
        faults=scenario,
        weather=config.weather(),
    )
    return task.name, result, time.perf_counter() - started


def run_all(tasks: Sequence[RunTask], jobs: int, progress: bool) -> dict[str, tuple[Any, float]]:
    """Run the tasks (in ``jobs`` spawned processes); (result, wall seconds) by name."""
    done = run_pool(run_task, list(tasks), jobs, desc="faults", progress=progress)
    return {name: (result, wall) for name, result, wall in done}


@dataclass
class TrainingInfo:
    """How the ARMAX of the study was identified."""

    training_start: str
    training_days: float
    rows: int
    train_rmse_1step_c: dict[str, float]
    wall_s: float

    def to_json(self) -> dict[str, Any]:
        return dict(vars(self))


def train_armax(
    config: LoopConfig, options: FaultOptions, log: Callable[[str], None]
) -> tuple[Any, TrainingInfo]:
    """Identify the ARMAX on the hysteresis baseline before the start."""
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.models.evaluation import make_model
    from buildmpc_ros.core.simulation import simulate

    begin = options.start_s - options.training_days * DAY_S
    log(
        f"training     {options.training_days:g} days of hysteresis baseline from "
        f"{format_time(begin)}"
    )
    started = time.perf_counter()
    baseline = simulate(
        config,
        BaselineController(config),
        begin,
        options.training_days,
        options.seed,
        weather=config.weather(),
    )
    model = make_model("armax", config.room_names, config.step_s, **ARMAX_PARAMETERS)
    fit = model.fit(baseline.dataset)
    info = TrainingInfo(
        training_start=format_time(begin),
        training_days=options.training_days,
        rows=len(baseline.dataset),
        train_rmse_1step_c={k: float(v) for k, v in fit.train_rmse_c.items()},
        wall_s=time.perf_counter() - started,
    )
    return model, info
