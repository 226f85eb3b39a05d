"""MPC with an affine prediction as a QP, solved with OSQP (ADMM).

The controller solves these problems with :class:`~buildmpc_ros.core.mpc.solvers.MpcQpSolver`
(exact active-set and interior-point solvers, chosen by size); this OSQP solver stays for the
comparison in the benchmark and for users who ask for OSQP.

Formulation
-----------
Every affine model hands the controller an :class:`~buildmpc_ros.core.types.AffinePrediction`,
``y = offset_c + G u`` with ``G`` the (N·R, N·R) block lower-triangular gain from every earlier
duty to every later temperature. The QP is written in *condensed* form, with the duties ``u``
and the slacks ``eps`` (kelvin) as the only variables, row-major over (step k, room i)::

    minimise    (1/lambda) sum R u^2 + sum eps                  (the paper's cost / lambda)
    subject to  G u + eps  >=  lower_c - offset_c               (N·R rows)
                G u - eps  <=  upper_c - offset_c               (N·R rows)
                0 <= u <= duty_max,   eps >= 0                  (2·N·R rows)

Why condensed rather than sparse (temperatures as extra variables with ``y = o + G u`` as
equality rows): the prediction arrives already condensed, ``G`` is dense below its diagonal
whatever the model, so the sparse form would add N·R variables and N·R equality rows without
making anything sparser; and ADMM treats equality rows as stiff constraints (OSQP raises their
penalty a thousandfold), which slows convergence on exactly the rows that carry the dynamics.

Why it is well scaled: the constant part of the prediction moves into the bounds, so every row
compares a *deviation* from the free response (a few kelvin at most) with a deviation of the
bound, never a temperature of ~20 °C with another (OSQP's relative tolerance is measured
against the size of the row values, so rows of absolute temperatures would let errors twenty
times larger pass). The cost is divided by ``lambda`` so one kelvin of violation per step costs
1 and the duties (0..1) and slacks (K) are of one order. OSQP's default tolerances (1e-3, no
polishing) are still not enough: on 100 random problems of N = 12..14 steps and 2..3 rooms the
worst plan they accepted cost 12.5 % more than the optimum (median 6e-5), because for a linear
programme (``R = 0``) ADMM approaches the optimum slowly. The solver therefore runs at 1e-7
and polishes (re-solves the KKT system on the identified active set); on 300 such problems the
worst objective error against CVXOPT at 1e-14 was 1.7e-7 and the worst duty error (R > 0)
4e-6. Degenerate linear programmes can take tens of thousands of iterations (about 0.3 s for
N = 14, R = 3), hence the generous default ``max_iter``; the time limit is the real guard.

Reuse between steps
-------------------
OSQP is set up once, on the first solve (its Ruiz scaling is computed from those data), with the
full structural pattern of ``G`` (every entry with ``j <= k``, zero or not), so a random forest
whose gains change every step is handled by an update of the values of A (``Ax``) and of the
bounds, never a new setup. Each solve is warm-started from the previous solution shifted one
step forward (the first step dropped, the last repeated), primal and dual. On degenerate
linear programmes (``R = 0``) that guess can, rarely, stall ADMM for the whole iteration budget
where a cold start converges (seen once in several hundred steps), so a warm-started attempt
gets at most 20 000 iterations and, if it ends without a solution (other than by the time
limit), the solve is repeated once from zero within what is left of the time limit.

OSQP statuses are mapped as: solved -> ``"optimal"``; solved inaccurate -> ``"inaccurate"``;
time limit reached -> ``"time_limit"``; maximum iterations, primal or dual infeasible (neither
can happen with slacks and bounded duties), non-convex, interrupted, unsolved -> ``"failed"``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from buildmpc_ros.core.mpc.problem import (
    STATUS_FAILED,
    STATUS_INACCURATE,
    STATUS_OPTIMAL,
    STATUS_TIME_LIMIT,
    USABLE_STATUSES,
    MpcProblem,
    MpcSolution,
    MpcWeights,
    check_solve_shapes,
    check_solver_arguments,
    plan_solution,
    resolve_weights,
)
from buildmpc_ros.core.types import AffinePrediction

__all__ = ["AffineMpcSolver", "MpcSolution", "shift_plan"]

_STATUS_MAP = {
    osqp.SolverStatus.OSQP_SOLVED: STATUS_OPTIMAL,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE: STATUS_INACCURATE,
    osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED: STATUS_TIME_LIMIT,
}
# Iteration budget of a warm-started attempt (a cold start converged within 50 000 on every
# problem tried; a stalled warm start would otherwise use the whole budget before the retry).
_WARM_MAX_ITER = 20_000
# A warm-started solve ending otherwise is repeated cold (a time limit is not: no budget left).
_NO_RETRY_OSQP = (
    osqp.SolverStatus.OSQP_SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
    osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED,
)
_POLISH_TEXT = {0: "not performed", 2: "not needed", -1: "unsuccessful", -2: "linear system error"}
# No time limit: OSQP's own default.
_NO_TIME_LIMIT_S = 1e10


def _constraint_bounds(problem: MpcProblem, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OSQP's bounds ``l <= A x <= u`` on the four row blocks of ``A`` (4 N R each).

    The blocks are the lower comfort bounds and the upper comfort bounds on the predicted
    temperature minus its free response ``offset`` (N*R,) °C, then the duty box
    ``[0, duty_max]`` and the slack's ``[0, inf)``.
    """
    nr = problem.horizon * problem.rooms
    lower = np.concatenate(
        [
            (problem.lower_c.ravel() - offset),
            np.full(nr, -np.inf),
            np.zeros(nr),
            np.zeros(nr),
        ]
    )
    upper = np.concatenate(
        [
            np.full(nr, np.inf),
            (problem.upper_c.ravel() - offset),
            np.tile(problem.duty_max, problem.horizon),
            np.full(nr, np.inf),
        ]
    )
    return lower, upper


