"""The MPC problem of the paper, independent of the model and of the solver.

Each control step solves (paper, problem "mpcmethodnew2")::

    min_{u, eps}  sum_k sum_i  R_i u[k, i]^2 + lambda * eps[k, i]
    s.t.          y[k, i] = f(history, forecast, u)            (the model)
                  lower_c[k, i] - eps[k, i] <= y[k, i] <= upper_c[k, i] + eps[k, i]
                  eps[k, i] >= 0
                  0 <= u[k, i] <= duty_max[i]

for horizon steps k = 0..N-1 and rooms i. ``u[k, i]`` is the duty cycle (valve open fraction)
of room i during step k and ``y[k, i]`` the predicted temperature at the *end* of step k, so
the comfort bounds of row k apply at ``time_s[k] + step_s``. There is one slack per room and
step; the slack is in kelvin and ``lambda`` is the cost of one kelvin of violation held for one
step. ``R = 0`` (the paper's computational study) turns the problem into a linear programme.

This module holds the data of the problem (:class:`MpcWeights`, :class:`MpcProblem`), the
result every solver returns (:class:`MpcSolution`), :func:`evaluate_plan`, the single place
where a plan's slack and cost are computed from its predicted temperatures, so that every
solver reports the same objective for the same plan, and :func:`plan_solution`, which turns a
QP solver's plan into its :class:`MpcSolution`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

STATUS_OPTIMAL = "optimal"
STATUS_INACCURATE = "inaccurate"
STATUS_FAILED = "failed"
STATUS_TIME_LIMIT = "time_limit"
STATUSES = (STATUS_OPTIMAL, STATUS_INACCURATE, STATUS_FAILED, STATUS_TIME_LIMIT)
#: Statuses whose plan may be applied to the plant.
USABLE_STATUSES = (STATUS_OPTIMAL, STATUS_INACCURATE)


@dataclass(frozen=True)
class MpcWeights:
    """Cost weights of the MPC problem.

    Attributes
    ----------
    input_weight : float or tuple of float
        ``R`` of the paper: weight of the squared duty cycle, per unit duty squared and step;
        one value for all rooms or one per room (length R). ``0`` gives a linear programme.
    slack_weight : float
        ``lambda`` of the paper: cost per kelvin of comfort violation and step. Positive.
    """

    input_weight: float | tuple[float, ...] = 0.0
    slack_weight: float = 100.0

    def __post_init__(self) -> None:
        values = np.atleast_1d(np.asarray(self.input_weight, dtype=float))
        if values.ndim != 1 or values.size == 0:
            raise ValueError(f"input_weight must be a scalar or a 1-D sequence, got {values}")
        if not np.isfinite(values).all() or np.any(values < 0):
            raise ValueError(f"input_weight must be finite and >= 0, got {self.input_weight}")
        if not (np.isfinite(self.slack_weight) and self.slack_weight > 0):
            raise ValueError(f"slack_weight must be finite and > 0, got {self.slack_weight}")
        if not np.isscalar(self.input_weight):
            # A tuple keeps the frozen dataclass hashable and comparable.
            object.__setattr__(self, "input_weight", tuple(float(v) for v in values))

    def input_weight_per_room(self, rooms: int) -> np.ndarray:
        """Return ``R`` as a (rooms,) array, broadcasting a scalar weight."""
        values = np.atleast_1d(np.asarray(self.input_weight, dtype=float))
        if values.size == 1:
            return np.full(rooms, float(values[0]))
        if values.size != rooms:
            raise ValueError(
                f"input_weight has {values.size} values but the problem has {rooms} rooms"
            )
        return values.copy()


@dataclass
class MpcProblem:
    """Bounds of one MPC step.

    Attributes
    ----------
    lower_c, upper_c : (N, R) arrays, °C
        Comfort bounds on the temperature at the end of each horizon step; ``-inf`` / ``+inf``
        switch a bound off. ``lower_c <= upper_c`` everywhere, no NaN.
    weights : MpcWeights or None
        Overrides the solver's weights for this step when given.
    duty_max : (R,) array
        Upper bound of the duty cycle of each room, in [0, 1]; default 1 (0 disables a room).
    """

    lower_c: np.ndarray
    upper_c: np.ndarray
    weights: MpcWeights | None = None
    duty_max: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        self.lower_c = np.asarray(self.lower_c, dtype=float)
        self.upper_c = np.asarray(self.upper_c, dtype=float)
        if self.lower_c.ndim != 2:
            raise ValueError(f"lower_c must be (N, R), got shape {self.lower_c.shape}")
        if self.upper_c.shape != self.lower_c.shape:
            raise ValueError(
                f"upper_c must have the shape of lower_c {self.lower_c.shape}, "
                f"got {self.upper_c.shape}"
            )
        if np.any(np.isnan(self.lower_c)) or np.any(np.isnan(self.upper_c)):
            raise ValueError("comfort bounds must not be NaN (use -inf/+inf for no bound)")
        if np.any(self.lower_c > self.upper_c):
            raise ValueError("lower_c must not exceed upper_c")
        if np.any(self.lower_c == np.inf) or np.any(self.upper_c == -np.inf):
            raise ValueError("lower_c cannot be +inf and upper_c cannot be -inf")
        rooms = self.lower_c.shape[1]
        if self.duty_max is None:
            self.duty_max = np.ones(rooms)
        self.duty_max = np.asarray(self.duty_max, dtype=float)
        if self.duty_max.shape != (rooms,):
            raise ValueError(f"duty_max must have shape ({rooms},), got {self.duty_max.shape}")
        if not np.all((self.duty_max >= 0) & (self.duty_max <= 1)):
            raise ValueError(f"duty_max must lie in [0, 1], got {self.duty_max}")
        if self.weights is not None and not isinstance(self.weights, MpcWeights):
            raise ValueError(f"weights must be MpcWeights or None, got {type(self.weights)}")

    @property
    def horizon(self) -> int:
        return int(self.lower_c.shape[0])

    @property
    def rooms(self) -> int:
        return int(self.lower_c.shape[1])

    @classmethod
    def constant(
        cls,
        horizon: int,
        rooms: int,
        lower_c: float,
        upper_c: float,
        weights: MpcWeights | None = None,
    ) -> MpcProblem:
        """Return a problem with the same comfort band at every step and in every room."""
        if horizon < 1 or rooms < 1:
            raise ValueError(f"horizon and rooms must be >= 1, got {horizon}, {rooms}")
        return cls(
            lower_c=np.full((horizon, rooms), float(lower_c)),
            upper_c=np.full((horizon, rooms), float(upper_c)),
            weights=weights,
        )


@dataclass
class MpcSolution:
    """A solved (or attempted) MPC step.

    Attributes
    ----------
    duty : (N, R) array
        Planned duty cycles, within ``[0, duty_max]``.
    temperature_c : (N, R) array, °C
        Predicted temperatures at the end of each step for ``duty``.
    slack_k : (N, R) array, K
        Comfort violation of the prediction, ``max(0, lower - y, y - upper)``.
    objective : float
        ``sum R u^2 + lambda * sum slack`` of the plan, in the units of the weights.
    status : str
        ``"optimal"``, ``"inaccurate"`` (usable, tolerances not all met), ``"failed"`` or
        ``"time_limit"``.
    status_text : str
        The solver's own status message.
    iterations : int
        Solver iterations (outer times inner for iterative schemes).
    solve_time_s : float
        Wall time of the solve, s.
    solver : str
        Name of the solver that produced the plan.
    """

    duty: np.ndarray
    temperature_c: np.ndarray
    slack_k: np.ndarray
    objective: float
    status: str
    status_text: str
    iterations: int
    solve_time_s: float
    solver: str

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")

    @property
    def usable(self) -> bool:
        """Whether the plan may be applied: a usable status and finite values."""
        return (
            self.status in USABLE_STATUSES
            and bool(np.isfinite(self.duty).all())
            and bool(np.isfinite(self.temperature_c).all())
        )


def check_solver_arguments(
    horizon: int, rooms: int, weights: MpcWeights, time_limit_s: float | None
) -> None:
    """The checks every MPC solver makes of its set-up; ValueError naming the argument."""
    if horizon < 1 or rooms < 1:
        raise ValueError(f"horizon and rooms must be >= 1, got {horizon}, {rooms}")
    if time_limit_s is not None and not time_limit_s > 0:
        raise ValueError(f"time_limit_s must be positive or None, got {time_limit_s}")
    if not isinstance(weights, MpcWeights):
        raise ValueError(f"weights must be MpcWeights, got {type(weights)}")
    weights.input_weight_per_room(rooms)  # validates a per-room weight's length


def check_solve_shapes(prediction: Any, problem: MpcProblem, horizon: int, rooms: int) -> None:
    """The check every QP solver makes of a solve's arguments: the prediction (anything with
    ``horizon`` and ``rooms``) and the problem are of the solver's (N, R); ValueError if not."""
    for name, item in (("prediction", prediction), ("problem", problem)):
        if (item.horizon, item.rooms) != (horizon, rooms):
            raise ValueError(
                f"{name} is for (N, R) = ({item.horizon}, {item.rooms}), "
                f"the solver for ({horizon}, {rooms})"
            )


