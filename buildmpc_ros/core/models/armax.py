"""Physics-informed ARMAX model (the paper's eq. "ARX2").

For every room i, one linear regression

    y_{k+1} = Θ_i [y_k..y_{k-δ}, n_k..n_{k-δ}, a_k..a_{k-δ}, I_{vert,1..τ; k..k-δ}, u_k..u_{k-δ}]

with ``y`` the room temperature (°C), ``n`` the mean temperature of its measured neighbours
(°C; the block is left out for a room without neighbours, whose DoF count drops by δ+1), ``a``
the ambient temperature (°C), ``I_vert,p`` the one-hot split of the vertical irradiance into τ
periods of the day (kW/m², see :func:`~buildmpc_ros.core.models.features.one_hot_solar`) and
``u`` the actuator input (kWh for ``actuator="energy"``, see
:class:`~buildmpc_ros.core.models.features.ActuatorEncoder`). Lag 0 of a disturbance or input
is its mean over the step ``[t_k, t_{k+1})`` (see the alignment in :mod:`.features`). That is
``(δ+1)(4+τ)`` degrees of freedom per room, 52 for the paper's δ = 3, τ = 9.

There is **no intercept**: the physics (heat flows between temperatures, solar and actuator
gains) has no constant term, and a free constant would soak up unmodelled offsets (occupancy)
at the price of the physical meaning of the other coefficients.

Fitting (``fit_method``):

- ``"nnls"`` (default): non-negative least squares (``scipy.optimize.nnls``), the paper's
  positivity constraint; with collinear or constant columns it still returns a solution
  (zero coefficients for columns that never vary away from zero);
- ``"lstsq"``: ordinary least squares without positivity (the comparison of the paper); with a
  rank-deficient design it returns the minimum-norm solution (``numpy.linalg.lstsq``);
- ``"lasso"``: ``sklearn.linear_model.Lasso(positive=True)`` with penalty ``alpha`` on columns
  scaled to unit root mean square (so the penalty does not depend on the units), for small
  data sets.

``stable=True`` (beyond the paper) constrains the autoregressive coefficients (own and
neighbour temperature lags) to be non-negative with ``sum <= 1 - stability_margin`` per room.
For a non-negative delay system ``y_{k+1} = sum_l A_l y_{k-l}`` the spectral radius of the
recursion is below one when every row sum of ``sum_l A_l`` is, so the joint prediction of all
rooms is stable (and so is each room's AR polynomial). The constrained problem is a convex QP
solved with OSQP (polished); when the unconstrained fit already satisfies the constraint it
is kept as is.

Prediction is the recursion of the regression over the horizon with the predicted
temperatures (own and neighbours) fed back; it is linear in the duty cycles, and
:meth:`ArmaxModel.affine` returns that map exactly.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from buildmpc_ros.core.models.base import (
    DynamicsModel,
    FitReport,
    require_array,
    require_int,
)
from buildmpc_ros.core.models.features import (
    Timeline,
    data_timelines,
    neighbour_matrix,
    one_hot_solar,
    window_starts,
)
from buildmpc_ros.core.mpc.recursion import RecursivePrediction
from buildmpc_ros.core.types import AffinePrediction, Dataset, Forecast

FIT_METHODS = ("nnls", "lstsq", "lasso")
SOLAR_SCALE = 1e-3
"""Solar inputs enter the regression in kW/m² (W/m² times this)."""
MAX_DELTA = 96
MAX_TAU = 96


class ArmaxModel(DynamicsModel):
    """Physics-informed ARMAX model, one regression per room.

    Parameters
    ----------
    room_names : list of str
    step_s : float
        Control step, s.
    delta : int
        Highest lag δ of every input (default 3).
    tau : int
        Number of one-hot solar periods τ (default 9).
    actuator : {"energy", "valve", "valve_supply"}
    fit_method : {"nnls", "lstsq", "lasso"}
    alpha : float
        Lasso penalty (``fit_method="lasso"``), on unit-RMS columns.
    stable : bool
        Constrain the autoregressive coefficients for a stable recursion (see module doc).
    stability_margin : float
        The AR coefficients of each room sum to at most ``1 - stability_margin``.
    """

    family = "armax"
    is_affine = True

    def __init__(
        self,
        room_names: list[str],
        step_s: float,
        *,
        delta: int = 3,
        tau: int = 9,
        actuator: str = "energy",
        fit_method: str = "nnls",
        alpha: float = 1e-4,
        stable: bool = False,
        stability_margin: float = 0.02,
    ) -> None:
        super().__init__(room_names, step_s, actuator)
        if isinstance(delta, bool) or int(delta) != delta or not 0 <= delta <= MAX_DELTA:
            raise ValueError(f"delta must be an integer in [0, {MAX_DELTA}], got {delta}")
        if isinstance(tau, bool) or int(tau) != tau or not 1 <= tau <= MAX_TAU:
            raise ValueError(f"tau must be an integer in [1, {MAX_TAU}], got {tau}")
        if fit_method not in FIT_METHODS:
            raise ValueError(f"fit_method must be one of {FIT_METHODS}, got {fit_method!r}")
        if not (math.isfinite(alpha) and alpha >= 0):
            raise ValueError(f"alpha must be >= 0, got {alpha}")
        if not (math.isfinite(stability_margin) and 0 < stability_margin < 1):
            raise ValueError(f"stability_margin must be in (0, 1), got {stability_margin}")
        self.delta = int(delta)
        self.tau = int(tau)
        self.fit_method = fit_method
        self.alpha = float(alpha)
        self.stable = bool(stable)
        self.stability_margin = float(stability_margin)
        self.theta = np.zeros((self.rooms, self.columns))
        self._p_open_report: dict[str, list[float]] = {}

    # ------------------------------------------------------------------ layout
    @property
    def lags_required(self) -> int:
        return self.delta + 1

    @property
    def columns(self) -> int:
        """Columns of the full layout, (δ+1)(4+τ)."""
        return (self.delta + 1) * (4 + self.tau)

    def feature_names(self) -> list[tuple[str, int]]:
        """(input name, lag) of every column of the full layout, in order."""
        lags = range(self.delta + 1)
        names = [("temperature_c", lag) for lag in lags]
        names += [("neighbour_c", lag) for lag in lags]
        names += [("ambient_c", lag) for lag in lags]
        names += [(f"solar_{p + 1}_kw_m2", lag) for lag in lags for p in range(self.tau)]
        names += [(self.encoder.unit, lag) for lag in lags]
        return names

    def _blocks(self) -> dict[str, slice]:
        d = self.delta + 1
        return {
            "temperature": slice(0, d),
            "neighbour": slice(d, 2 * d),
            "ambient": slice(2 * d, 3 * d),
            "solar": slice(3 * d, 3 * d + d * self.tau),
            "input": slice(3 * d + d * self.tau, self.columns),
        }

    def _used_columns(self, has_neighbour: bool) -> np.ndarray:
        used = np.ones(self.columns, dtype=bool)
        if not has_neighbour:
            used[self._blocks()["neighbour"]] = False
        return used

    @property
    def dof_per_room(self) -> dict[str, int]:
        """Fitted coefficients per room: (δ+1)(4+τ), δ+1 fewer without neighbours."""
        _, has = neighbour_matrix(self.room_names, self.neighbours)
        return {
            r: int(self._used_columns(bool(h)).sum())
            for r, h in zip(self.room_names, has, strict=True)
        }

    # ------------------------------------------------------------------ regression data
    def _full_design(self, timeline: Timeline, room: int) -> tuple[np.ndarray, np.ndarray]:
        """Full-layout regressors of the first horizon step, (B, columns), and targets (B,)."""
        p = self.delta
        lags = np.arange(p + 1)
        idx = p - lags  # instant -l and step -l sit at index P - l
        temps = timeline.temperature_c[:, idx, room]
        neighbours = timeline.neighbour_temperature_c[:, idx, room]
        ambient = timeline.ambient_c[:, idx]
        solar = self._solar(timeline)[:, idx, :].reshape(timeline.windows, -1)
        inputs = np.concatenate(
            [timeline.future_input[:, :1, room], timeline.past_input[:, ::-1, room]], axis=1
        )
        x = np.concatenate([temps, neighbours, ambient, solar, inputs], axis=1)
        return x, timeline.future_temperature_c[:, 0, room]

    def _solar(self, timeline: Timeline) -> np.ndarray:
        """(B, P+N, τ) one-hot vertical irradiance of every step, kW/m²."""
        flat = one_hot_solar(
            timeline.i_vert_w_m2.ravel(),
            timeline.mid_s.ravel(),
            self.tau,
            timeline.site.longitude_deg,
        )
        return flat.reshape(*timeline.i_vert_w_m2.shape, self.tau) * SOLAR_SCALE

    def design_matrix(
        self, data: Dataset, room: str
    ) -> tuple[np.ndarray, np.ndarray, list[tuple[str, int]]]:
        """The regression problem of one room.

        Rows whose lags cross a gap or contain NaN are dropped.

        Returns
        -------
        X : (M, p) array
            Regressors (model units, see :meth:`feature_names`); the neighbour block is absent
            for a room without neighbours.
        y : (M,) array
            Temperature at the end of each step, °C.
        names : list of (input name, lag), length p
        """
        timeline = self._prepare(data)
        return self._design(timeline, self.room_names.index(room))

    def _prepare(self, data: Dataset) -> Timeline:
        self._adopt_data(data)
        self._p_open_report = self.encoder.fit(data)
        starts = window_starts(data, self.delta, 1)
        return data_timelines(data, starts, self.delta, 1, self.encoder, self.site, self.neighbours)

    def _design(self, timeline: Timeline, room: int) -> tuple[np.ndarray, np.ndarray, list]:
        x, y = self._full_design(timeline, room)
        used = self._used_columns(bool(timeline.has_neighbours[room]))
        x = x[:, used]
        ok = np.all(np.isfinite(x), axis=1) & np.isfinite(y)
        names = [n for n, u in zip(self.feature_names(), used, strict=True) if u]
        return x[ok], y[ok], names

    # ------------------------------------------------------------------ fit
    def fit(self, data: Dataset) -> FitReport:
        """Fit one regression per room (see the module doc for the methods).

        Raises
        ------
        ValueError
            When a room has fewer valid rows (consecutive, finite lags) than coefficients + 1.
        """
        start = time.perf_counter()
        timeline = self._prepare(data)
        theta = np.zeros((self.rooms, self.columns))
        rows_used: dict[str, int] = {}
        rmse: dict[str, float] = {}
        sums: dict[str, float] = {}
        _, has = neighbour_matrix(self.room_names, self.neighbours)
        for i, room in enumerate(self.room_names):
            x, y, _ = self._design(timeline, i)
            p = x.shape[1]
            if x.shape[0] < p + 1:
                raise ValueError(
                    f"need at least {p + 1} rows of consecutive, finite data for room {room!r} "
                    f"(delta={self.delta}, tau={self.tau}), got {x.shape[0]} rows"
                )
            used = self._used_columns(bool(has[i]))
            ar = np.zeros(self.columns, dtype=bool)
            blocks = self._blocks()
            ar[blocks["temperature"]] = True
            ar[blocks["neighbour"]] = True
            coefficients = self._solve(x, y, ar[used])
            theta[i, used] = coefficients
            rows_used[room] = int(x.shape[0])
            rmse[room] = float(np.sqrt(np.mean((x @ coefficients - y) ** 2)))
            sums[room] = float(coefficients[ar[used]].sum())
        self.theta = theta
        elapsed = self._mark_fitted(data, start)
        dof = self.dof_per_room
        details = {
            "dof_per_room": dof,
            "fit_method": self.fit_method,
            "stable": self.stable,
            "ar_coefficient_sum": sums,
            "spectral_radius": self.spectral_radius(),
            "p_open_w": self._p_open_report if self.encoder.kind == "energy" else {},
        }
        return self._fit_report(data, elapsed, rows_used, rmse, dof, details)

    def _solve(self, x: np.ndarray, y: np.ndarray, ar: np.ndarray) -> np.ndarray:
        if self.fit_method == "nnls":
            import scipy.optimize  # fitting only: a controller process never loads it

            theta, _ = scipy.optimize.nnls(x, y, maxiter=50 * x.shape[1])
        elif self.fit_method == "lstsq":
            theta = np.linalg.lstsq(x, y, rcond=None)[0]
        else:
            theta = self._lasso(x, y)
        if not self.stable:
            return theta
        bound = 1.0 - self.stability_margin
        if np.all(theta[ar] >= 0) and theta[ar].sum() <= bound:
            return theta
        # Columns that are zero throughout (a solar period that never saw the sun) are left
        # out: the objective is flat along them, and their coefficient is zero.
        varying = np.any(x != 0, axis=0)
        theta = np.zeros(x.shape[1])
        theta[varying] = self._stable_qp(x[:, varying], y, ar[varying], bound)
        return theta

    def _lasso(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        from sklearn.linear_model import Lasso

        scale = _column_scale(x)
        model = Lasso(
            alpha=self.alpha, positive=True, fit_intercept=False, max_iter=200_000, tol=1e-12
        )
        model.fit(x / scale, y)
        return model.coef_ / scale

    def _stable_qp(self, x: np.ndarray, y: np.ndarray, ar: np.ndarray, bound: float) -> np.ndarray:
        """min ||X θ - y||²/(2M) (+ α ||θ||₁) s.t. θ >= lb, sum(θ_AR) <= bound, in unit-RMS
        column scaling."""
        import scipy.sparse as sp  # fitting only, as osqp below

        m, p = x.shape
        scale = _column_scale(x)
        xs = x / scale
        hessian = xs.T @ xs / m
        linear = -(xs.T @ y) / m
        lower = np.zeros(p)
        if self.fit_method == "lstsq":
            lower[~ar] = -np.inf
        if self.fit_method == "lasso":
            linear = linear + self.alpha  # all θ >= 0, so ||θ||₁ = sum θ
        constraint = sp.vstack(
            [sp.identity(p, format="csc"), sp.csc_matrix((ar / scale)[None])], format="csc"
        )
        lo = np.concatenate([lower, [-np.inf]])
        hi = np.concatenate([np.full(p, np.inf), [bound]])
        import osqp  # fitting only: a controller process never loads it

        solver = osqp.OSQP()
        solver.setup(
            P=sp.triu(sp.csc_matrix(hessian), format="csc"),
            q=linear,
            A=constraint,
            l=lo,
            u=hi,
            eps_abs=1e-11,
            eps_rel=1e-11,
            max_iter=400_000,
            polishing=True,
            polish_refine_iter=10,
            verbose=False,
        )
        result = solver.solve(raise_error=False)
        phi = np.asarray(result.x, dtype=float)
        if not str(result.info.status).startswith("solved") or not np.isfinite(phi).all():
            raise ValueError(f"stable ARMAX fit failed: OSQP status {result.info.status}")
        theta = np.maximum(phi / scale, np.where(np.isfinite(lower), 0.0, -np.inf))
        total = theta[ar].sum()
        if total > bound:  # remove the solver's last round-off so the guarantee is exact
            theta[ar] *= bound / total
        return theta

    # ------------------------------------------------------------------ prediction
    def _split(self) -> dict[str, np.ndarray]:
        blocks = self._blocks()
        d = self.delta + 1
        return {
            "a": self.theta[:, blocks["temperature"]],
            "c": self.theta[:, blocks["neighbour"]],
            "e": self.theta[:, blocks["ambient"]],
            "s": self.theta[:, blocks["solar"]].reshape(self.rooms, d, self.tau),
            "b": self.theta[:, blocks["input"]],
        }

    def _disturbance_terms(self, timeline: Timeline, coef: dict[str, np.ndarray]) -> np.ndarray:
        """(B, N, R) ambient and solar contribution of every horizon step."""
        p, n = timeline.past, timeline.horizon
        solar = self._solar(timeline)
        # Step j of the horizon reads the disturbances of steps j - lag: index p + j - lag.
        index = p + np.arange(n)[:, None] - np.arange(self.delta + 1)[None, :]  # (N, δ+1)
        out = np.einsum("bjl,rl->bjr", timeline.ambient_c[:, index], coef["e"])
        out += np.einsum("bjlt,rlt->bjr", solar[:, index], coef["s"])
        return out

    def _free_response(self, timeline: Timeline) -> np.ndarray:
        """(B, N, R) prediction with every planned duty zero, °C.

        The same recursion as :meth:`_predict_timeline` without a loop over the steps: what
        is known at the start (disturbances, measured temperatures, past inputs) enters each
        step as an injection ``e[j]``, and the predicted temperatures are the response of the
        recursion to it, ``y = T e`` with ``T`` the block lower-triangular response matrix of
        the coefficients, kept between calls.
        """
        coef = self._split()
        p, n, r = timeline.past, timeline.horizon, self.rooms
        weights = timeline.neighbour_weights
        injection = self._disturbance_terms(timeline, coef)
        # Terms of step j that read instant p + j - lag <= p (measured) or the input of step
        # j - lag < 0 (past): only the first δ + 1 steps have them.
        steps, lags = np.nonzero(np.arange(n)[:, None] <= np.arange(self.delta + 1)[None, :])
        measured = timeline.temperature_c[:, p + steps - lags]  # (B, pairs, R)
        known = coef["a"].T[lags] * measured + coef["c"].T[lags] * (measured @ weights.T)
        past = lags > steps
        known[:, past] += coef["b"].T[lags[past]] * timeline.past_input[:, (p + steps - lags)[past]]
        np.add.at(injection, (slice(None), steps), known)
        response = self._response_matrix(n, weights, coef)
        return (injection.reshape(timeline.windows, n * r) @ response.T).reshape(-1, n, r)

    def _response_matrix(
        self, horizon: int, weights: np.ndarray, coef: dict[str, np.ndarray]
    ) -> np.ndarray:
        """(N·R, N·R): temperature of (step k, room i) per unit injected at (step j, room m)."""
        key = (horizon, weights.tobytes(), self.theta.tobytes())
        cached = getattr(self, "_response_cache", None)
        if cached is None or cached[0] != key:
            unit = RecursivePrediction(
                free_c=np.zeros((horizon, self.rooms)),
                own_gain=coef["a"].T,
                neighbour_gain=coef["c"].T,
                neighbours=weights,
                input_gain=np.ones((1, self.rooms)),
            )
            matrix = unit.to_affine().gain_c.reshape(horizon * self.rooms, -1)
            cached = self._response_cache = (key, matrix)
        return cached[1]

    def _predict_timeline(self, timeline: Timeline, inputs: np.ndarray) -> np.ndarray:
        coef = self._split()
        p, n = timeline.past, timeline.horizon
        weights = timeline.neighbour_weights
        temps = np.concatenate(
            [timeline.temperature_c, np.zeros((timeline.windows, n, self.rooms))], axis=1
        )
        u = np.concatenate([timeline.past_input, inputs], axis=1)
        forcing = self._disturbance_terms(timeline, coef)
        for j in range(n):
            value = forcing[:, j].copy()
            for lag in range(self.delta + 1):
                y = temps[:, p + j - lag]
                value += coef["a"][:, lag] * y + coef["c"][:, lag] * (y @ weights.T)
                value += coef["b"][:, lag] * u[:, p + j - lag]
            temps[:, p + j + 1] = value
        return temps[:, p + 1 :]

    def affine(self, history: Dataset, forecast: Forecast) -> AffinePrediction:
        """Exact affine map ``temperature = offset + gain · duty`` of :meth:`predict`.

        The offset is the prediction with all planned duties zero; the gains follow from the
        recursion of :meth:`recursion` applied to the sensitivities (no finite differences).
        """
        return self.recursion(history, forecast).to_affine()

    def recursion(self, history: Dataset, forecast: Forecast) -> RecursivePrediction:
        """:meth:`predict` as a sparse linear recursion in the duty cycles.

        ``z[j] = sum_l A_l z[j-l] + sum_l b_l u[j-l]`` for the deviation ``z`` from the free
        response, with ``A_l = diag(a_l) + diag(c_l) W`` (own lag, neighbour mean ``W``) for
        l = 1..δ+1 and ``b_l`` the input coefficient of lag l times the duty's gain.
        """
        timeline = self.timeline(history, forecast)
        free = self._free_response(timeline)[0]
        coef = self._split()
        return RecursivePrediction(
            free_c=free,
            own_gain=coef["a"].T,
            neighbour_gain=coef["c"].T,
            neighbours=timeline.neighbour_weights,
            input_gain=coef["b"].T * timeline.future_gain[0][None, :],
        )

    # ------------------------------------------------------------------ analysis
    def coefficient_table(self) -> list[tuple[str, str, int, float]]:
        """Coefficients with their meaning: (room, input name, lag, value).

        Units: °C per °C for temperatures, °C per kW/m² for the solar periods (1-based), °C
        per model actuator unit (kWh, signed duty, or K) for the input.
        """
        self.check_fitted()
        _, has = neighbour_matrix(self.room_names, self.neighbours)
        table = []
        names = self.feature_names()
        for i, room in enumerate(self.room_names):
            used = self._used_columns(bool(has[i]))
            for column, (name, lag) in enumerate(names):
                if used[column]:
                    table.append((room, name, lag, float(self.theta[i, column])))
        return table

    def ar_roots(self, room: str) -> np.ndarray:
        """Roots of the room's own AR polynomial ``z^{δ+1} - a_0 z^δ - ... - a_δ``."""
        i = self.room_names.index(room)
        a = self._split()["a"][i]
        return np.roots(np.concatenate([[1.0], -a]))

    def companion_matrix(self) -> np.ndarray:
        """State matrix of the joint free recursion of all rooms, ((δ+1)R, (δ+1)R)."""
        coef = self._split()
        weights, _ = neighbour_matrix(self.room_names, self.neighbours)
        r, d = self.rooms, self.delta + 1
        matrix = np.zeros((d * r, d * r))
        for lag in range(d):
            block = np.diag(coef["a"][:, lag]) + coef["c"][:, lag, None] * weights
            matrix[:r, lag * r : (lag + 1) * r] = block
        matrix[r:, : (d - 1) * r] = np.eye((d - 1) * r)
        return matrix

    def spectral_radius(self) -> float:
        """Largest modulus of the eigenvalues of :meth:`companion_matrix`."""
        return float(np.max(np.abs(np.linalg.eigvals(self.companion_matrix()))))

    # ------------------------------------------------------------------ files
    def to_arrays(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        self.check_fitted()
        description = self._common_description()
        description.update(
            delta=self.delta,
            tau=self.tau,
            fit_method=self.fit_method,
            alpha=self.alpha,
            stable=self.stable,
            stability_margin=self.stability_margin,
            feature_names=[[name, lag] for name, lag in self.feature_names()],
        )
        arrays = self._common_arrays()
        arrays["armax.theta"] = self.theta.copy()
        return description, arrays

    @classmethod
    def from_arrays(cls, description: dict[str, Any], arrays: dict[str, np.ndarray]) -> ArmaxModel:
        model = cls(
            description["room_names"],
            description["step_s"],
            delta=require_int(description, "delta", 0, MAX_DELTA),
            tau=require_int(description, "tau", 1, MAX_TAU),
            actuator=description["actuator"],
            fit_method=description.get("fit_method", "nnls"),
            alpha=float(description.get("alpha", 1e-4)),
            stable=bool(description.get("stable", False)),
            stability_margin=float(description.get("stability_margin", 0.02)),
        )
        names = [[name, lag] for name, lag in model.feature_names()]
        if description.get("feature_names") != names:
            raise ValueError(
                "ARMAX feature definition does not match delta/tau/actuator of the file"
            )
        model._restore_common(description, arrays)
        model.theta = require_array(arrays, "armax.theta", (model.rooms, model.columns)).copy()
        if not np.isfinite(model.theta).all():
            raise ValueError("ARMAX coefficients must be finite")
        model._fitted = True
        return model


def _column_scale(x: np.ndarray) -> np.ndarray:
    """Root mean square of each column (1 for an all-zero column)."""
    scale = np.sqrt(np.mean(x**2, axis=0))
    return np.where(scale > 0, scale, 1.0)
