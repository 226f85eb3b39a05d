"""The MPC problem as a QP, in sparse (recursion) and condensed (dense gain) form.

Both forms share the scaling of :mod:`.qp`: the cost is divided by ``lambda`` (one kelvin of
violation per step costs 1, duties and slacks are of one order), and temperatures are written
as deviations ``z = y - offset`` from the free response, so rows compare a few kelvin with a
few kelvin, never ~20 °C with ~20 °C.

Sparse form, from a :class:`~.recursion.RecursivePrediction`, variables ``x = [u, z, eps]``
(each N·R, row-major over (step k, room i))::

    minimise    (1/lambda) sum R u^2 + sum eps
    subject to  z[j] - sum_l A_l z[j-l] - sum_l b_l u[j-l] = 0      (N·R rows, the model)
                z + eps >= lower - offset,  z - eps <= upper - offset
                0 <= u <= duty_max,  eps >= 0

Its non-zeros grow as N·R times the terms per room. Condensed form, from an
:class:`~buildmpc_ros.core.types.AffinePrediction`, variables ``x = [u, eps]``: the same
problem with ``z = G u`` substituted (no equality rows, a dense G below its diagonal).

Both come as a :class:`QpData` ``min 1/2 x'Px + q'x, row_lower <= A x <= row_upper,
var_lower <= x <= var_upper`` that every solver adapter of :mod:`.solvers` reads.

Between two control instants of the same model only the free response changes, so only the
bounds of the condensed QP do: :class:`CondensedForm` keeps its matrices (and the solver's
workspace) and writes the bounds of each instant into them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # scipy is imported where sparse matrices are built: small problems need none
    import scipy.sparse as sp

import numpy as np

from buildmpc_ros.core.mpc.problem import MpcProblem, MpcWeights
from buildmpc_ros.core.mpc.recursion import RecursivePrediction
from buildmpc_ros.core.types import AffinePrediction

__all__ = ["CondensedForm", "QpData", "condensed_qp", "sparse_qp"]


@dataclass
class QpData:
    """``min 1/2 x'Px + q'x  s.t.  row_lower <= A x <= row_upper, var_lower <= x <= var_upper``.

    Attributes
    ----------
    p_diag : (n,) array
        The (diagonal) Hessian P.
    q : (n,) array
    a : (m, n) sparse CSC matrix or dense array
    row_lower, row_upper : (m,) arrays (``-inf`` / ``inf`` for none; equal for equality rows)
    var_lower, var_upper : (n,) arrays
    duty : slice
        Where the N·R duties sit in x (row-major over (step, room)).
    equality_rows : int
        The first rows that are equalities (the model's recursion; 0 in condensed form).
    workspace : object, optional
        Solver state shared by the QPs of one :class:`CondensedForm` (same P and A, other
        bounds), so that a solver can update its bounds instead of setting up anew.
    """

    p_diag: np.ndarray
    q: np.ndarray
    a: sp.csc_matrix | np.ndarray
    row_lower: np.ndarray
    row_upper: np.ndarray
    var_lower: np.ndarray
    var_upper: np.ndarray
    duty: slice
    equality_rows: int
    workspace: Any = None

    @property
    def variables(self) -> int:
        return int(self.q.size)

    @property
    def is_lp(self) -> bool:
        return not np.any(self.p_diag)

    def objective(self, x: np.ndarray) -> float:
        """The scaled objective ``1/2 x'Px + q'x``."""
        return float(0.5 * np.dot(self.p_diag * x, x) + np.dot(self.q, x))


def _cost(n: int, r: int, weights: MpcWeights, blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal P and q of ``[u, (z,) eps]``: ``(1/lambda) sum R u^2 + sum eps``."""
    nr = n * r
    p = np.zeros(blocks * nr)
    p[:nr] = np.tile(2.0 * weights.input_weight_per_room(r), n) / weights.slack_weight
    q = np.zeros(blocks * nr)
    q[-nr:] = 1.0
    return p, q


def _variable_bounds(n: int, duty_max: np.ndarray, blocks: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of ``[u, (z,) eps]``: ``0 <= u <= duty_max``, ``eps >= 0``."""
    nr = n * duty_max.size
    lower = np.full(blocks * nr, -np.inf)
    upper = np.full(blocks * nr, np.inf)
    lower[:nr] = 0.0
    upper[:nr] = np.tile(duty_max, n)
    lower[-nr:] = 0.0
    return lower, upper


def sparse_qp(prediction: RecursivePrediction, problem: MpcProblem, weights: MpcWeights) -> QpData:
    """The sparse QP of the module documentation (``3 N·R`` variables)."""
    import scipy.sparse as sp

    n, r = prediction.horizon, prediction.rooms
    nr = n * r
    # The rows are written as (row, column, value) triplets straight from the recursion
    # (duplicates add up), one vectorised block per lag: no sparse matrix algebra.
    w = sp.coo_matrix(prediction.neighbours)
    rooms = np.arange(r)
    index = np.arange(nr)
    z, eps = nr + index, 2 * nr + index  # columns of the temperatures and slacks
    one = np.ones(nr)
    # z[j] = ...; z + eps >= lower - offset; z - eps <= upper - offset
    rows = [index, nr + index, nr + index, 2 * nr + index, 2 * nr + index]
    cols = [z, z, eps, z, eps]
    values = [one, one, one, one, -one]
    for lag, (own, cross) in enumerate(
        zip(prediction.own_gain, prediction.neighbour_gain, strict=True), start=1
    ):
        steps = np.arange(lag, n)[:, None] * r  # row offsets of the steps j >= lag
        rows += [(steps + rooms).ravel(), (steps + w.row).ravel()]
        cols += [(nr + steps - lag * r + rooms).ravel(), (nr + steps - lag * r + w.col).ravel()]
        values += [np.tile(-own, max(n - lag, 0)), np.tile(-cross[w.row] * w.data, max(n - lag, 0))]
    for lag, gain in enumerate(prediction.input_gain):
        steps = np.arange(lag, n)[:, None] * r
        rows.append((steps + rooms).ravel())
        cols.append((steps - lag * r + rooms).ravel())
        values.append(np.tile(-gain, max(n - lag, 0)))
    values_all = np.concatenate(values)
    # A lag a model does not use (its coefficients zero, as the fitted ARMAX of a block has
    # for most lags) must not enter the pattern: the explicit zeros were half the non-zeros of
    # a 96-room block and every interior-point iteration factorises that pattern.
    kept = values_all != 0.0
    a = sp.csc_matrix(
        (values_all[kept], (np.concatenate(rows)[kept], np.concatenate(cols)[kept])),
        shape=(3 * nr, 3 * nr),
    )
    a.eliminate_zeros()  # duplicates that cancel
    offset = prediction.free_c.ravel()
    row_lower = np.concatenate(
        [np.zeros(nr), problem.lower_c.ravel() - offset, np.full(nr, -np.inf)]
    )
    row_upper = np.concatenate(
        [np.zeros(nr), np.full(nr, np.inf), problem.upper_c.ravel() - offset]
    )
    p, q = _cost(n, r, weights, 3)
    var_lower, var_upper = _variable_bounds(n, problem.duty_max, 3)
    return QpData(p, q, a, row_lower, row_upper, var_lower, var_upper, slice(0, nr), nr)


def condensed_qp(prediction: AffinePrediction, problem: MpcProblem, weights: MpcWeights) -> QpData:
    """The condensed QP of the module documentation (``2 N·R`` variables, dense A)."""
    gain = prediction.gain_c.reshape(prediction.horizon * prediction.rooms, -1)
    form = CondensedForm(gain, prediction.rooms, weights, problem.duty_max)
    return form.qp(prediction.offset_c, problem)


class CondensedForm:
    """The matrices of the condensed QP of one gain, weights and ``duty_max``.

    Parameters
    ----------
    gain : (N·R, N·R) array, K per unit duty
        ``gain_c`` of an :class:`~buildmpc_ros.core.types.AffinePrediction`, reshaped
        (row-major over (step, room) on both sides).
    rooms : int
    weights : MpcWeights
    duty_max : (R,) array

    Attributes
    ----------
    gain, a, p_diag, q : arrays
        G, the rows ``[[G, I], [G, -I]]`` and the cost of ``[u, eps]``.
    workspace : dict
        Handed to every :class:`QpData` of this form (see :attr:`QpData.workspace`).
    """

    def __init__(
        self, gain: np.ndarray, rooms: int, weights: MpcWeights, duty_max: np.ndarray
    ) -> None:
        nr = gain.shape[0]
        n = nr // rooms
        self.gain = gain
        self.rooms = rooms
        self.weights = weights
        self.duty_max = np.array(duty_max, dtype=float)
        eye = np.eye(nr)
        self.a = np.ascontiguousarray(np.block([[gain, eye], [gain, -eye]]))
        self.p_diag, self.q = _cost(n, rooms, weights, 2)
        self._var_lower, self._var_upper = _variable_bounds(n, self.duty_max, 2)
        # The largest temperature change any duties in [0, duty_max] can make, K.
        self._reach = np.abs(gain) @ np.tile(self.duty_max, n)
        self.workspace: dict[str, Any] = {}

    def matches(self, gain: np.ndarray, weights: MpcWeights, duty_max: np.ndarray) -> bool:
        """Whether this form is the one of ``gain``, ``weights`` and ``duty_max``."""
        return (
            weights == self.weights
            and np.array_equal(duty_max, self.duty_max)
            and (gain is self.gain or np.array_equal(gain, self.gain))
        )

    def qp(self, offset_c: np.ndarray, problem: MpcProblem) -> QpData:
        """The QP of one instant: free response ``offset_c`` (N, R) °C and the comfort bounds."""
        nr = self.gain.shape[0]
        offset = np.ravel(offset_c)
        low = problem.lower_c.ravel() - offset
        high = problem.upper_c.ravel() - offset
        row_lower = np.concatenate([low, np.full(nr, -np.inf)])
        row_upper = np.concatenate([np.full(nr, np.inf), high])
        var_upper = self._var_upper.copy()
        # An upper bound on each slack that no optimum reaches (its violation at the worst
        # duties): it changes no solution, and keeps every variable of the LP (R = 0) bounded,
        # on which DAQP's proximal iterations otherwise stopped as "unbounded" once in ~100
        # problems.
        worst = np.maximum(
            np.where(np.isfinite(low), low, 0.0), -np.where(np.isfinite(high), high, 0.0)
        )
        var_upper[nr:] = np.maximum(worst, 0.0) + self._reach + 1.0
        return QpData(
            self.p_diag,
            self.q,
            self.a,
            row_lower,
            row_upper,
            self._var_lower,
            var_upper,
            slice(0, nr),
            0,
            self.workspace,
        )