def resolve_weights(problem: MpcProblem, default: MpcWeights) -> MpcWeights:
    """Return the problem's weights when it has its own, else ``default``."""
    return problem.weights if problem.weights is not None else default


def clip_duty(duty: np.ndarray, problem: MpcProblem) -> np.ndarray:
    """Clip a (N, R) duty plan into ``[0, duty_max]`` (solver round-off, never more)."""
    return np.clip(np.asarray(duty, dtype=float), 0.0, problem.duty_max[None, :])


def evaluate_plan(
    duty: np.ndarray,
    temperature_c: np.ndarray,
    problem: MpcProblem,
    weights: MpcWeights,
) -> tuple[np.ndarray, float]:
    """Return the minimal slack (N, R) in K and the objective of a plan.

    Parameters
    ----------
    duty : (N, R) array
        Duty cycles.
    temperature_c : (N, R) array, °C
        Predicted temperatures for ``duty``.
    problem : MpcProblem
    weights : MpcWeights

    Notes
    -----
    For a fixed plan the optimal slack is the violation itself, so recomputing it here rather
    than taking the solver's slack makes every reported plan exactly feasible and its cost
    comparable across solvers.
    """
    shape = (problem.horizon, problem.rooms)
    duty = np.asarray(duty, dtype=float)
    temperature_c = np.asarray(temperature_c, dtype=float)
    if duty.shape != shape or temperature_c.shape != shape:
        raise ValueError(
            f"duty and temperature_c must have shape {shape}, got {duty.shape}, "
            f"{temperature_c.shape}"
        )
    with np.errstate(invalid="ignore"):
        slack = np.maximum(
            0.0, np.maximum(problem.lower_c - temperature_c, temperature_c - problem.upper_c)
        )
    r = weights.input_weight_per_room(problem.rooms)
    objective = float(np.sum(r[None, :] * duty**2) + weights.slack_weight * np.sum(slack))
    return slack, objective


