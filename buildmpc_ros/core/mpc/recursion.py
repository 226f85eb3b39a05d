"""Predictions that keep the model's recursion, so the QP can stay sparse.

An ARMAX model predicts each room from a few of its own lags, its neighbours' lags and its own
inputs. Written as deviations ``z = y - free_c`` from the free response (all planned duties
zero), that prediction is the recursion

    z[j] = sum_{l=1..L} A_l z[j - l] + sum_{l=0..M-1} b_l * u[j - l],    z[j < 0] = 0,

with ``A_l`` (R, R) sparse (a room's own lag on the diagonal, its neighbours off it) and
``b_l`` (R,) the gain of a room's own duty ``l`` steps back. The condensed gain of
:class:`~buildmpc_ros.core.types.AffinePrediction` has N(N+1)/2 · R² entries; the recursion has
O(N · R · (terms per room)), so the QP written from it (temperatures as variables, the
recursion as equality rows) grows linearly with N·R. :meth:`RecursivePrediction.to_affine`
condenses it when the dense form is the faster one (small problems).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # scipy is imported where sparse matrices are built: small problems need none
    import scipy.sparse as sp

import numpy as np

from buildmpc_ros.core.mpc.problem import MpcProblem
from buildmpc_ros.core.types import AffinePrediction

__all__ = ["RecursivePrediction", "random_recursion_problem"]


@dataclass
class RecursivePrediction:
    """Predicted temperatures as a linear recursion in the planned duty cycles.

    ``z[j] = sum_{l=1..L} (own_l * z[j-l] + neighbour_l * (W @ z[j-l]))
    + sum_{l=0..M-1} input_l * u[j-l]``, ``z[j < 0] = 0``, temperature ``free_c + z``: the
    ARMAX structure (a room's own lags, the mean of its neighbours, its own inputs), with
    ``A_l = diag(own_l) + diag(neighbour_l) W``.

    Attributes
    ----------
    free_c : (N, R) array, °C
        Temperatures at the end of each step with every planned duty zero.
    own_gain : (L, R) array, K per K
        Effect of a room's own deviation ``l = 1..L`` steps earlier.
    neighbour_gain : (L, R) array, K per K
        Effect of the neighbour mean ``W z`` ``l`` steps earlier.
    neighbours : (R, R) sparse matrix or array
        ``W``: row i averages room i's neighbours (zero row: none).
    input_gain : (M, R) array, K per unit duty
        Effect of a room's own duty ``l = 0..M-1`` steps earlier (``l = 0``: the step that
        ends at the predicted instant).
    """

    free_c: np.ndarray
    own_gain: np.ndarray
    neighbour_gain: np.ndarray
    neighbours: sp.csr_matrix | np.ndarray
    input_gain: np.ndarray

    def __post_init__(self) -> None:
        self.free_c = np.asarray(self.free_c, dtype=float)
        if self.free_c.ndim != 2:
            raise ValueError(f"free_c must be (N, R), got shape {self.free_c.shape}")
        r = self.free_c.shape[1]
        self.own_gain = np.atleast_2d(np.asarray(self.own_gain, dtype=float))
        self.neighbour_gain = np.atleast_2d(np.asarray(self.neighbour_gain, dtype=float))
        self.input_gain = np.atleast_2d(np.asarray(self.input_gain, dtype=float))
        if self.own_gain.shape[1:] != (r,) or self.neighbour_gain.shape != self.own_gain.shape:
            raise ValueError(
                f"own_gain and neighbour_gain must be (L, {r}), got {self.own_gain.shape}, "
                f"{self.neighbour_gain.shape}"
            )
        if self.input_gain.shape[1:] != (r,):
            raise ValueError(f"input_gain must be (M, {r}), got {self.input_gain.shape}")
        if not _is_sparse(self.neighbours):  # small buildings: kept dense, cheaper
            self.neighbours = np.asarray(self.neighbours, dtype=float)
        if self.neighbours.shape != (r, r):
            raise ValueError(f"neighbours must be ({r}, {r}), got {self.neighbours.shape}")

    @property
    def horizon(self) -> int:
        return int(self.free_c.shape[0])

    @property
    def rooms(self) -> int:
        return int(self.free_c.shape[1])

    @property
    def offset_c(self) -> np.ndarray:
        """The free response, as ``AffinePrediction.offset_c``."""
        return self.free_c

    def is_finite(self) -> bool:
        return bool(
            np.isfinite(self.free_c).all()
            and np.isfinite(self.own_gain).all()
            and np.isfinite(self.neighbour_gain).all()
            and np.isfinite(self.input_gain).all()
            and np.isfinite(self._dense_or_data()).all()
        )

    def structure_key(self) -> tuple:
        """Everything but the free response, as bytes: equal keys give the same condensed gain
        (:meth:`to_affine`), so a solver can keep it between instants."""
        w = self.neighbours
        parts = [self.horizon, self.own_gain.shape, self.input_gain.shape]
        if _is_sparse(w):
            w = w.tocsr()
            parts += [w.indptr.tobytes(), w.indices.tobytes(), w.data.tobytes()]
        else:
            parts.append(w.tobytes())
        return (
            *parts,
            self.own_gain.tobytes(),
            self.neighbour_gain.tobytes(),
            self.input_gain.tobytes(),
        )

    def _dense_or_data(self) -> np.ndarray:
        return self.neighbours.data if _is_sparse(self.neighbours) else self.neighbours

    def state_matrices(self) -> list[sp.csr_matrix]:
        """``A_l`` (R, R), l = 1..L, sparse."""
        import scipy.sparse as sp

        w = sp.csr_matrix(self.neighbours)
        return [
            (sp.diags(own) + sp.diags(cross) @ w).tocsr()
            for own, cross in zip(self.own_gain, self.neighbour_gain, strict=True)
        ]

    def temperatures(self, duty: np.ndarray) -> np.ndarray:
        """Run the recursion for ``duty`` (N, R); returns (N, R) °C."""
        duty = np.asarray(duty, dtype=float)
        if duty.shape != self.free_c.shape:
            raise ValueError(f"duty must have shape {self.free_c.shape}, got {duty.shape}")
        n, r = self.free_c.shape
        z = np.zeros((n, r))
        mean = np.zeros((n, r))  # W z[j], kept for the later steps
        for j in range(n):
            value = np.zeros(r)
            for lag in range(1, min(j, self.own_gain.shape[0]) + 1):
                value += self.own_gain[lag - 1] * z[j - lag]
                value += self.neighbour_gain[lag - 1] * mean[j - lag]
            for lag in range(min(j + 1, self.input_gain.shape[0])):
                value += self.input_gain[lag] * duty[j - lag]
            z[j] = value
            mean[j] = self.neighbours @ value
        return self.free_c + z

    def impulse_responses(self) -> np.ndarray:
        """(N, R, R): ``[d][i, m]`` = deviation of room i ``d`` steps after a unit duty of
        room m (the recursion is time invariant, so that is all of the condensed gain)."""
        n, r = self.free_c.shape
        w = self.neighbours.toarray() if _is_sparse(self.neighbours) else self.neighbours
        state = [
            np.diag(own) + cross[:, None] * w
            for own, cross in zip(self.own_gain, self.neighbour_gain, strict=True)
        ]
        response = np.zeros((n, r, r))
        for d in range(n):
            value = response[d]
            for lag in range(1, min(d, len(state)) + 1):
                value += state[lag - 1] @ response[d - lag]
            if d < self.input_gain.shape[0]:
                value[np.arange(r), np.arange(r)] += self.input_gain[d]
        return response

    def to_affine(self) -> AffinePrediction:
        """Condense into the dense (N, R, N, R) gain (for small problems: N² R² entries)."""
        n = self.horizon
        response = self.impulse_responses()
        delay = np.arange(n)[:, None] - np.arange(n)[None, :]  # k - j
        gain = response[np.maximum(delay, 0)] * (delay >= 0)[:, :, None, None]  # (k, j, i, m)
        return AffinePrediction(offset_c=self.free_c.copy(), gain_c=gain.transpose(0, 2, 1, 3))


def _is_sparse(matrix: object) -> bool:
    return hasattr(matrix, "tocsr")


def random_recursion_problem(
    rng: np.random.Generator,
    horizon: int,
    rooms: int,
    *,
    lags: int = 4,
    neighbours: int = 2,
    group: int | None = None,
    input_weight: float = 1.0,
) -> tuple[RecursivePrediction, MpcProblem]:
    """A random multi-room ARMAX-like heating problem, for tests and the scaling benchmark.

    The rooms sit in a row, each touching ``neighbours`` others (half on each side); each has
    ``lags`` own and neighbour-mean lags (own AR sum 0.6..0.85, neighbour sum 0.1 · its own,
    so the recursion is stable) and duty gains over the same lags that heat it by 1..3 K per step at
    full duty in steady state. The free response drifts from 19.5..22 °C towards a cold
    ambient, and the comfort band is 21..23 °C, so the optimum mixes active and inactive duty
    bounds and comfort rows.

    Parameters
    ----------
    rng : numpy.random.Generator
    horizon, rooms : int
        N and R.
    lags : int
        L, lags of the temperatures and the inputs (the paper's δ + 1).
    neighbours : int
        Neighbours per room (fewer at the ends of the row); 0 gives independent rooms.
    group : int, optional
        Rooms per apartment: rooms touch only within consecutive groups of this size (a
        building of repeated apartments); None: one row through the whole building.
    input_weight : float
        R of the paper (0: a linear programme); the problem carries it with λ = 100.

    Returns
    -------
    RecursivePrediction, MpcProblem
    """
    import scipy.sparse as sp

    from buildmpc_ros.core.mpc.problem import MpcWeights

    n, r = int(horizon), int(rooms)
    if n < 1 or r < 1 or lags < 1 or neighbours < 0:
        raise ValueError(f"need horizon, rooms, lags >= 1 and neighbours >= 0, got {n, r, lags}")
    own = rng.dirichlet(np.full(lags, 2.0), r) * rng.uniform(0.6, 0.85, r)[:, None]
    offsets = [d for k in range(1, neighbours // 2 + 1) for d in (-k, k)]
    if neighbours % 2:
        offsets.append(neighbours // 2 + 1)
    rows, cols = [], []
    for d in offsets:
        i = np.arange(max(0, -d), min(r, r - d))
        rows.append(i)
        cols.append(i + d)
    rows_all = np.concatenate(rows) if rows else np.zeros(0, int)
    cols_all = np.concatenate(cols) if cols else np.zeros(0, int)
    if group is not None:
        if group < 1:
            raise ValueError(f"group must be >= 1, got {group}")
        same = rows_all // group == cols_all // group
        rows_all, cols_all = rows_all[same], cols_all[same]
    adjacency = sp.csr_matrix((np.ones(rows_all.size), (rows_all, cols_all)), (r, r))
    count = np.asarray(adjacency.sum(axis=1)).ravel()
    mean = sp.diags(np.where(count > 0, 1.0 / np.maximum(count, 1), 0.0)) @ adjacency
    memory = 1.0 - 1.1 * own.sum(axis=1)  # steady-state gain of a unit input
    steady_k = rng.uniform(1.0, 3.0, r)
    split = rng.dirichlet(np.full(lags, 2.0), r)
    input_gain = (split * (steady_k * memory)[:, None]).T
    start = rng.uniform(19.5, 22.0, r)
    drift = rng.uniform(0.05, 0.3, r)
    free = start[None, :] - drift[None, :] * np.arange(1, n + 1)[:, None]
    prediction = RecursivePrediction(
        free_c=free,
        own_gain=own.T,
        neighbour_gain=0.1 * own.T,
        neighbours=mean.tocsr(),
        input_gain=input_gain,
    )
    problem = MpcProblem(
        lower_c=np.full((n, r), 21.0),
        upper_c=np.full((n, r), 23.0),
        weights=MpcWeights(float(input_weight), 100.0),
    )
    return prediction, problem
