"""The study's tasks: one (model, size, repetition) fit each, with its own seeds; the units of
work of :mod:`buildmpc_ros.tools.cluster`, which sends the data set to each worker once and
stores each fit under the task's key."""

from __future__ import annotations

import dataclasses
import math
import warnings
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.types import Dataset
from buildmpc_ros.tools.cluster import Engine, UnitRun, UnitStore, run_units
from buildmpc_ros.tools.common import code_digest, data_digest, digest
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

    def unit_key(self, data_key: str) -> str:
        """The key of this fit's stored result: a digest of everything it depends on (the
        model's family and hyperparameters, the draw, the seed, the data's digest)."""
        return digest(
            {
                "family": self.model.family,
                "hyperparameters": self.model.plain_hyperparameters(),
                "name": self.model.name,
                "size_weeks": self.size,
                "repetition": self.repetition,
                "weeks": list(self.weeks),
                "seed": self.seed if self.model.seeded else None,
                "prediction_steps": HOUR_STEPS,
                "code": code_digest(),
                "data": data_key,
            },
            length=20,
        )


def run_task(task: Task, data: Dataset, week: np.ndarray) -> FitRecord:
    """Fit and validate one model on one draw of the (K,) ``week`` index of ``data``."""
    from buildmpc_ros.core.models.evaluation import make_model
    from buildmpc_ros.tools.train import mean_square, open_loop_errors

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


def record_json(record: FitRecord) -> dict[str, Any]:
    """A fit as stored in the unit store (NaN kept: Python's JSON writes and reads it)."""
    return dataclasses.asdict(record)


def record_from_json(stored: dict[str, Any]) -> FitRecord:
    """The fit :func:`record_json` stored (a JSON null, if any, as NaN)."""
    per_room = {
        room: math.nan if value is None else float(value)
        for room, value in stored["mse_c2_per_room"].items()
    }
    return FitRecord(**{**stored, "mse_c2_per_room": per_room})


def fit_store(cache_dir: Path) -> UnitStore:
    """The stored fits of the study: ``CACHE/fits/KEY.json``."""
    return UnitStore(cache_dir / "fits", record_json, record_from_json)


def run_tasks(
    tasks: Sequence[Task],
    data: Dataset,
    week: np.ndarray,
    engine: Engine,
    store: UnitStore | None = None,
    on_result: Callable[[int], None] | None = None,
) -> UnitRun:
    """Run the ``tasks`` not in ``store`` on ``engine``; the run's results in the order of
    ``tasks``."""
    uses_torch = any(t.model.family in NETWORK_FAMILIES for t in tasks)
    data_key = data_digest(data)
    # The costliest first, so that no worker is left with a long fit at the end.
    order = sorted(range(len(tasks)), key=lambda i: -tasks[i].model.cost * tasks[i].size)
    ordered = [tasks[i] for i in order]
    run = run_units(
        run_task,
        ordered,
        [t.unit_key(data_key) for t in ordered],
        engine,
        shared={"data": data, "week": week},
        store=store,
        desc="fits",
        uses_torch=uses_torch,
        on_result=on_result,
    )
    back = [0] * len(tasks)
    for position, i in enumerate(order):
        back[i] = position
    return UnitRun(
        results=[run.results[p] for p in back],
        walls_s=[run.walls_s[p] for p in back],
        computed=[run.computed[p] for p in back],
        cpu_s=[run.cpu_s[p] for p in back],
    )
