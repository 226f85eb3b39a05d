"""Model predictions as the ICNN MPC solvers see them: *plan models*.

A plan model has ``value(duty (N, R)) -> (N, R)`` temperatures, °C, and
``value_and_jacobian(duty) -> ((N, R), (N, R, N, R))`` on NumPy arrays. An ICNN's own plan
model (:class:`~buildmpc_ros.core.models.icnn_plan.IcnnPlanModel`) evaluates in NumPy; any
differentiable torch function ``predict(duty) -> temperature`` becomes one through
:func:`as_plan_model`, its exact Jacobians from torch autograd
(:func:`evaluate_with_jacobian`). :class:`CachedPlanModel` keeps the last evaluations for the
optimisers, which ask for the same point repeatedly.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

if TYPE_CHECKING:
    from buildmpc_ros.core.mpc.convex import ConvexMpcSolver

#: ``predict(duty (N, R) tensor) -> temperature (N, R) tensor``, °C.
TorchPredict = Callable[[torch.Tensor], torch.Tensor]


class EvaluationTimeError(Exception):
    """Raised inside an optimiser's callback when the wall-time budget is spent."""


JACOBIAN_METHODS = ("vmap", "loop")


def evaluate_with_jacobian(
    predict: TorchPredict,
    duty: np.ndarray,
    dtype: torch.dtype = torch.float64,
    method: str = "vmap",
) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate the model and its exact Jacobian with reverse-mode autograd.

    Parameters
    ----------
    predict : callable
        ``predict(duty (N, R) tensor) -> (N, R) tensor`` of temperatures, °C.
    duty : (N, R) array
        Duty plan.
    dtype : torch.dtype
        Dtype of the tensor given to ``predict``.
    method : {"vmap", "loop"}
        ``"vmap"``: ``torch.func.jacrev``, all backward passes batched (fast for models made
        of a few large tensor operations); ``"loop"``: ``torch.autograd.functional.jacobian``,
        one forward pass and one backward pass per output (faster for models that are long
        sequences of small operations, and works for modules that vmap cannot trace, to
        which ``"vmap"`` falls back).

    Returns
    -------
    temperature_c : (N, R) array
    jacobian : (N, R, N, R) array
        ``jacobian[k, i, j, m] = d temperature[k, i] / d duty[j, m]``, K per unit duty.
    """
    if method not in JACOBIAN_METHODS:
        raise ValueError(f"method must be one of {JACOBIAN_METHODS}, got {method!r}")
    duty = np.asarray(duty, dtype=float)
    x = torch.as_tensor(duty, dtype=dtype)

    def with_value(u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        y = predict(u)
        return y, y.detach()

    jac = None
    if method == "vmap":
        try:
            jac, value = torch.func.jacrev(with_value, has_aux=True)(x)
        except (RuntimeError, NotImplementedError):
            # Not functorch-compatible (in-place writes into fresh tensors, .item(), ...).
            jac = None
    if jac is None:
        value = predict(x).detach()
        jac = torch.autograd.functional.jacobian(predict, x)
    value_np = value.detach().cpu().numpy().astype(float)
    jac_np = jac.detach().cpu().numpy().astype(float)
    if value_np.shape != duty.shape or jac_np.shape != duty.shape + duty.shape:
        raise ValueError(
            f"predict must map a {duty.shape} duty plan to {duty.shape} temperatures, "
            f"got {value_np.shape}"
        )
    return value_np, jac_np


def fastest_jacobian_method(
    predict: TorchPredict, duty: np.ndarray, dtype: torch.dtype = torch.float64
) -> str:
    """Time both Jacobian methods on ``predict`` at ``duty`` and return the faster one.

    The vmap method is timed on its second call, after torch's one-time set-up.
    """
    start = time.perf_counter()
    evaluate_with_jacobian(predict, duty, dtype, "loop")
    loop_s = time.perf_counter() - start
    evaluate_with_jacobian(predict, duty, dtype, "vmap")
    start = time.perf_counter()
    evaluate_with_jacobian(predict, duty, dtype, "vmap")
    vmap_s = time.perf_counter() - start
    return "vmap" if vmap_s <= loop_s else "loop"


def torch_value(predict: TorchPredict, duty: np.ndarray, dtype: torch.dtype) -> np.ndarray:
    with torch.no_grad():
        y = predict(torch.as_tensor(np.asarray(duty, dtype=float), dtype=dtype))
    value = y.detach().cpu().numpy().astype(float)
    if value.shape != np.shape(duty):
        raise ValueError(
            f"predict must map a {np.shape(duty)} duty plan to {np.shape(duty)} "
            f"temperatures, got {value.shape}"
        )
    return value


def checked_temperature(value: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    if value.shape != tuple(shape):
        raise ValueError(
            f"predict must map a {tuple(shape)} duty plan to {tuple(shape)} temperatures, "
            f"got {value.shape}"
        )
    return value


class TorchPlanModel:
    """A torch prediction function seen through the NumPy interface of a plan model."""

    def __init__(
        self, predict: TorchPredict, dtype: torch.dtype, solver: ConvexMpcSolver | None
    ) -> None:
        self.predict = predict
        self.dtype = dtype
        self.solver = solver  # keeps the Jacobian method chosen on the first solve

    def value(self, duty: np.ndarray) -> np.ndarray:
        return torch_value(self.predict, duty, self.dtype)

    def value_and_jacobian(self, duty: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.solver is None:
            return evaluate_with_jacobian(self.predict, duty, self.dtype)
        if self.solver.jacobian is None:
            self.solver.jacobian = fastest_jacobian_method(self.predict, duty, self.dtype)
        return evaluate_with_jacobian(self.predict, duty, self.dtype, self.solver.jacobian)


def as_plan_model(predict: Any, dtype: torch.dtype, solver: ConvexMpcSolver | None) -> Any:
    """``predict`` itself when it evaluates in NumPy (an ICNN plan model), else an adapter."""
    if callable(getattr(predict, "value_and_jacobian", None)) and callable(
        getattr(predict, "value", None)
    ):
        return predict
    return TorchPlanModel(predict, dtype, solver)


class CachedPlanModel:
    """A plan model evaluated on ``x = [duty, slack]``, each result kept for its point.

    SLSQP asks for values at trial points and Jacobians at accepted points, separately and
    repeatedly at the same point: both are cached (the last point of each), and a value is
    never computed by differentiating.

    Parameters
    ----------
    plan_model : plan model
        ``value(duty (N, R)) -> (N, R)`` °C and ``value_and_jacobian``.
    horizon, rooms : int
        N and R.
    deadline : float or None
        ``time.perf_counter()`` after which a new evaluation raises ``EvaluationTimeError``.
    """

    def __init__(self, plan_model: Any, horizon: int, rooms: int, deadline: float | None) -> None:
        self.plan_model = plan_model
        self.shape = (horizon, rooms)
        self.rooms_steps = horizon * rooms
        self.deadline = deadline
        self._values: dict[bytes, np.ndarray] = {}
        self._jacobians: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def _check_time(self) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise EvaluationTimeError

    def value(self, x: np.ndarray) -> np.ndarray:
        """The prediction (N*R,) °C at the duty part of ``x``."""
        key = x[: self.rooms_steps].tobytes()
        if key in self._jacobians:
            return self._jacobians[key][0]
        if key not in self._values:
            self._check_time()
            self._values.clear()
            plan = x[: self.rooms_steps].reshape(self.shape)
            self._values[key] = checked_temperature(self.plan_model.value(plan), self.shape).ravel()
        return self._values[key]

    def value_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The prediction (N*R,) °C and its Jacobian (N*R, N*R) K per unit duty.

        Raises
        ------
        FloatingPointError
            When the model returns non-finite values.
        """
        nr = self.rooms_steps
        key = x[:nr].tobytes()
        if key not in self._jacobians:
            self._check_time()
            y, jac = self.plan_model.value_and_jacobian(x[:nr].reshape(self.shape))
            if not (np.isfinite(y).all() and np.isfinite(jac).all()):
                raise FloatingPointError("model returned non-finite values")
            self._jacobians.clear()
            self._jacobians[key] = (y.ravel(), jac.reshape(nr, nr))
        return self._jacobians[key]
