"""Prediction error of a dynamics model on a data set, and the model factory.

The error measure is the paper's (numerical case study): the mean squared error of an
open-loop prediction over a fixed number of steps, driven by the inputs recorded in the data
(the estimated energies for ``actuator="energy"``, the duties otherwise) and the measured
disturbances (a perfect forecast), from every row that can start one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from buildmpc_ros.core.models.base import FAMILIES, DynamicsModel
from buildmpc_ros.core.models.files import model_class
from buildmpc_ros.core.types import Dataset


def open_loop_mse(
    model: DynamicsModel, data: Dataset, steps: int, *, last_step_only: bool = False
) -> float:
    """Mean squared error of ``steps``-step open-loop predictions, °C².

    Parameters
    ----------
    model : DynamicsModel
        A fitted model.
    data : Dataset
        Validation data with the model's rooms and step.
    steps : int
        Prediction length N (2 steps of 30 min: the paper's one-hour prediction).
    last_step_only : bool
        Average only the error at the end of the N steps instead of over steps 1..N.

    Returns
    -------
    float
        Mean of the squared errors over all valid start rows (``past`` rows before and N
        rows after without a gap), the predicted steps and the rooms. Windows in which an
        input the model reads, or the measured temperature, is NaN are left out.

    Raises
    ------
    ValueError
        When no row can start a prediction.
    """
    if isinstance(steps, bool) or int(steps) != steps or steps < 1:
        raise ValueError(f"steps must be a positive integer, got {steps}")
    steps = int(steps)
    starts = model.valid_starts(data, steps)
    if starts.size == 0:
        raise ValueError(
            f"need at least {model.lags_required + steps} consecutive rows to evaluate a "
            f"{steps}-step prediction, found none"
        )
    predicted = model.predict_windows(data, starts, steps)
    measured = data.temperature_c[starts[:, None] + np.arange(1, steps + 1)[None]]
    if last_step_only:
        predicted, measured = predicted[:, -1], measured[:, -1]
    error = predicted - measured
    finite = np.isfinite(error)
    if not finite.any():
        raise ValueError("no window with finite inputs and measurements to evaluate")
    return float(np.mean(error[finite] ** 2))


def one_step_mse(model: DynamicsModel, data: Dataset) -> float:
    """Mean squared error of one-step predictions, °C² (see :func:`open_loop_mse`)."""
    return open_loop_mse(model, data, 1)


def make_model(
    family: str, room_names: list[str], step_s: float, **hyperparameters: Any
) -> DynamicsModel:
    """Create an unfitted model.

    Parameters
    ----------
    family : {"armax", "rf", "picnn", "ficnn"}
    room_names : list of str
    step_s : float, s
    **hyperparameters
        Keyword arguments of :class:`~.armax.ArmaxModel`, :class:`~.forest.ForestModel` or
        :class:`~.icnn.IcnnModel` (``kind`` is set by the family for the networks).
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown model family {family!r}; known: {list(FAMILIES)}")
    cls = model_class(family)
    if family in ("picnn", "ficnn"):
        if hyperparameters.get("kind", family) != family:
            raise ValueError(f"kind {hyperparameters['kind']!r} contradicts family {family!r}")
        hyperparameters = {**hyperparameters, "kind": family}
    try:
        return cls(room_names, step_s, **hyperparameters)
    except TypeError as error:
        raise ValueError(f"bad hyperparameters for {family}: {error}") from None


@dataclass
class ModelSpec:
    """A model family with its hyperparameters, e.g. from a configuration file.

    Attributes
    ----------
    family : {"armax", "rf", "picnn", "ficnn"}
    hyperparameters : dict
        Keyword arguments of the model class.
    """

    family: str
    hyperparameters: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"unknown model family {self.family!r}; known: {list(FAMILIES)}")

    def build(self, room_names: list[str], step_s: float) -> DynamicsModel:
        """The unfitted model for these rooms and step."""
        return make_model(self.family, room_names, step_s, **self.hyperparameters)
