"""The study's tasks: one (model, size, repetition) fit each, with its own seeds, run in worker
processes that hold the data set once."""

from __future__ import annotations

import warnings
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from buildmpc_ros.core.types import Dataset
from buildmpc_ros.tools.common import limit_worker_threads, run_pool, torch_threads
from buildmpc_ros.tools.study.models import NETWORK_FAMILIES, StudyModel
from buildmpc_ros.tools.study.results import FitKey, FitRecord
from buildmpc_ros.tools.train import HOUR_STEPS


def task_seed(seed: int, repetition: int, size: int, model: str) -> int:
    """Seed of a model fit, from the study seed, the repetition, the size and the model."""
    sequence = np.random.SeedSequence(
        [int(seed), int(repetition), int(size), zlib.crc32(model.encode())]
    )
    return int(sequence.generate_state(1)[0] % (2**31 - 1))


@dataclass(frozen=True)
class Task:
    model: StudyModel
    size: int
    repetition: int
    weeks: tuple[int, ...]
    seed: int

    @property
    def key(self) -> FitKey:
        """The key of this task's :class:`FitRecord`."""
        seed = str(self.seed) if self.model.seeded else ""
        return (self.model.name, self.size, self.repetition, " ".join(map(str, self.weeks)), seed)


#: The data of this worker process, set once by :func:`_init_worker`.
_WORKER: dict[str, Any] = {}


def _init_worker(data: Dataset, week: np.ndarray, uses_torch: bool) -> None:
    """Worker set-up: the data once per process, one thread for BLAS and torch."""
    limit_worker_threads(uses_torch)
    _WORKER["data"] = data
    _WORKER["week"] = week


def run_task(task: Task) -> FitRecord:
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
    record = FitRecord(
        model=task.model.name,
        size_weeks=task.size,
        repetition=task.repetition,
        training_weeks=" ".join(str(w) for w in task.weeks),
        seed=task.seed if task.model.seeded else None,
    )
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = make_model(task.model.family, data.room_names, data.step_s, **parameters)
            fit = model.fit(data.select(is_training))
            error = open_loop_errors(model, data.select(is_validation), HOUR_STEPS)
    except (ValueError, RuntimeError) as failure:
        # A fit that fails (too few rows, a solver that gives up) is recorded, not fatal.
        record.error = str(failure).splitlines()[0]
        record.mse_c2_per_room = dict.fromkeys(data.room_names, np.nan)
        return record
    record.mse_c2 = mean_square(error)
    record.mse_end_c2 = mean_square(error[:, -1])
    record.mse_c2_per_room = {
        room: mean_square(error[..., i]) for i, room in enumerate(data.room_names)
    }
    record.dof = int(fit.dof)
    # e.g. a coordinate descent that stopped at its iteration limit
    messages = dict.fromkeys(
        f"{w.category.__name__}: {str(w.message).splitlines()[0]}" for w in caught
    )
    record.warnings = " | ".join(messages)
    record.fit_time_s = float(fit.fit_time_s)
    record.windows = int(error.shape[0])
    return record


def run_tasks(
    tasks: Sequence[Task], data: Dataset, week: np.ndarray, jobs: int, progress: bool
) -> list[FitRecord]:
    """Run ``tasks`` on ``jobs`` processes (``jobs == 1``: in this process); results in the
    order of ``tasks``."""
    from threadpoolctl import threadpool_limits

    if not tasks:
        return []
    uses_torch = any(t.model.family in NETWORK_FAMILIES for t in tasks)
    # The costliest first, so that no worker is left with a long fit at the end.
    order = sorted(range(len(tasks)), key=lambda i: -tasks[i].model.cost * tasks[i].size)
    # With jobs == 1 the worker set-up runs here: the contexts restore this process's threads.
    try:
        with threadpool_limits(limits=1), torch_threads(1, needed=uses_torch):
            done = run_pool(
                run_task,
                [tasks[i] for i in order],
                jobs,
                desc="fits",
                progress=progress,
                initializer=_init_worker,
                initargs=(data, week, uses_torch),
            )
    finally:
        _WORKER.clear()
    records: list[FitRecord | None] = [None] * len(tasks)
    for i, record in zip(order, done, strict=True):
        records[i] = record
    return [r for r in records if r is not None]
