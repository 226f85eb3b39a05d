"""The interface every dynamics model implements, and the checks they share.

A dynamics model predicts the room temperatures over an MPC horizon from

- a *history* (:class:`~buildmpc_ros.core.types.Dataset`) whose **last row is now** (t0): its
  ``temperature_c`` is measured now, while its ``energy_j``/``duty``/``supply_c`` belong to the
  step that is being decided and are ignored (they may be NaN);
- a disturbance :class:`~buildmpc_ros.core.types.Forecast` for the horizon steps 0..N-1;
- the planned valve duty cycles ``duty`` (N, R), 0..1, the MPC's decision variable.

``predict`` returns the temperature at the *end* of each horizon step, (N, R) in °C. Models
that are affine in the duty (ARMAX, random forest with linear leaves) also return that map
exactly as an :class:`~buildmpc_ros.core.types.AffinePrediction` from ``affine``.

Every model converts the duty to its actuator input linearly (see
:class:`~buildmpc_ros.core.models.features.ActuatorEncoder`), so the MPC decides duty cycles
whatever input the model was identified with.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from buildmpc_ros.core.models.features import (
    ActuatorEncoder,
    Site,
    Timeline,
    data_timelines,
    history_timeline,
    neighbour_matrix,
    window_starts,
)
from buildmpc_ros.core.types import AffinePrediction, Dataset, Forecast

FAMILIES = ("armax", "rf", "picnn", "ficnn")


@dataclass
class FitReport:
    """What a fit did.

    Attributes
    ----------
    family : str
    rows_total : int
        Rows of the training data set.
    rows_used : dict room -> int
        Training samples used per room after dropping rows whose lags cross a gap or a NaN.
    dof : int
        Number of fitted parameters (degrees of freedom) of the model.
    fit_time_s : float
        Wall time of the fit, s.
    train_rmse_c : dict room -> float
        Root mean squared one-step training error per room, °C.
    details : dict
        Family-specific information (JSON-able).
    """

    family: str
    rows_total: int
    rows_used: dict[str, int]
    dof: int
    fit_time_s: float
    train_rmse_c: dict[str, float] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)


class DynamicsModel(ABC):
    """A model of the rooms' thermal dynamics for MPC.

    Subclasses set ``family`` and implement :meth:`fit`, :meth:`_predict_timeline`,
    :meth:`to_arrays` and :meth:`from_arrays` (and :meth:`affine` when ``is_affine``).

    Parameters
    ----------
    room_names : list of str, length R
    step_s : float
        Control step Δt the model is identified for, s.
    actuator : {"energy", "valve", "valve_supply"}
        Actuator input of the model, see :class:`ActuatorEncoder`.
    """

    family: ClassVar[str] = ""
    is_affine: ClassVar[bool] = False

    def __init__(self, room_names: list[str], step_s: float, actuator: str = "energy") -> None:
        room_names = [str(r) for r in room_names]
        if not room_names:
            raise ValueError("room_names must not be empty")
        if len(set(room_names)) != len(room_names):
            raise ValueError(f"room_names must be unique, got {room_names}")
        if not (math.isfinite(step_s) and step_s > 0):
            raise ValueError(f"step_s must be positive and finite, got {step_s}")
        self.room_names = room_names
        self.step_s = float(step_s)
        self.encoder = ActuatorEncoder(actuator, len(room_names), self.step_s)
        # Set by fit (or from_arrays): the neighbour lists and the site of the training data.
        self.neighbours: dict[str, list[str]] = {}
        self.site = Site()
        self.training: dict[str, Any] = {}
        self._fitted = False

    # ------------------------------------------------------------------ interface
    @property
    @abstractmethod
    def lags_required(self) -> int:
        """Rows of history that ``predict``/``affine`` need (the last row is now)."""

    @property
    def past_steps(self) -> int:
        """Past control steps whose inputs and disturbances the model reads."""
        return self.lags_required - 1

    @property
    def actuator(self) -> str:
        return self.encoder.kind

    @property
    def rooms(self) -> int:
        return len(self.room_names)

    @property
    def fitted(self) -> bool:
        return self._fitted

    @abstractmethod
    def fit(self, data: Dataset) -> FitReport:
        """Identify the model from ``data``.

        Rows whose lags cross a gap in ``time_s`` or a NaN are dropped; a ``ValueError``
        ("need at least ... rows ...") is raised when too few remain.
        """

    def predict(self, history: Dataset, forecast: Forecast, duty: np.ndarray) -> np.ndarray:
        """Open-loop prediction for planned duty cycles.

        Parameters
        ----------
        history : Dataset
            At least ``lags_required`` consecutive rows; the last row is now.
        forecast : Forecast
            Disturbances of the horizon steps 0..N-1; ``forecast.time_s[0]`` is now.
        duty : (N, R) array
            Valve duty cycle of each room in each horizon step, 0..1.

        Returns
        -------
        (N, R) array
            Room temperature at the end of each horizon step, °C.
        """
        timeline = self.timeline(history, forecast)
        duty = self.check_duty(duty, forecast.horizon)
        inputs = timeline.future_gain[:, None, :] * duty[None]
        return self._predict_timeline(timeline, inputs)[0]

    def affine(self, history: Dataset, forecast: Forecast) -> AffinePrediction:
        """The prediction as an exact affine map of the duty cycles (affine models only)."""
        raise NotImplementedError(f"{type(self).__name__} is not affine in the duty cycles")

    @abstractmethod
    def _predict_timeline(self, timeline: Timeline, inputs: np.ndarray) -> np.ndarray:
        """Predict for B windows.

        Parameters
        ----------
        timeline : Timeline
            B windows with ``past_steps`` past steps and N horizon steps.
        inputs : (B, N, R) array
            Actuator input of each horizon step in the model's units (see ActuatorEncoder).

        Returns
        -------
        (B, N, R) array of temperatures at the end of each step, °C.
        """

    @abstractmethod
    def to_arrays(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Return a JSON-able description and the numeric arrays that define the model."""

    @classmethod
    @abstractmethod
    def from_arrays(
        cls, description: dict[str, Any], arrays: dict[str, np.ndarray]
    ) -> DynamicsModel:
        """Rebuild a model written by :meth:`to_arrays`; ``ValueError`` on inconsistent data."""

    # ------------------------------------------------------------------ shared helpers
    def predict_windows(self, data: Dataset, starts: np.ndarray, steps: int) -> np.ndarray:
        """Open-loop predictions from rows of ``data`` with the inputs applied in the data.

        Parameters
        ----------
        data : Dataset
        starts : (S,) int array
            Rows that are "now" of each prediction; each needs ``past_steps`` consecutive rows
            before it and ``steps`` after it (see :func:`window_starts`).
        steps : int
            Horizon N.

        Returns
        -------
        (S, N, R) array
            Temperatures at the end of each step, °C, driven by the actuator inputs recorded in
            the data (energies for ``actuator="energy"``) and the measured disturbances.
        """
        self.check_fitted()
        self.check_rooms(data)
        timeline = data_timelines(
            data,
            np.asarray(starts, dtype=np.int64),
            self.past_steps,
            steps,
            self.encoder,
            self.site,
            self.neighbours,
        )
        return self._predict_timeline(timeline, timeline.future_input)

    def valid_starts(self, data: Dataset, steps: int) -> np.ndarray:
        """Rows of ``data`` from which a ``steps``-step prediction can be checked (see
        :func:`window_starts`)."""
        return window_starts(data, self.past_steps, steps)

    def timeline(self, history: Dataset, forecast: Forecast) -> Timeline:
        """Check ``history`` and ``forecast`` and stack them into a one-window timeline."""
        self.check_fitted()
        self.check_rooms(history)
        if not math.isclose(forecast.step_s, self.step_s, rel_tol=1e-9):
            raise ValueError(
                f"forecast step_s {forecast.step_s} differs from the model's {self.step_s}"
            )
        return history_timeline(
            history, forecast, self.past_steps, self.encoder, self.site, self.neighbours
        )

    def check_duty(self, duty: np.ndarray, horizon: int) -> np.ndarray:
        duty = np.asarray(duty, dtype=float)
        if duty.shape != (horizon, self.rooms):
            raise ValueError(f"duty must have shape ({horizon}, {self.rooms}), got {duty.shape}")
        if not np.isfinite(duty).all():
            raise ValueError("duty must be finite")
        return duty

    def check_rooms(self, data: Dataset) -> None:
        if list(data.room_names) != self.room_names:
            raise ValueError(
                f"data rooms {list(data.room_names)} do not match the model's {self.room_names}"
            )
        if not math.isclose(data.step_s, self.step_s, rel_tol=1e-9):
            raise ValueError(f"data step_s {data.step_s} differs from the model's {self.step_s}")

    def check_fitted(self) -> None:
        if not self._fitted:
            raise ValueError(f"{type(self).__name__} is not fitted; call fit() first")

    def _adopt_data(self, data: Dataset) -> None:
        """Take the neighbour lists and the site from the training data."""
        self.check_rooms(data)
        self.neighbours = {r: list(data.neighbours.get(r, [])) for r in self.room_names}
        self.site = Site(data.latitude_deg, data.longitude_deg, data.altitude_m)

    def _training_info(self, data: Dataset, fit_time_s: float) -> dict[str, Any]:
        finite = np.isfinite(data.time_s)
        return {
            "rows": len(data),
            "time_start_s": float(data.time_s[finite].min()) if finite.any() else None,
            "time_end_s": float(data.time_s[finite].max()) if finite.any() else None,
            "fit_time_s": float(fit_time_s),
        }

    def _neighbour_matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """The neighbour weights (R, R) and the flags (R,) of rooms with neighbours."""
        return neighbour_matrix(self.room_names, self.neighbours)

    def _mark_fitted(self, data: Dataset, start_s: float) -> float:
        """Mark the model fitted and record its training; return the fit time, s.

        ``start_s`` is the ``time.perf_counter()`` when the fit began.
        """
        self._fitted = True
        elapsed = time.perf_counter() - start_s
        self.training = self._training_info(data, elapsed)
        return elapsed

    def _fit_report(
        self,
        data: Dataset,
        fit_time_s: float,
        rows_used: dict[str, int],
        train_rmse_c: dict[str, float],
        dof_per_room: dict[str, int],
        details: dict[str, Any],
    ) -> FitReport:
        """The report of a fit on ``data``: ``dof`` is the sum of ``dof_per_room``."""
        return FitReport(
            family=self.family,
            rows_total=len(data),
            rows_used=rows_used,
            dof=int(sum(dof_per_room.values())),
            fit_time_s=fit_time_s,
            train_rmse_c=train_rmse_c,
            details=details,
        )

    def _common_description(self) -> dict[str, Any]:
        return {
            "family": self.family,
            "room_names": list(self.room_names),
            "step_s": self.step_s,
            "actuator": self.encoder.kind,
            "neighbours": {r: list(v) for r, v in self.neighbours.items()},
            "site": self.site.to_dict(),
            "training": dict(self.training),
        }

    def _common_arrays(self) -> dict[str, np.ndarray]:
        return {"actuator.p_open_w": self.encoder.p_open_w.copy()}

    def _restore_common(self, description: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        neighbours = description.get("neighbours", {})
        if not isinstance(neighbours, dict):
            raise ValueError("neighbours must be a mapping room -> list of rooms")
        for room, others in neighbours.items():
            unknown = [r for r in [room, *others] if r not in self.room_names]
            if unknown:
                raise ValueError(f"neighbours name unknown rooms {unknown}")
        self.neighbours = {r: list(neighbours.get(r, [])) for r in self.room_names}
        self.site = Site.from_dict(description.get("site", {}))
        self.training = dict(description.get("training", {}))
        p_open = require_array(arrays, "actuator.p_open_w", (3, self.rooms))
        self.encoder.p_open_w = p_open.copy()


def require_array(
    arrays: dict[str, np.ndarray], name: str, shape: tuple[int, ...], dtype: str = "float"
) -> np.ndarray:
    """Return ``arrays[name]`` after checking its shape and kind; ``ValueError`` otherwise."""
    if name not in arrays:
        raise ValueError(f"model arrays lack {name!r}")
    array = np.asarray(arrays[name])
    if array.shape != tuple(shape):
        raise ValueError(f"array {name!r} must have shape {tuple(shape)}, got {array.shape}")
    if dtype == "float":
        if array.dtype.kind != "f":
            raise ValueError(f"array {name!r} must be floating point, got {array.dtype}")
        return array.astype(np.float64, copy=False)
    if dtype == "int":
        if array.dtype.kind not in "iu":
            raise ValueError(f"array {name!r} must be integer, got {array.dtype}")
        return array.astype(np.int64, copy=False)
    raise ValueError(f"unknown dtype kind {dtype!r}")


def require_int(description: dict[str, Any], name: str, low: int, high: int) -> int:
    """Return the integer ``description[name]`` checked to lie in ``[low, high]``."""
    value = description.get(name)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {value}")
    return value


def mean_squared_error_c2(predicted: np.ndarray, measured: np.ndarray) -> float:
    """Mean of the squared differences over the finite entries, °C²."""
    error = np.asarray(predicted, dtype=float) - np.asarray(measured, dtype=float)
    error = error[np.isfinite(error)]
    if error.size == 0:
        raise ValueError("no finite prediction errors to average")
    return float(np.mean(error**2))
