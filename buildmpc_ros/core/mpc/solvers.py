"""Exact QP solvers of the affine MPC problem, chosen by the problem, with a retry chain.

Which solver
------------
- **Small problems, condensed form** (an :class:`~buildmpc_ros.core.types.AffinePrediction`,
  or a :class:`~.recursion.RecursivePrediction` with at most ``dense_max_duties`` duties,
  condensed first): DAQP, a dual active-set solver made for MPC. It solves the problem to
  machine precision in a finite number of steps (no tolerance to tune). The duty Hessian is
  zero for ``R = 0`` and the slack Hessian always is, so it runs its proximal-point
  iterations, which converge to the exact optimum of the unregularised problem (the linear
  programme of ``R = 0`` included). Between instants of one model only the free response
  changes, so the condensed matrices are kept (:class:`~.sparse.CondensedForm`) and so is
  DAQP's workspace: each instant updates the bounds and starts from the previous active set
  (a fresh set-up starts from the previous plan shifted one step).
- **Large problems, sparse form** (a recursion with more duties): PIQP, a proximal interior
  point method for sparse QPs, on the form of :func:`~.sparse.sparse_qp` whose size grows
  linearly with N·R.

Retry chain
-----------
An attempt that ends without a certified optimum (an iteration limit, cycling, a numerical
failure, a point that breaks a constraint by more than :data:`FEASIBILITY_TOL`) is never an
excuse to give up: the next solver of the chain gets the problem, ``daqp -> piqp -> clarabel``
in condensed form and ``piqp -> clarabel`` in sparse form (Clarabel: another interior-point
method, with its own KKT solver and scaling). Only when every solver failed is the status
``"failed"``, and only the time limit stops the chain early (``"time_limit"``, also when a plan
arrives after the limit: it is late). OSQP (:class:`~.qp.AffineMpcSolver`) stays available,
but ADMM needs 1e-7 tolerances and polishing to be exact here and then stalls on linear
programmes; CVXOPT (:mod:`.reference`) is the reference in the tests and benchmark.

Every plan is clipped into ``[0, duty_max]`` and evaluated with
:func:`~.problem.evaluate_plan`, so its objective is comparable across solvers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.mpc.problem import (
    STATUS_FAILED,
    STATUS_OPTIMAL,
    STATUS_TIME_LIMIT,
    MpcProblem,
    MpcSolution,
    MpcWeights,
    check_solve_shapes,
    check_solver_arguments,
    plan_solution,
    resolve_weights,
)
from buildmpc_ros.core.mpc.recursion import RecursivePrediction
from buildmpc_ros.core.mpc.sparse import CondensedForm, QpData, sparse_qp
from buildmpc_ros.core.types import AffinePrediction

__all__ = ["DENSE_MAX_DUTIES", "FEASIBILITY_TOL", "MpcQpSolver", "QpResult", "solve_qp"]

#: Largest N·R solved in condensed form. DAQP's dense work grows about as (N·R)^3, PIQP's sparse
#: work about linearly: on random 3-room problems (cold starts, a loaded 2-core machine) DAQP
#: took 2-8 ms at N·R = 36 against PIQP's 20-50 ms, both ~20 ms at 96, and 70 ms against
#: 13-25 ms at 144.
DENSE_MAX_DUTIES = 96
#: Largest violation of a row or bound of the scaled QP (K, unit duty) a solver may leave.
FEASIBILITY_TOL = 1e-6
_DAQP_OPTIMAL = 1
_DAQP_FLAGS = {
    1: "optimal",
    2: "soft optimal",
    -1: "primal infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial active set",
}
# Proximal weight of DAQP: the Hessian is singular (slacks; duties too when R = 0). Its automatic
# choice (-1) stopped as "unbounded" on 1 of ~100 linear programmes where 1e-6..1e-3 solved
# all 160 of a test set to the optimum of Clarabel (relative 4e-11) in the same time.
_DAQP_PROX = 1e-4
# DAQP reads bounds beyond this as absent.
_DAQP_INF = 1e30
# Termination of DAQP's proximal-point iterations (outer steps smaller than this). With its
# default (1e-6) it stopped "optimal" 2.4e-6 (relative) above the optimum of a linear
# programme (R = 0) of the validated plant; at 1e-12 it met Clarabel at 1e-10 tolerances
# within 1e-9 on 285 real instants and 100 random ones, in the same number of iterations.
_DAQP_ETA_PROX = 1e-12
_DAQP_SETTINGS = {"eps_prox": _DAQP_PROX, "eta_prox": _DAQP_ETA_PROX}


@dataclass
class QpResult:
    """The outcome of :func:`solve_qp`.

    Attributes
    ----------
    x : (n,) array or None
        The optimum, None when every attempt failed or time ran out.
    solver : str
        Name of the solver that found it ("" for none).
    text : str
        The attempts' messages, joined by ``"; "``.
    iterations : int
        Iterations of all attempts.
    timed_out : bool
        Whether the time limit stopped the chain.
    """

    x: np.ndarray | None
    solver: str
    text: str
    iterations: int
    timed_out: bool


class _Attempt:
    """What one solver returned: a point (or None), its message and iterations."""

    def __init__(self, x: np.ndarray | None, text: str, iterations: int) -> None:
        self.x = x
        self.text = text
        self.iterations = iterations


def _violation(qp: QpData, x: np.ndarray) -> float:
    """Largest violation of the rows and bounds of ``qp`` at ``x``."""
    ax = qp.a @ x
    with np.errstate(invalid="ignore"):
        parts = [
            np.max(qp.row_lower - ax, initial=0.0),
            np.max(ax - qp.row_upper, initial=0.0),
            np.max(qp.var_lower - x, initial=0.0),
            np.max(x - qp.var_upper, initial=0.0),
        ]
    return float(max(parts))


def _daqp(qp: QpData, warm_x: np.ndarray | None, time_left_s: float) -> _Attempt:
    import daqp

    upper = np.concatenate([qp.var_upper, qp.row_upper])
    lower = np.concatenate([qp.var_lower, qp.row_lower])
    upper[~np.isfinite(upper)] = _DAQP_INF
    lower[~np.isfinite(lower)] = -_DAQP_INF
    workspace = qp.workspace if isinstance(qp.workspace, dict) else {}
    model = workspace.get("daqp")
    iterations = 0
    if model is not None:
        # Same P and A as the QP this model last solved: only the bounds are new, and DAQP
        # starts from the active set of that solve.
        if model.update(bupper=upper, blower=lower) >= 0:
            x, _, flag, info = model.solve()
            iterations = int(info["iterations"])
            if int(flag) == _DAQP_OPTIMAL:
                return _Attempt(np.asarray(x, float), "daqp: optimal", iterations)
        workspace.pop("daqp", None)  # a stale active set must not decide: start afresh
    a = qp.a if isinstance(qp.a, np.ndarray) else qp.a.toarray()
    model = daqp.Model()
    model.settings = _DAQP_SETTINGS
    model.setup(
        np.diag(qp.p_diag),
        qp.q,
        np.ascontiguousarray(a),
        upper,
        lower,
        np.zeros(upper.size, dtype=np.int32),
        primal_start=warm_x,
    )
    x, _, flag, info = model.solve()
    iterations += int(info["iterations"])
    text = f"daqp: {_DAQP_FLAGS.get(int(flag), str(flag))}"
    ok = int(flag) == _DAQP_OPTIMAL
    if ok and qp.workspace is not None:
        workspace["daqp"] = model
    return _Attempt(np.asarray(x, float) if ok else None, text, iterations)


def _piqp(qp: QpData, warm_x: np.ndarray | None, time_left_s: float) -> _Attempt:
    import piqp

    eq = qp.equality_rows
    if isinstance(qp.a, np.ndarray):
        solver = piqp.DenseSolver()
        p = np.diag(qp.p_diag)
        a_eq, g = (qp.a[:eq] if eq else None), qp.a[eq:]
    else:
        import scipy.sparse as sp

        solver = piqp.SparseSolver()
        a = sp.csc_matrix(qp.a)
        p = sp.diags(qp.p_diag, format="csc")
        a_eq, g = (a[:eq] if eq else None), a[eq:]
    settings = solver.settings
    settings.verbose = False
    settings.eps_abs = 1e-10
    settings.eps_rel = 1e-10
    settings.eps_duality_gap_abs = 1e-10
    settings.eps_duality_gap_rel = 1e-10
    settings.max_iter = 250
    solver.setup(
        p,
        qp.q,
        a_eq,
        qp.row_upper[:eq] if eq else None,
        g,
        qp.row_lower[eq:],
        qp.row_upper[eq:],
        qp.var_lower,
        qp.var_upper,
    )
    status = solver.solve()
    ok = status == piqp.PIQP_SOLVED
    x = np.asarray(solver.result.x, float) if ok else None
    return _Attempt(x, f"piqp: {status.name}", int(solver.result.info.iter))


def _clarabel(qp: QpData, warm_x: np.ndarray | None, time_left_s: float) -> _Attempt:
    import clarabel
    import scipy.sparse as sp

    a = sp.csc_matrix(qp.a)
    eq = qp.equality_rows
    rows_hi = np.flatnonzero(np.isfinite(qp.row_upper[eq:])) + eq
    rows_lo = np.flatnonzero(np.isfinite(qp.row_lower[eq:])) + eq
    var_hi = np.flatnonzero(np.isfinite(qp.var_upper))
    var_lo = np.flatnonzero(np.isfinite(qp.var_lower))
    eye = sp.identity(qp.variables, format="csc")
    stacked = sp.vstack([a[:eq], a[rows_hi], -a[rows_lo], eye[var_hi], -eye[var_lo]], format="csc")
    b = np.concatenate(
        [
            qp.row_upper[:eq],
            qp.row_upper[rows_hi],
            -qp.row_lower[rows_lo],
            qp.var_upper[var_hi],
            -qp.var_lower[var_lo],
        ]
    )
    cones = [clarabel.NonnegativeConeT(stacked.shape[0] - eq)]
    if eq:
        cones.insert(0, clarabel.ZeroConeT(eq))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    if np.isfinite(time_left_s):
        settings.time_limit = max(time_left_s, 1e-6)
    solver = clarabel.DefaultSolver(
        sp.diags(qp.p_diag, format="csc"), qp.q, stacked, b, cones, settings
    )
    solution = solver.solve()
    status = str(solution.status)
    ok = status == "Solved"
    x = np.asarray(solution.x, float) if ok else None
    return _Attempt(x, f"clarabel: {status}", int(solution.iterations))


_SOLVERS = {"daqp": _daqp, "piqp": _piqp, "clarabel": _clarabel}
#: Condensed form, QP (R > 0) and linear programme (R = 0) alike: DAQP reaches the optimum of
#: the linear programme through proximal-point iterations run to ``_DAQP_ETA_PROX``.
DENSE_CHAIN = ("daqp", "piqp", "clarabel")
#: Sparse form: PIQP. Its time is its KKT factorisations (13-18 per solve), whose fill depends
#: on how the rooms couple: the rooms of a 4 x 8 block (party walls and floors join all 96) fill
#: the factor of N = 12 about 3x as densely per column as 32 uncoupled 3-room apartments of the
#: same size. On real instants of that block (R = 1 and the R = 0 programme) nothing tried was
#: faster at the same optimum: PIQP's other KKT solvers (condensed variants the same,
#: ``sparse_multistage`` ~100x slower: with 4 lags the stages overlap), variables ordered by
#: step, the neighbour mean as extra variables (~1.7x slower), Clarabel (~8x slower), OSQP with
#: polishing (no faster, no polished optimum for R = 0), HiGHS simplex and interior point on
#: R = 0 (no faster), and DAQP on the condensed form, kept matrices and active set (~4x slower).
SPARSE_CHAIN = ("piqp", "clarabel")


def solve_qp(
    qp: QpData,
    chain: tuple[str, ...],
    *,
    warm_x: np.ndarray | None = None,
    deadline_s: float = np.inf,
) -> QpResult:
    """Run the solvers of ``chain`` on ``qp`` until one returns a feasible optimum.

    Parameters
    ----------
    qp : QpData
    chain : tuple of str
        Solver names, tried in order (DAQP is dense: a sparse ``qp.a`` is converted).
    warm_x : (n,) array, optional
        Starting point for the solvers that take one (DAQP: its active set).
    deadline_s : float
        ``time.perf_counter()`` value after which no attempt starts.

    Returns
    -------
    QpResult
    """
    texts: list[str] = []
    iterations = 0
    for name in chain:
        left = deadline_s - time.perf_counter()
        if left <= 0:
            texts.append("time limit reached")
            return QpResult(None, "", "; ".join(texts), iterations, True)
        try:
            attempt = _SOLVERS[name](qp, warm_x, left)
        except (ValueError, ArithmeticError, RuntimeError) as error:
            attempt = _Attempt(None, f"{name}: raised {type(error).__name__}: {error}", 0)
        iterations += attempt.iterations
        text = attempt.text
        if attempt.x is not None:
            x = attempt.x
            if x.shape == (qp.variables,) and np.isfinite(x).all():
                violation = _violation(qp, x)
                if violation <= FEASIBILITY_TOL:
                    texts.append(text)
                    return QpResult(x, name, "; ".join(texts), iterations, False)
                text += f" (rejected: violates a constraint by {violation:.1e})"
            else:
                text += " (rejected: non-finite point)"
        texts.append(text)
    return QpResult(None, "", "; ".join(texts), iterations, False)


class MpcQpSolver:
    """The MPC solver of affine predictions: form and solver chosen by the problem.

    Parameters
    ----------
    horizon, rooms : int
        N and R.
    weights : MpcWeights
        Default cost weights (a problem's own weights take precedence).
    time_limit_s : float or None
        Wall-time limit of one solve (all attempts), s; None for none.
    dense_max_duties : int
        Largest N·R of a recursion that is condensed and solved densely.
    """

    solver_name = "auto"

    def __init__(
        self,
        horizon: int,
        rooms: int,
        weights: MpcWeights,
        *,
        time_limit_s: float | None = None,
        dense_max_duties: int = DENSE_MAX_DUTIES,
    ) -> None:
        check_solver_arguments(horizon, rooms, weights, time_limit_s)
        self.horizon = int(horizon)
        self.rooms = int(rooms)
        self.weights = weights
        self.time_limit_s = time_limit_s
        self.dense_max_duties = int(dense_max_duties)
        self._last_x: np.ndarray | None = None
        self._form: CondensedForm | None = None
        self._gain_key: tuple | None = None
        self._gain_c: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the previous solution and active set (the next solve starts cold)."""
        self._last_x = None
        if self._form is not None:
            self._form.workspace.clear()

    def build(
        self, prediction: AffinePrediction | RecursivePrediction, problem: MpcProblem
    ) -> tuple[QpData, tuple[str, ...], AffinePrediction | RecursivePrediction]:
        """The QP, the solver chain and the prediction the plan is evaluated with."""
        weights = resolve_weights(problem, self.weights)
        if isinstance(prediction, RecursivePrediction):
            if self.horizon * self.rooms > self.dense_max_duties:
                return sparse_qp(prediction, problem, weights), SPARSE_CHAIN, prediction
            prediction = self._condensed(prediction)
        if not isinstance(prediction, AffinePrediction):
            raise ValueError(f"cannot solve a {type(prediction).__name__}")
        nr = self.horizon * self.rooms
        gain = prediction.gain_c.reshape(nr, nr)
        form = self._form
        if form is None or not form.matches(gain, weights, problem.duty_max):
            form = self._form = CondensedForm(gain, self.rooms, weights, problem.duty_max)
        return form.qp(prediction.offset_c, problem), DENSE_CHAIN, prediction

    def _condensed(self, prediction: RecursivePrediction) -> AffinePrediction:
        """The recursion condensed; its gain is computed once per model coefficients (the
        free response is all that changes between instants)."""
        key = prediction.structure_key()
        if key != self._gain_key:
            self._gain_c = prediction.to_affine().gain_c
            self._gain_key = key
        return AffinePrediction(offset_c=prediction.free_c, gain_c=self._gain_c)

    def solve(
        self,
        prediction: AffinePrediction | RecursivePrediction,
        problem: MpcProblem,
        warm_start: bool = True,
    ) -> MpcSolution:
        """Solve one MPC step (see the module documentation).

        Parameters
        ----------
        prediction : AffinePrediction or RecursivePrediction
            For (N, R); an affine one must be causal (``gain_c[k, :, j, :] == 0``, j > k).
        problem : MpcProblem
            Bounds (N, R) °C, ``duty_max`` (R,), optional weights.
        warm_start : bool
            Start DAQP from the previous plan shifted one step.

        Returns
        -------
        MpcSolution
            ``solve_time_s`` covers building the QP and every attempt.
        """
        start = time.perf_counter()
        n, r = self.horizon, self.rooms
        self._check(prediction, problem)
        weights = resolve_weights(problem, self.weights)
        qp, chain, evaluated = self.build(prediction, problem)
        if not warm_start and isinstance(qp.workspace, dict):
            qp.workspace.clear()
        warm = None
        if warm_start and self._last_x is not None and self._last_x.size == qp.variables:
            warm = _shift_blocks(self._last_x, n, r)
        limit = self.time_limit_s if self.time_limit_s is not None else np.inf
        result = solve_qp(qp, chain, warm_x=warm, deadline_s=start + limit)
        x, text = result.x, result.text
        elapsed = time.perf_counter() - start
        if x is not None and elapsed > limit:
            status, text = STATUS_TIME_LIMIT, f"{text}; plan came after the time limit"
        elif x is not None:
            status = STATUS_OPTIMAL
        else:
            status = STATUS_TIME_LIMIT if result.timed_out else STATUS_FAILED
        plan = None
        if status == STATUS_OPTIMAL:
            self._last_x = x.copy()
            plan = x[qp.duty]
        else:
            self.reset()
        return plan_solution(
            plan,
            evaluated.temperatures,
            problem,
            weights,
            status=status,
            status_text=text,
            iterations=result.iterations,
            solve_time_s=elapsed,
            solver=result.solver or ",".join(chain),
        )

    def _check(
        self, prediction: AffinePrediction | RecursivePrediction, problem: MpcProblem
    ) -> None:
        n, r = self.horizon, self.rooms
        check_solve_shapes(prediction, problem, n, r)
        if isinstance(prediction, RecursivePrediction):
            if not prediction.is_finite():
                raise ValueError("prediction contains non-finite values")
            return
        gain = prediction.gain_c
        if not (np.isfinite(gain).all() and np.isfinite(prediction.offset_c).all()):
            raise ValueError("prediction contains non-finite values")
        steps = np.arange(n)
        if np.any(gain.transpose(0, 2, 1, 3)[steps[:, None] < steps[None, :]] != 0):
            raise ValueError("prediction is not causal: gain_c[k, :, j, :] != 0 for some j > k")


def _shift_blocks(x: np.ndarray, n: int, r: int) -> np.ndarray:
    """Shift every (N, R) block of a stacked solution one step forward (last step repeated)."""
    blocks = x.reshape(-1, n, r)
    shifted = np.concatenate([blocks[:, 1:], blocks[:, -1:]], axis=1)
    return shifted.reshape(-1)
