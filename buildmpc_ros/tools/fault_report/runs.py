"""The closed-loop runs of the fault study (units of work of
:func:`buildmpc_ros.tools.cluster.run_units`) and the ARMAX they use."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.faults import FaultScenario
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools.cluster import Engine, run_units
from buildmpc_ros.tools.fault_report.options import FaultOptions

#: The paper's ARMAX configuration: δ = 3, τ = 9, energy input, NNLS.
ARMAX_PARAMETERS = {"delta": 3, "tau": 9, "actuator": "energy", "fit_method": "nnls"}


@dataclass(frozen=True)
class RunTask:
    """One closed-loop run (plain data; the model goes to the workers once, as the bytes of
    its model file)."""

    name: str
    controller: str
    config: dict[str, Any]
    mpc: dict[str, Any]
    start_s: float
    days: float
    seed: int
    scenario: dict[str, Any]


def run_task(task: RunTask, model_file: bytes | None = None) -> tuple[str, Any, float]:
    """Run one task with the model of ``model_file`` (the bytes of a model file, None for
    the hysteresis); returns (name, SimulationResult, wall seconds)."""
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.simulation import simulate

    started = time.perf_counter()
    config = LoopConfig.from_dict(task.config)
    if task.controller == "hysteresis":
        controller = BaselineController(config)
    else:
        from buildmpc_ros.core.models.files import load_model_for
        from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings

        if model_file is None:
            raise ValueError(f"controller {task.controller} needs a model file")
        # The file's own checked reader (no pickle): the bytes go through a file of this worker.
        with tempfile.TemporaryDirectory(prefix="buildmpc-fault-model-") as folder:
            path = f"{folder}/model.npz"
            with open(path, "wb") as handle:
                handle.write(model_file)
            model = load_model_for(path, config)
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


def run_all(
    tasks: Sequence[RunTask], engine: Engine, model_file: bytes | None = None
) -> dict[str, tuple[Any, float]]:
    """Run the tasks on ``engine`` (``model_file`` sent to each worker once); (result, wall
    seconds) by name."""
    keys = [f"{index}-{task.name}".replace(":", "-") for index, task in enumerate(tasks)]
    shared = {"model_file": model_file} if model_file is not None else {}
    done = run_units(run_task, list(tasks), keys, engine, shared=shared, desc="faults")
    return {name: (result, wall) for name, result, wall in done.results}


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