def plan_solution(
    plan: np.ndarray | None,
    temperatures: Callable[[np.ndarray], np.ndarray],
    problem: MpcProblem,
    weights: MpcWeights,
    *,
    status: str,
    status_text: str,
    iterations: int,
    solve_time_s: float,
    solver: str,
) -> MpcSolution:
    """The :class:`MpcSolution` of a solver's plan, the same way for every QP solver.

    Parameters
    ----------
    plan : (N, R) array or None
        The solver's duties (clipped here into ``[0, duty_max]``); None when it has no usable
        plan, which gives zero duties and a NaN objective.
    temperatures : callable
        The prediction, ``duty (N, R) -> temperature (N, R)`` °C.
    problem : MpcProblem
    weights : MpcWeights
    status, status_text, iterations, solve_time_s, solver
        As :class:`MpcSolution`.

    Returns
    -------
    MpcSolution
        Temperatures, slack and objective computed from the prediction for the clipped plan
        (:func:`evaluate_plan`), so consistent and feasible whichever solver made it.
    """
    shape = (problem.horizon, problem.rooms)
    duty = np.zeros(shape) if plan is None else clip_duty(np.reshape(plan, shape), problem)
    temperature = temperatures(duty)
    slack, objective = evaluate_plan(duty, temperature, problem, weights)
    return MpcSolution(
        duty=duty,
        temperature_c=temperature,
        slack_k=slack,
        objective=objective if plan is not None else float("nan"),
        status=status,
        status_text=status_text,
        iterations=iterations,
        solve_time_s=solve_time_s,
        solver=solver,
    )