def shift_plan(values: np.ndarray, steps: int = 1) -> np.ndarray:
    """Shift a (N, ...) plan ``steps`` forward: drop its first rows, repeat its last row."""
    values = np.asarray(values)
    if steps <= 0:
        return values.copy()
    steps = min(steps, values.shape[0] - 1)
    return np.concatenate([values[steps:], np.repeat(values[-1:], steps, axis=0)], axis=0)


class AffineMpcSolver:
    """OSQP solver of the MPC problem for affine predictions, set up once and updated.

    Parameters
    ----------
    horizon : int
        N, number of control steps.
    rooms : int
        R, number of rooms.
    weights : MpcWeights
        Default cost weights (a problem's own weights take precedence).
    eps_abs, eps_rel : float
        OSQP's absolute and relative tolerances (in the scaled problem: kelvin and unit duty).
    max_iter : int
        OSQP's iteration limit.
    time_limit_s : float or None
        OSQP's wall-time limit per solve, s; None for none.
    polish : bool
        Polish the ADMM solution on its active set.
    """

    solver_name = "osqp"

    def __init__(
        self,
        horizon: int,
        rooms: int,
        weights: MpcWeights,
        *,
        eps_abs: float = 1e-7,
        eps_rel: float = 1e-7,
        max_iter: int = 200_000,
        time_limit_s: float | None = None,
        polish: bool = True,
    ) -> None:
        check_solver_arguments(horizon, rooms, weights, time_limit_s)
        if not (eps_abs > 0 and eps_rel >= 0):
            raise ValueError(f"eps_abs must be > 0 and eps_rel >= 0, got {eps_abs}, {eps_rel}")
        if max_iter < 1:
            raise ValueError(f"max_iter must be >= 1, got {max_iter}")
        self.horizon = int(horizon)
        self.rooms = int(rooms)
        self.weights = weights
        self.settings = {
            "eps_abs": float(eps_abs),
            "eps_rel": float(eps_rel),
            "max_iter": int(max_iter),
            "time_limit": float(time_limit_s) if time_limit_s else _NO_TIME_LIMIT_S,
            "polishing": bool(polish),
            "polish_refine_iter": 10,
            "verbose": False,
            "warm_starting": True,
        }
        self._build_pattern()
        self._osqp: osqp.OSQP | None = None
        self._p_weights: np.ndarray | None = None
        self._last_x: np.ndarray | None = None
        self._last_y: np.ndarray | None = None

    # -- structure -----------------------------------------------------------------------
    def _build_pattern(self) -> None:
        """Build the CSC pattern of A and the map from ``G`` entries to its data array."""
        n, r = self.horizon, self.rooms
        nr = n * r
        indptr = [0]
        indices: list[np.ndarray] = []
        const = []  # value of each stored entry that does not come from G (NaN: from G)
        g_src = []  # for entries from G: flat index into G.reshape(nr, nr)
        for c in range(nr):
            j = c // r
            rows = np.arange(j * r, nr)  # steps k >= j: block lower-triangular pattern
            col_rows = np.concatenate([rows, nr + rows, [2 * nr + c]])
            indices.append(col_rows)
            const.append(np.concatenate([np.full(2 * rows.size, np.nan), [1.0]]))
            g_src.append(np.concatenate([rows * nr + c, rows * nr + c, [-1]]))
            indptr.append(indptr[-1] + col_rows.size)
        for c in range(nr):  # slack columns: +1 in the lower row, -1 in the upper row
            col_rows = np.array([c, nr + c, 3 * nr + c])
            indices.append(col_rows)
            const.append(np.array([1.0, -1.0, 1.0]))
            g_src.append(np.full(3, -1))
            indptr.append(indptr[-1] + 3)
        self._a_indices = np.concatenate(indices).astype(np.int64)
        self._a_indptr = np.asarray(indptr, dtype=np.int64)
        const_arr = np.concatenate(const)
        src = np.concatenate(g_src).astype(np.int64)
        self._a_from_g = np.flatnonzero(src >= 0)
        self._g_src = src[self._a_from_g]
        self._a_template = np.where(np.isnan(const_arr), 0.0, const_arr)
        k_row = np.arange(nr)[:, None] // r
        k_col = np.arange(nr)[None, :] // r
        self._noncausal = k_row < k_col
        self._n_rows = 4 * nr

    def _a_data(self, gain: np.ndarray) -> np.ndarray:
        data = self._a_template.copy()
        data[self._a_from_g] = gain.ravel()[self._g_src]
        return data

    def _p_matrix(self, weights: MpcWeights) -> tuple[sp.csc_matrix, np.ndarray]:
        nr = self.horizon * self.rooms
        diag = np.tile(2.0 * weights.input_weight_per_room(self.rooms), self.horizon)
        px = diag / weights.slack_weight
        # The duty diagonal is kept structurally even when R = 0 so weights can be updated.
        p = sp.csc_matrix(
            (px, np.arange(nr), np.concatenate([np.arange(nr + 1), np.full(nr, nr)])),
            shape=(2 * nr, 2 * nr),
        )
        return p, px

    # -- solve ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the previous solution (the next solve starts cold)."""
        self._last_x = None
        self._last_y = None

    def solve(
        self, prediction: AffinePrediction, problem: MpcProblem, warm_start: bool = True
    ) -> MpcSolution:
        """Solve one MPC step.

        Parameters
        ----------
        prediction : AffinePrediction
            ``offset_c`` (N, R) °C and ``gain_c`` (N, R, N, R) °C per unit duty, causal
            (``gain_c[k, :, j, :] == 0`` for ``j > k``).
        problem : MpcProblem
            Bounds (N, R) °C, ``duty_max`` (R,), optional weights.
        warm_start : bool
            Start from the previous solution shifted one step; False starts from zero.

        Returns
        -------
        MpcSolution
            Duties clipped into ``[0, duty_max]``; temperatures, slack and objective computed
            from the prediction for those duties (so always consistent and feasible).
        """
        gain, offset = self._checked_prediction(prediction, problem)
        weights = resolve_weights(problem, self.weights)
        lower, upper = _constraint_bounds(problem, offset)
        q = np.concatenate([np.zeros(self._nr), np.ones(self._nr)])
        a_data = self._a_data(gain)

        start = time.perf_counter()
        self._load(weights, q, lower, upper, a_data)
        result, iterations = self._run(warm_start and self._last_x is not None, start)
        elapsed = time.perf_counter() - start
        status, text = self._status(result.info)
        x = np.asarray(result.x, dtype=float)
        if x.shape != (2 * self._nr,) or not np.isfinite(x).all():
            status = STATUS_FAILED
        plan = None
        if status in USABLE_STATUSES:
            self._last_x = x.copy()
            self._last_y = np.asarray(result.y, dtype=float).copy()
            plan = x[: self._nr]
        else:
            self.reset()
        return plan_solution(
            plan,
            prediction.temperatures,
            problem,
            weights,
            status=status,
            status_text=text,
            iterations=iterations,
            solve_time_s=elapsed,
            solver=self.solver_name,
        )

    @property
    def _nr(self) -> int:
        """N * R, the number of duty (and of slack) variables."""
        return self.horizon * self.rooms

    def _checked_prediction(
        self, prediction: AffinePrediction, problem: MpcProblem
    ) -> tuple[np.ndarray, np.ndarray]:
        """The gain (N*R, N*R) °C per unit duty and offset (N*R,) °C, checked.

        Raises
        ------
        ValueError
            When the prediction or the problem is not of the solver's (N, R) shape, or the
            prediction is non-finite or not causal.
        """
        n, r = self.horizon, self.rooms
        check_solve_shapes(prediction, problem, n, r)
        gain = prediction.gain_c.reshape(n * r, n * r)
        offset = prediction.offset_c.ravel()
        if not (np.isfinite(gain).all() and np.isfinite(offset).all()):
            raise ValueError("prediction contains non-finite values")
        if np.any(gain[self._noncausal] != 0):
            raise ValueError("prediction is not causal: gain_c[k, :, j, :] != 0 for some j > k")
        return gain, offset

    def _load(
        self,
        weights: MpcWeights,
        q: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        a_data: np.ndarray,
    ) -> None:
        """Set OSQP up on the first solve; later only update the data that changes.

        The sparsity pattern of ``P`` and ``A`` is the same for every step, so one OSQP
        workspace (and its factorisation pattern) serves all of them.
        """
        if self._osqp is None:
            p, px = self._p_matrix(weights)
            a = sp.csc_matrix(
                (a_data, self._a_indices, self._a_indptr), shape=(self._n_rows, 2 * self._nr)
            )
            self._osqp = osqp.OSQP()
            self._osqp.setup(p, q, a, lower, upper, **self.settings)
            self._p_weights = px
        else:
            _, px = self._p_matrix(weights)
            kwargs = {"q": q, "l": lower, "u": upper, "Ax": a_data}
            if not np.array_equal(px, self._p_weights):
                kwargs["Px"] = px
                self._p_weights = px
            self._osqp.update(**kwargs)

    def _run(self, warm: bool, start: float) -> tuple[Any, int]:
        """Solve from the shifted previous solution (``warm``) or from zero.

        Parameters
        ----------
        warm : bool
            Start from the previous primal and dual solution shifted one step.
        start : float
            ``time.perf_counter()`` when the solve began (the time limit counts from it).

        Returns
        -------
        result : OSQP result
        iterations : int
            ADMM iterations, of both attempts when the warm one was retried cold.
        """
        n, r = self.horizon, self.rooms
        if warm:
            x0 = np.concatenate(
                [shift_plan(block.reshape(n, r)).ravel() for block in np.split(self._last_x, 2)]
            )
            y0 = np.concatenate(
                [shift_plan(block.reshape(n, r)).ravel() for block in np.split(self._last_y, 4)]
            )
            self._osqp.warm_start(x=x0, y=y0)
        else:
            self._osqp.warm_start(x=np.zeros(2 * self._nr), y=np.zeros(self._n_rows))
        budget = self.settings["max_iter"]
        if warm:
            self._osqp.update_settings(max_iter=min(budget, _WARM_MAX_ITER))
        result = self._osqp.solve(raise_error=False)
        iterations = int(result.info.iter)
        if warm:
            self._osqp.update_settings(max_iter=budget)
        if warm and result.info.status_val not in _NO_RETRY_OSQP:
            # ADMM converges from any start, but on degenerate linear programmes a shifted
            # dual guess can stall it where a cold start converges; the warm attempt gets a
            # smaller budget and the cold retry the rest of the time limit.
            remaining_s = self.settings["time_limit"] - (time.perf_counter() - start)
            if remaining_s > 0:
                self._osqp.update_settings(time_limit=remaining_s)
                self._osqp.warm_start(x=np.zeros(2 * self._nr), y=np.zeros(self._n_rows))
                result = self._osqp.solve(raise_error=False)
                iterations += int(result.info.iter)
                self._osqp.update_settings(time_limit=self.settings["time_limit"])
        return result, iterations

    def _status(self, info: Any) -> tuple[str, str]:
        """The solution status and its text (with the polishing outcome) from OSQP's info."""
        status = _STATUS_MAP.get(info.status_val, STATUS_FAILED)
        text = str(info.status)
        polish = int(getattr(info, "status_polish", 0))
        if self.settings["polishing"] and polish != 1:
            text += f" (polish: {_POLISH_TEXT.get(polish, str(polish))})"
        return status, text
