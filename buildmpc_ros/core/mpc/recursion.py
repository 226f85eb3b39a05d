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

import numpy as np
import scipy.sparse as sp

from buildmpc_ros.core.mpc.problem import MpcProblem
from buildmpc_ros.core.types import AffinePrediction

__all__ = ["RecursivePrediction", "random_recursion_problem"]


@dataclass
class RecursivePrediction:
    """Predicted temperatures as a linear recursion in the planned duty cycles.

    Attributes
    ----------
    free_c : (N, R) array, °C
        Temperatures at the end of each step with every planned duty zero.
    state_gain : list of L sparse (R, R) matrices, K per K
        ``A_l``, l = 1..L: effect of the deviation ``l`` steps earlier.
    input_gain : (M, R) array, K per unit duty
        ``b_l``, l = 0..M-1: effect of a room's own duty ``l`` steps earlier (``l = 0``: the
        step that ends at the predicted instant).
    """

    free_c: np.ndarray
    state_gain: list[sp.csr_matrix]
    input_gain: np.ndarray

    def __post_init__(self) -> None:
        self.free_c = np.asarray(self.free_c, dtype=float)
        if self.free_c.ndim != 2:
            raise ValueError(f"free_c must be (N, R), got shape {self.free_c.shape}")
        r = self.free_c.shape[1]
        self.state_gain = [sp.csr_matrix(a, dtype=float) for a in self.state_gain]
        for a in self.state_gain:
            if a.shape != (r, r):
                raise ValueError(f"state_gain matrices must be ({r}, {r}), got {a.shape}")
        self.input_gain = np.atleast_2d(np.asarray(self.input_gain, dtype=float))
        if self.input_gain.ndim != 2 or self.input_gain.shape[1] != r:
            raise ValueError(f"input_gain must be (M, {r}), got {self.input_gain.shape}")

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
            np.all(np.isfinite(self.free_c))
            and np.all(np.isfinite(self.input_gain))
            and all(np.all(np.isfinite(a.data)) for a in self.state_gain)
        )

    def temperatures(self, duty: np.ndarray) -> np.ndarray:
        """Run the recursion for ``duty`` (N, R); returns (N, R) °C."""
        duty = np.asarray(duty, dtype=float)
        if duty.shape != self.free_c.shape:
            raise ValueError(f"duty must have shape {self.free_c.shape}, got {duty.shape}")
        n = self.horizon
        z = np.zeros_like(self.free_c)
        for j in range(n):
            value = np.zeros(self.rooms)
            for lag, a in enumerate(self.state_gain, start=1):
                if j - lag >= 0:
                    value += a @ z[j - lag]
            for lag, b in enumerate(self.input_gain):
                if j - lag >= 0:
                    value += b * duty[j - lag]
            z[j] = value
        return self.free_c + z

    def to_affine(self) -> AffinePrediction:
        """Condense into the dense (N, R, N, R) gain (cost O(N² R² · L), for small problems)."""
        n, r = self.horizon, self.rooms
        dense = [a.toarray() for a in self.state_gain]
        # sens[j] = d z[j] / d u, (R, N, R)
        sens = np.zeros((n, r, n, r))
        rooms = np.arange(r)
        for j in range(n):
            value = sens[j]
            for lag, a in enumerate(dense, start=1):
                if j - lag >= 0:
                    value += np.tensordot(a, sens[j - lag], axes=(1, 0))
            for lag, b in enumerate(self.input_gain):
                if j - lag >= 0:
                    value[rooms, j - lag, rooms] += b
        return AffinePrediction(offset_c=self.free_c.copy(), gain_c=sens)


def random_recursion_problem(
    rng: np.random.Generator,
    horizon: int,
    rooms: int,
    *,
    lags: int = 4,
    neighbours: int = 2,
    input_weight: float = 1.0,
) -> tuple[RecursivePrediction, MpcProblem]:
    """A random multi-room ARMAX-like heating problem, for tests and the scaling benchmark.

    The rooms sit in a row, each touching ``neighbours`` others (half on each side); each has
    ``lags`` own and neighbour lags (own AR sum 0.6..0.85, neighbour sum 0.1 · its own, so the
    recursion is stable) and duty gains over the same lags that heat it by 1..3 K per step at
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
        Neighbours per room (fewer at the ends of the row).
    input_weight : float
        R of the paper (0: a linear programme); the problem carries it with λ = 100.

    Returns
    -------
    RecursivePrediction, MpcProblem
    """
    from buildmpc_ros.core.mpc.problem import MpcWeights

    n, r = int(horizon), int(rooms)
    if n < 1 or r < 1 or lags < 1 or neighbours < 0:
        raise ValueError(f"need horizon, rooms, lags >= 1 and neighbours >= 0, got {n, r, lags}")
    own = rng.dirichlet(np.full(lags, 2.0), r) * rng.uniform(0.6, 0.85, r)[:, None]
    offsets = [d for k in range(1, neighbours // 2 + 1) for d in (-k, k)]
    if neighbours % 2:
        offsets.append(neighbours // 2 + 1)
    state = []
    for lag in range(lags):
        rows, cols, vals = [np.arange(r)], [np.arange(r)], [own[:, lag]]
        for d in offsets:
            i = np.arange(max(0, -d), min(r, r - d))
            rows.append(i)
            cols.append(i + d)
            vals.append(0.1 * own[i, lag] / max(len(offsets), 1))
        state.append(
            sp.csr_matrix(
                (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), (r, r)
            )
        )
    memory = 1.0 - own.sum(axis=1)  # steady-state gain of a unit input
    steady_k = rng.uniform(1.0, 3.0, r)
    split = rng.dirichlet(np.full(lags, 2.0), r)
    input_gain = (split * (steady_k * memory)[:, None]).T
    start = rng.uniform(19.5, 22.0, r)
    drift = rng.uniform(0.05, 0.3, r)
    free = start[None, :] - drift[None, :] * np.arange(1, n + 1)[:, None]
    prediction = RecursivePrediction(free_c=free, state_gain=state, input_gain=input_gain)
    problem = MpcProblem(
        lower_c=np.full((n, r), 21.0),
        upper_c=np.full((n, r), 23.0),
        weights=MpcWeights(float(input_weight), 100.0),
    )
    return prediction, problem
