"""MPC with an input-convex neural network (ICNN) model: a convex-concave procedure on SLSQP.

The model
---------
An ICNN model hands the controller a function of the (N, R) duty plan giving the (N, R)
temperatures at the end of each step (history and forecast are closed over), in one of two
forms:

- a *plan model* (:class:`~buildmpc_ros.core.models.icnn_plan.IcnnPlanModel`, from
  :meth:`IcnnModel.plan_model`): an object with ``value(duty) -> (N, R)`` and
  ``value_and_jacobian(duty) -> ((N, R), (N, R, N, R))`` on NumPy arrays, evaluated in NumPy
  from the network's weights (about a millisecond for a value and its exact Jacobian at
  3 rooms x 12 steps, against 50-150 ms with torch autograd, whose per-operation overhead
  dominates at this size);
- any differentiable torch function ``predict(duty) -> temperature``; values and exact
  Jacobians then come from torch autograd
  (:func:`~buildmpc_ros.core.mpc.plan_models.evaluate_with_jacobian`).

The network is convex and non-decreasing in its
*signed* actuator input: in heating mode it is fed ``+duty``, so the temperature is convex and
non-decreasing in the duty; in cooling mode it is fed ``-duty``, so the temperature is convex
(a convex function of an affine map) and non-increasing in the duty. **In both modes every
predicted temperature is a convex function of the duty plan**, which is all the solver uses.

Which constraints are convex
----------------------------
With ``y`` convex in ``u``:

- the upper comfort bound ``y(u) - eps <= upper_c`` is convex (convex <= affine);
- the lower comfort bound ``y(u) + eps >= lower_c`` is not (its feasible set is the
  complement of a convex set in general). This is the paper's remark that the problem is
  convex only without lower output bounds.

In heating the non-convex lower bound is the one that usually binds (the controller heats to
stay above it); in cooling the binding bound is the upper one, which is convex, and the lower
bound is normally slack.

What the solver does (the same in both modes)
---------------------------------------------
A convex-concave procedure. Starting from a plan ``u_0`` (the previous solution shifted one
step, or half the maximum duty), iteration t

1. evaluates ``y(u_t)`` and its exact Jacobian ``J_t`` (plan model or torch autograd);
2. replaces the lower bound by its linearisation ``y(u_t) + J_t (u - u_t) + eps >= lower_c``.
   For a convex ``y`` the tangent under-estimates ``y`` everywhere, so every plan that
   satisfies the linearised bound satisfies the true one: the subproblem is a convex *inner*
   restriction of the MPC problem;
3. solves that convex subproblem in (u, eps) with SciPy's SLSQP, with the exact cost gradient,
   the upper bound kept exact (nonlinear, with its exact Jacobian from autograd) and the
   linearised lower bound as a linear constraint;
4. re-evaluates the model at the new plan and recomputes the slack from the *true*
   prediction (so the reported plan is exactly feasible and its cost exact); the plan at the
   linearisation point is feasible for the next subproblem, so the cost never increases.

It stops when an iteration lowers the cost by less than ``ccp_tol`` (relative), usually after
two to four iterations. Where no lower bound is finite, the first subproblem is the MPC
problem itself (convex) and one iteration suffices. The result is a stationary point of the
MPC problem; when the lower bounds are inactive at it, it is the global optimum.

Practicalities: the cost is divided by ``lambda`` (as in ``qp.py``); SLSQP runs at
``ftol = 1e-12``, which resolves duties to ~1e-5 where the cost is flat; the model is
differentiated only at the points SLSQP accepts (trial points of its line search need values
only), for a torch function with the faster of two autograd strategies (batched ``jacrev`` or
one backward pass per output, timed on the first solve); dense linear algebra runs on one BLAS
thread, an order of magnitude faster than several at this size.

With a plan model a step takes a few tens of milliseconds (3 rooms x 12 steps), split between
SLSQP's own iterations and the model evaluations; a second-order method would save SLSQP
iterations but not model evaluations, which the few iterations here do not justify.

Should a model not be convex after all, the reported plan is still feasible (the slack is
recomputed from the true prediction) but the cost may be above the optimum.

:func:`solve_with_cobyla` solves the same problem with SciPy's derivative-free COBYLA on the
true constraints, as the paper did; it is kept for benchmarks and comparison. SciPy >= 1.16
runs COBYLA through its Python port of PRIMA, which costs tens of milliseconds per model
evaluation at N·R ≈ 36 and needs hundreds to thousands of evaluations.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from scipy.optimize import minimize
from threadpoolctl import ThreadpoolController

from buildmpc_ros.core.mpc.plan_models import (
    JACOBIAN_METHODS,
    CachedPlanModel,
    EvaluationTimeError,
    TorchPredict,
    as_plan_model,
    checked_temperature,
)
from buildmpc_ros.core.mpc.problem import (
    STATUS_FAILED,
    STATUS_INACCURATE,
    STATUS_OPTIMAL,
    STATUS_TIME_LIMIT,
    MpcProblem,
    MpcSolution,
    MpcWeights,
    check_solver_arguments,
    clip_duty,
    evaluate_plan,
    resolve_weights,
)
from buildmpc_ros.core.mpc.qp import shift_plan

__all__ = ["ConvexMpcSolver", "solve_with_cobyla"]

_THREADPOOLS: ThreadpoolController | None = None


def _one_blas_thread() -> Any:
    """A context limiting BLAS to one thread.

    The controller (a scan of the loaded libraries, ~4 ms) is made once per process, not per
    solve: at tens of milliseconds per solve the scan would be a sizeable share.
    """
    global _THREADPOOLS
    if _THREADPOOLS is None:
        _THREADPOOLS = ThreadpoolController()
    return _THREADPOOLS.limit(limits=1, user_api="blas")


def _half_duty(problem: MpcProblem) -> np.ndarray:
    """Half the maximum duty in every step, (N, R): the default starting plan."""
    return np.repeat(problem.duty_max[None, :] / 2.0, problem.horizon, axis=0)


@dataclass(frozen=True)
class _SlackProblem:
    """The MPC problem over ``x = [duty (N*R), slack (N*R)]``, as SciPy's solvers see it.

    The cost is ``sum(w u^2) / lambda + sum(slack)`` (the MPC cost divided by ``lambda``,
    which keeps it well scaled for large slack weights); the comfort bounds, relaxed by the
    slack, are the constraints.

    Attributes
    ----------
    rooms_steps : int
        N * R, the number of duty (and of slack) variables.
    input_weight : (N*R,) array
        Input weight of each duty variable (step-major, as ``duty.ravel()``).
    slack_weight : float
        ``lambda``, the weight of one kelvin-step of comfort violation.
    lower, upper : (N*R,) arrays
        Comfort bounds, °C (infinite where there is none).
    has_lower, has_upper : (N*R,) bool arrays
        Where the bounds are finite.
    bounds : list of (float, float or None)
        SciPy's box bounds: ``[0, duty_max]`` for the duty, ``[0, inf)`` for the slack.
    """

    rooms_steps: int
    input_weight: np.ndarray
    slack_weight: float
    lower: np.ndarray
    upper: np.ndarray
    has_lower: np.ndarray
    has_upper: np.ndarray
    bounds: list[tuple[float, float | None]]

    @classmethod
    def build(cls, problem: MpcProblem, weights: MpcWeights) -> _SlackProblem:
        """The slack problem of ``problem`` with resolved ``weights``."""
        n, r = problem.horizon, problem.rooms
        nr = n * r
        lower = problem.lower_c.ravel()
        upper = problem.upper_c.ravel()
        duty_bounds = [(0.0, float(problem.duty_max[i % r])) for i in range(nr)]
        return cls(
            rooms_steps=nr,
            input_weight=np.tile(weights.input_weight_per_room(r), n),
            slack_weight=weights.slack_weight,
            lower=lower,
            upper=upper,
            has_lower=np.isfinite(lower),
            has_upper=np.isfinite(upper),
            bounds=duty_bounds + [(0.0, None)] * nr,
        )

    def cost(self, x: np.ndarray) -> float:
        """The cost of ``x`` (2 N R,), divided by ``lambda``."""
        nr = self.rooms_steps
        return float(np.dot(self.input_weight, x[:nr] ** 2) / self.slack_weight + np.sum(x[nr:]))

    def cost_grad(self, x: np.ndarray) -> np.ndarray:
        """The gradient (2 N R,) of :meth:`cost`."""
        nr = self.rooms_steps
        return np.concatenate([2.0 * self.input_weight * x[:nr] / self.slack_weight, np.ones(nr)])

    def exact_constraints(self, model: CachedPlanModel, x: np.ndarray) -> np.ndarray:
        """The comfort constraints on the true prediction, >= 0 where met, K."""
        y, eps = model.value(x), x[self.rooms_steps :]
        return np.concatenate(
            [(y + eps - self.lower)[self.has_lower], (self.upper + eps - y)[self.has_upper]]
        )

    def linearised_constraints(
        self, model: CachedPlanModel, lin_u: np.ndarray, lin_y: np.ndarray, lin_j: np.ndarray
    ) -> list[dict[str, Any]]:
        """SLSQP's constraints of one convex-concave subproblem.

        The upper bounds ``y(u) - slack <= upper`` are convex and kept exact; the lower
        bounds ``y(u) + slack >= lower`` are linearised at ``lin_u`` (N*R,), where the
        prediction is ``lin_y`` (N*R,) °C with Jacobian ``lin_j`` (N*R, N*R) K per unit duty.
        """
        nr = self.rooms_steps
        eye = np.eye(nr)
        has_upper, has_lower, upper = self.has_upper, self.has_lower, self.upper

        def upper_fun(x: np.ndarray) -> np.ndarray:
            return (upper + x[nr:] - model.value(x))[has_upper]

        def upper_jac(x: np.ndarray) -> np.ndarray:
            return np.hstack([-model.value_and_jacobian(x)[1], eye])[has_upper]

        constraints = []
        if np.any(has_upper):
            constraints.append({"type": "ineq", "fun": upper_fun, "jac": upper_jac})
        if np.any(has_lower):
            a_lo = np.hstack([lin_j, eye])[has_lower]
            b_lo = (lin_y - lin_j @ lin_u - self.lower)[has_lower]
            constraints.append(
                {
                    "type": "ineq",
                    "fun": lambda x, a=a_lo, b=b_lo: a @ x + b,
                    "jac": lambda x, a=a_lo: a,
                }
            )
        return constraints


@dataclass
class _CcpOutcome:
    """What the convex-concave procedure has found so far."""

    best_duty: np.ndarray
    status: str = STATUS_OPTIMAL
    texts: list[str] = field(default_factory=list)
    iterations: int = 0


class ConvexMpcSolver:
    """Convex-concave procedure with SLSQP subproblems for ICNN models (see module docs).

    Parameters
    ----------
    horizon, rooms : int
        N and R.
    weights : MpcWeights
        Default cost weights (a problem's own weights take precedence).
    time_limit_s : float or None
        Wall-time budget per solve, s (model evaluations included); None for none.
    max_ccp_iter : int
        Maximum number of linearisations.
    ccp_tol : float
        Stop when an iteration lowers the cost by less than ``ccp_tol * max(1, cost)``.
    ftol : float
        SLSQP's stopping tolerance on the cost (divided by ``lambda``).
    max_iter : int
        SLSQP's iteration limit per subproblem.
    dtype : torch.dtype
        Dtype of the duty tensor given to the model (float64 keeps the gradients exact to
        SLSQP's tolerances; a float32 model should convert inside ``predict``).
    jacobian : {"auto", "vmap", "loop"}
        How the Jacobian is computed (see :func:`evaluate_with_jacobian`); ``"auto"`` times
        both on the first solve and keeps the faster for the solver's lifetime.
    """

    solver_name = "ccp-slsqp"

    def __init__(
        self,
        horizon: int,
        rooms: int,
        weights: MpcWeights,
        *,
        time_limit_s: float | None = None,
        max_ccp_iter: int = 20,
        ccp_tol: float = 1e-7,
        ftol: float = 1e-12,
        max_iter: int = 500,
        dtype: torch.dtype = torch.float64,
        jacobian: str = "auto",
    ) -> None:
        if jacobian not in ("auto", *JACOBIAN_METHODS):
            raise ValueError(f"jacobian must be 'auto', 'vmap' or 'loop', got {jacobian!r}")
        check_solver_arguments(horizon, rooms, weights, time_limit_s)
        if max_ccp_iter < 1 or max_iter < 1:
            raise ValueError("max_ccp_iter and max_iter must be >= 1")
        if not (ccp_tol >= 0 and ftol > 0):
            raise ValueError(f"ccp_tol must be >= 0 and ftol > 0, got {ccp_tol}, {ftol}")
        self.horizon = int(horizon)
        self.rooms = int(rooms)
        self.weights = weights
        self.time_limit_s = time_limit_s
        self.max_ccp_iter = int(max_ccp_iter)
        self.ccp_tol = float(ccp_tol)
        self.ftol = float(ftol)
        self.max_iter = int(max_iter)
        self.dtype = dtype
        self.jacobian = jacobian if jacobian != "auto" else None
        self._last_duty: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the previous solution (the next solve starts cold)."""
        self._last_duty = None

    def solve(
        self,
        predict: TorchPredict,
        problem: MpcProblem,
        warm_start: bool = True,
        initial_duty: np.ndarray | None = None,
    ) -> MpcSolution:
        """Solve one MPC step.

        Parameters
        ----------
        predict : plan model or callable
            An object with ``value`` and ``value_and_jacobian`` on NumPy arrays (see the
            module doc), or ``predict(duty (N, R) tensor) -> (N, R) tensor`` °C; convex in
            the duty.
        problem : MpcProblem
            Bounds (N, R) °C, ``duty_max`` (R,), optional weights.
        warm_start : bool
            Start from the previous solution shifted one step (if any).
        initial_duty : (N, R) array, optional
            Explicit starting plan; takes precedence over the warm start.

        Returns
        -------
        MpcSolution
            ``status`` ``"optimal"`` when the procedure converged with successful
            subproblems, ``"inaccurate"`` when it improved the plan but a subproblem stopped
            early or the iteration limit was hit, ``"time_limit"`` when the budget ran out,
            ``"failed"`` when no improving plan was found or the model returned non-finite
            values.
        """
        # SLSQP's dense linear algebra on a few dozen variables is an order of magnitude
        # slower when BLAS spreads it over threads; one thread is the fast setting here.
        with _one_blas_thread():
            return self._solve(predict, problem, warm_start, initial_duty)

    def _solve(
        self,
        predict: TorchPredict,
        problem: MpcProblem,
        warm_start: bool,
        initial_duty: np.ndarray | None,
    ) -> MpcSolution:
        n, r = self.horizon, self.rooms
        plan_model = as_plan_model(predict, self.dtype, self)
        if (problem.horizon, problem.rooms) != (n, r):
            raise ValueError(
                f"problem is for (N, R) = ({problem.horizon}, {problem.rooms}), "
                f"the solver for ({n}, {r})"
            )
        weights = resolve_weights(problem, self.weights)
        slack_problem = _SlackProblem.build(problem, weights)
        start = time.perf_counter()
        deadline = None if self.time_limit_s is None else start + self.time_limit_s
        duty = clip_duty(self._start_plan(problem, warm_start, initial_duty), problem)
        model = CachedPlanModel(plan_model, n, r, deadline)
        outcome = _CcpOutcome(best_duty=duty)
        try:
            self._iterate(model, slack_problem, problem, weights, outcome)
        except EvaluationTimeError:
            outcome.status = STATUS_TIME_LIMIT
            outcome.texts.append("time limit reached")
        except FloatingPointError as error:
            outcome.status = STATUS_FAILED
            outcome.texts.append(str(error))
        elapsed = time.perf_counter() - start
        return self._finish(
            plan_model,
            problem,
            weights,
            outcome.best_duty,
            outcome.status,
            outcome.texts,
            outcome.iterations,
            elapsed,
        )

    def _start_plan(
        self, problem: MpcProblem, warm_start: bool, initial_duty: np.ndarray | None
    ) -> np.ndarray:
        """The plan (N, R) the procedure starts from, before clipping to the duty bounds.

        ``initial_duty`` when given, else the previous solution shifted one step (warm
        start), else half the maximum duty.
        """
        n, r = self.horizon, self.rooms
        if initial_duty is not None:
            duty = np.asarray(initial_duty, dtype=float)
            if duty.shape != (n, r):
                raise ValueError(f"initial_duty must have shape ({n}, {r}), got {duty.shape}")
            return duty
        if warm_start and self._last_duty is not None:
            return shift_plan(self._last_duty)
        return _half_duty(problem)

    def _iterate(
        self,
        model: CachedPlanModel,
        slack_problem: _SlackProblem,
        problem: MpcProblem,
        weights: MpcWeights,
        outcome: _CcpOutcome,
    ) -> None:
        """Run the convex-concave procedure from ``outcome.best_duty``, updating ``outcome``.

        Each iteration linearises the model at the best plan so far (the lower comfort
        bounds, a concave constraint, become linear; the upper bounds stay exact) and solves
        the convex subproblem with SLSQP; it stops when a subproblem's plan does not lower
        the true cost enough.

        Raises
        ------
        EvaluationTimeError
            When the time budget runs out during a model evaluation.
        FloatingPointError
            When the model returns non-finite values.
        """
        n, r = self.horizon, self.rooms
        nr = n * r
        duty = outcome.best_duty
        y0, jac0 = model.value_and_jacobian(np.concatenate([duty.ravel(), np.zeros(nr)]))
        _, best_obj = evaluate_plan(duty, y0.reshape(n, r), problem, weights)
        lin_u, lin_y, lin_j = duty.ravel().copy(), y0, jac0
        lower, upper = slack_problem.lower, slack_problem.upper
        # Without lower bounds the subproblem is the exact (convex) problem.
        exact_subproblem = not np.any(slack_problem.has_lower)
        converged, last_success = False, False
        for _ in range(self.max_ccp_iter):
            # The slack of the true prediction makes the start feasible for SLSQP.
            slack0 = np.maximum(0.0, np.maximum(lower - lin_y, lin_y - upper))
            result = minimize(
                slack_problem.cost,
                np.concatenate([lin_u, slack0]),
                jac=slack_problem.cost_grad,
                method="SLSQP",
                bounds=slack_problem.bounds,
                constraints=slack_problem.linearised_constraints(model, lin_u, lin_y, lin_j),
                options={"ftol": self.ftol, "maxiter": self.max_iter},
            )
            outcome.iterations += int(result.nit)
            outcome.texts.append(str(result.message))
            last_success = bool(result.success)
            cand = clip_duty(result.x[:nr].reshape(n, r), problem)
            cand_x = np.concatenate([cand.ravel(), np.zeros(nr)])
            cand_y = model.value(cand_x)
            if not np.isfinite(cand_y).all():
                raise FloatingPointError("model returned non-finite values")
            _, cand_obj = evaluate_plan(cand, cand_y.reshape(n, r), problem, weights)
            if cand_obj >= best_obj:
                converged = True  # no descent from the current linearisation point
                break
            improvement = best_obj - cand_obj
            outcome.best_duty, best_obj = cand, cand_obj
            if improvement <= self.ccp_tol * max(1.0, abs(cand_obj)) or exact_subproblem:
                converged = True
                break
            lin_u = cand.ravel().copy()
            lin_y, lin_j = model.value_and_jacobian(cand_x)
        if not converged:
            outcome.texts.append("convex-concave iteration limit reached")
        if not (converged and last_success):
            outcome.status = STATUS_INACCURATE

    def _finish(
        self,
        plan_model: Any,
        problem: MpcProblem,
        weights: MpcWeights,
        duty: np.ndarray,
        status: str,
        texts: list[str],
        iterations: int,
        elapsed: float,
    ) -> MpcSolution:
        temperature = checked_temperature(plan_model.value(duty), duty.shape)
        if not np.isfinite(temperature).all():
            status = STATUS_FAILED
        slack, objective = evaluate_plan(duty, temperature, problem, weights)
        if status in (STATUS_OPTIMAL, STATUS_INACCURATE):
            self._last_duty = duty.copy()
        else:
            self.reset()
        return MpcSolution(
            duty=duty,
            temperature_c=temperature,
            slack_k=slack,
            objective=objective,
            status=status,
            status_text="; ".join(texts),
            iterations=iterations,
            solve_time_s=elapsed,
            solver=self.solver_name,
        )


def solve_with_cobyla(
    predict: TorchPredict,
    problem: MpcProblem,
    weights: MpcWeights,
    *,
    initial_duty: np.ndarray | None = None,
    tol: float = 1e-6,
    max_iter: int = 20_000,
    rhobeg: float = 0.25,
    dtype: torch.dtype = torch.float64,
) -> MpcSolution:
    """Solve the ICNN MPC problem with SciPy's derivative-free COBYLA (the paper's solver).

    The true (non-linearised) comfort constraints are used; no gradients.

    Parameters
    ----------
    predict : plan model or callable
        As for :meth:`ConvexMpcSolver.solve` (only values are used).
    problem : MpcProblem
    weights : MpcWeights
        Default weights (a problem's own weights take precedence).
    initial_duty : (N, R) array, optional
        Starting plan; default half the maximum duty.
    tol : float
        COBYLA's final trust-region radius (in unit duty / kelvin).
    max_iter : int
        Maximum number of model evaluations.
    rhobeg : float
        Initial trust-region radius.
    dtype : torch.dtype
        Dtype of the duty tensor given to the model.

    Returns
    -------
    MpcSolution
        ``"optimal"`` when COBYLA reports success, ``"inaccurate"`` when it stops otherwise
        with a finite plan, ``"failed"`` when the model returns non-finite values.
    """
    n, r = problem.horizon, problem.rooms
    weights = resolve_weights(problem, weights)
    slack_problem = _SlackProblem.build(problem, weights)
    if initial_duty is None:
        u0 = _half_duty(problem)
    else:
        u0 = np.asarray(initial_duty, dtype=float)
        if u0.shape != (n, r):
            raise ValueError(f"initial_duty must have shape ({n}, {r}), got {u0.shape}")
    u0 = clip_duty(u0, problem)
    start = time.perf_counter()
    plan_model = as_plan_model(predict, dtype, None)
    y0 = checked_temperature(plan_model.value(u0), (n, r))
    slack0, _ = evaluate_plan(u0, y0, problem, weights)
    model = CachedPlanModel(plan_model, n, r, None)
    status = STATUS_OPTIMAL
    try:
        with _one_blas_thread():
            result = minimize(
                slack_problem.cost,
                np.concatenate([u0.ravel(), slack0.ravel()]),
                method="COBYLA",
                bounds=slack_problem.bounds,
                constraints=[
                    {"type": "ineq", "fun": lambda x: slack_problem.exact_constraints(model, x)}
                ],
                options={"tol": tol, "maxiter": max_iter, "rhobeg": rhobeg},
            )
        duty = clip_duty(result.x[: n * r].reshape(n, r), problem)
        text = str(result.message)
        iterations = int(getattr(result, "nfev", 0))
        if not result.success:
            status = STATUS_INACCURATE
    except FloatingPointError as error:  # pragma: no cover - depends on the model
        duty, text, iterations, status = u0, str(error), 0, STATUS_FAILED
    temperature = checked_temperature(plan_model.value(duty), (n, r))
    if not np.isfinite(temperature).all():
        status = STATUS_FAILED
    slack, objective = evaluate_plan(duty, temperature, problem, weights)
    return MpcSolution(
        duty=duty,
        temperature_c=temperature,
        slack_k=slack,
        objective=objective,
        status=status,
        status_text=text,
        iterations=iterations,
        solve_time_s=time.perf_counter() - start,
        solver="cobyla",
    )
