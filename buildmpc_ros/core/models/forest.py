"""Random forest with linear regression leaves (the paper's RF model; Smarra et al. 2018).

For every room i and horizon step k = 1..N_max a separate model

    ΔT_k = y_k - y_0 = h_{g(X_d)}(X_c)

is built in two stages: a random forest ``g`` (scikit-learn) partitions the *uncontrollable*
inputs ``X_d`` into leaves; in every leaf of every tree a linear regression ``h`` maps the
*controllable* inputs ``X_c`` to the target. The prediction for given ``X_d`` is the average
over the trees of each tree's leaf regression, so it is affine in ``X_c`` and
:meth:`ForestModel.affine` is exact.

Only *measured* outputs enter ``X_d`` (never predicted ones), so the MPC problem stays a QP:

``X_d`` of step k (names in :meth:`ForestModel.disturbance_feature_names`)
    lags of the temperature change ``y_{-l} - y_{-l-1}`` (l < ``lags``), lags of the
    neighbour-minus-room temperature difference (rooms with measured neighbours), the room
    temperature ``y_0``, the ambient temperature of the last step, the mean ambient
    temperature of steps 0..k-1 and that of step k-1, the mean GHI and vertical irradiance of
    steps 0..k-1, the vertical irradiance of step k-1, the GHI of the last step, the local
    solar time of day at now and at the end of step k (sin/cos) and the time of year (sin/cos).
    The forecast enters through means over the predicted span, so the number of features does
    not grow with k.
``X_c`` of step k
    the actuator inputs ``u_0..u_{k-1}`` of the planned steps, the inputs
    ``u_{-1}..u_{-input_lags}`` of the past steps (known constants in the MPC) and a constant.

Leaf regressions are least squares with a small ridge ``ridge * samples`` on the input
coefficients (not on the constant), which resolves rank deficiency (e.g. a leaf in which a
valve never opened gets a zero gain). They are solved from per-leaf normal equations
accumulated for all leaves at once.

After fitting, every tree is kept only as arrays (children, split feature, threshold, leaf
coefficients); prediction traverses those arrays with NumPy, so a model loaded from a file
predicts bit-identically to the fitted one. The traversal compares inputs cast to float32, as
scikit-learn does.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from buildmpc_ros.core.models.base import (
    DynamicsModel,
    FitReport,
    require_int,
)
from buildmpc_ros.core.models.features import (
    Timeline,
    data_timelines,
    run_lengths,
    time_of_day_features,
    time_of_year_features,
)
from buildmpc_ros.core.models.forest_trees import StackedForests, TreeArrays, leaf_regressions
from buildmpc_ros.core.types import AffinePrediction, Dataset, Forecast

MAX_HORIZON = 200
MAX_LAGS = 48


class ForestModel(DynamicsModel):
    """Random forest with linear regression leaves, one forest per room and horizon step.

    Parameters
    ----------
    room_names : list of str
    step_s : float
    horizon_max : int
        Largest horizon N_max the model predicts (one forest per step, default 14).
    lags : int
        Lags of the temperature change and neighbour difference in ``X_d`` (>= 1).
    input_lags : int
        Past actuator inputs in ``X_c``.
    n_trees : int
        Trees per forest (paper: 200).
    min_samples_leaf : int
        Minimum training samples per leaf (paper: 200).
    max_features : float or int or str or None
        ``max_features`` of scikit-learn. Default 1/3 of the features per split (Breiman's
        choice for regression); 1.0 (all features) fits about twice as slowly for a slightly
        lower error.
    extra_trees : bool
        Use ``ExtraTreesRegressor`` instead of ``RandomForestRegressor``.
    ridge : float
        Ridge weight per sample on the input coefficients of the leaf regressions
        (input units squared).
    n_jobs : int or None
        Parallel jobs of scikit-learn.
    seed : int
        Random state.
    actuator : {"energy", "valve", "valve_supply"}
    keep_forests : bool
        Keep the fitted scikit-learn forests in ``sklearn_forests`` (for inspection; never
        saved).
    """

    family = "rf"
    is_affine = True

    def __init__(
        self,
        room_names: list[str],
        step_s: float,
        *,
        horizon_max: int = 14,
        lags: int = 2,
        input_lags: int = 1,
        n_trees: int = 200,
        min_samples_leaf: int = 200,
        max_features: float | int | str | None = 1.0 / 3.0,
        extra_trees: bool = False,
        ridge: float = 1e-6,
        n_jobs: int | None = None,
        seed: int = 0,
        actuator: str = "energy",
        keep_forests: bool = False,
    ) -> None:
        super().__init__(room_names, step_s, actuator)
        for name, value, low, high in (
            ("horizon_max", horizon_max, 1, MAX_HORIZON),
            ("lags", lags, 1, MAX_LAGS),
            ("input_lags", input_lags, 0, MAX_LAGS),
            ("n_trees", n_trees, 1, 100_000),
            ("min_samples_leaf", min_samples_leaf, 1, 10**9),
        ):
            if isinstance(value, bool) or int(value) != value or not low <= value <= high:
                raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value}")
        if not (math.isfinite(ridge) and ridge >= 0):
            raise ValueError(f"ridge must be >= 0, got {ridge}")
        self.horizon_max = int(horizon_max)
        self.lags = int(lags)
        self.input_lags = int(input_lags)
        self.n_trees = int(n_trees)
        self.min_samples_leaf = int(min_samples_leaf)
        self.max_features = max_features
        self.extra_trees = bool(extra_trees)
        self.ridge = float(ridge)
        self.n_jobs = n_jobs
        self.seed = int(seed)
        self.keep_forests = bool(keep_forests)
        # forests[i][k - 1]: the trees of room i, horizon step k.
        self.forests: list[list[TreeArrays]] = []
        self.sklearn_forests: list[list[Any]] = []

    @property
    def lags_required(self) -> int:
        return max(self.lags, self.input_lags) + 1

    def coefficient_count(self, step: int) -> int:
        """Length of ``X_c`` for horizon step k (1-based): k + input_lags + 1."""
        return step + self.input_lags + 1

    def disturbance_feature_names(self, has_neighbour: bool) -> list[str]:
        """Names of the ``X_d`` columns (the same for every step k)."""
        names = [f"dT_lag{lag}_k" for lag in range(self.lags)]
        if has_neighbour:
            names += [f"neighbour_diff_lag{lag}_k" for lag in range(self.lags)]
        names += [
            "room_c",
            "ambient_last_c",
            "ambient_mean_c",
            "ambient_end_c",
            "ghi_mean_w_m2",
            "ivert_mean_w_m2",
            "ivert_end_w_m2",
            "ghi_last_w_m2",
            "tod_now_sin",
            "tod_now_cos",
            "tod_end_sin",
            "tod_end_cos",
            "toy_sin",
            "toy_cos",
        ]
        return names

    # ------------------------------------------------------------------ features
    def disturbance_features(self, timeline: Timeline, room: int, step: int) -> np.ndarray:
        """``X_d`` of horizon step ``step`` (1-based) for room index ``room``, (B, F)."""
        last, ahead = self._shared(timeline, [step])
        return _assemble(self._room_features(timeline, room), last, ahead[0])

    def _room_features(self, timeline: Timeline, room: int) -> np.ndarray:
        """(B, F_room): the temperature changes, neighbour differences and room temperature."""
        p = timeline.past
        y = timeline.temperature_c[:, :, room]
        columns = [y[:, p - lag] - y[:, p - lag - 1] for lag in range(self.lags)]
        if timeline.has_neighbours[room]:
            nb = timeline.neighbour_temperature_c[:, :, room]
            columns += [nb[:, p - lag] - y[:, p - lag] for lag in range(self.lags)]
        columns.append(y[:, p])
        return np.stack(columns, axis=1)

    def _shared(
        self, timeline: Timeline, steps: list[int] | np.ndarray
    ) -> tuple[list[np.ndarray], list[list[np.ndarray]]]:
        """The columns every room shares: those of now, and those of each of ``steps``
        (1-based), to be computed once for all rooms."""
        p = timeline.past
        longitude = timeline.site.longitude_deg
        now_day = time_of_day_features(timeline.t0_s, longitude)
        year = time_of_year_features(timeline.t0_s)
        last = [
            timeline.ambient_c[:, p - 1],
            timeline.ghi_w_m2[:, p - 1],
            now_day[:, 0],
            now_day[:, 1],
            year[:, 0],
            year[:, 1],
        ]
        steps = np.asarray(steps, dtype=np.int64)
        end_day = time_of_day_features(timeline.t0_s[:, None] + steps * self.step_s, longitude)
        ahead = []
        for column, k in enumerate(steps.tolist()):
            span = slice(p, p + k)
            ahead.append(
                [
                    timeline.ambient_c[:, span].mean(axis=1),
                    timeline.ambient_c[:, p + k - 1],
                    timeline.ghi_w_m2[:, span].mean(axis=1),
                    timeline.i_vert_w_m2[:, span].mean(axis=1),
                    timeline.i_vert_w_m2[:, p + k - 1],
                    end_day[:, column, 0],
                    end_day[:, column, 1],
                ]
            )
        return last, ahead

    def control_features(self, timeline: Timeline, inputs: np.ndarray, room: int, step: int):
        """``X_c`` of horizon step ``step`` for room index ``room``, (B, step+input_lags+1):
        planned inputs u_0..u_{k-1}, past inputs u_{-1}..u_{-input_lags}, constant 1."""
        past = timeline.past_input[:, ::-1, room][:, : self.input_lags]
        ones = np.ones((timeline.windows, 1))
        return np.concatenate([inputs[:, :step, room], past, ones], axis=1)

    # ------------------------------------------------------------------ fit
    def fit(self, data: Dataset) -> FitReport:
        """Fit the R x N_max forests and their leaf regressions.

        Raises ``ValueError`` when a room and step has fewer valid samples than
        ``max(min_samples_leaf, coefficients + 1)``.
        """
        start = time.perf_counter()
        self._adopt_data(data)
        p_open = self.encoder.fit(data)
        backward, forward = run_lengths(data.time_s, data.step_s)
        starts = np.flatnonzero((backward >= self.past_steps) & (forward >= 1))
        timeline = data_timelines(
            data,
            starts,
            self.past_steps,
            self.horizon_max,
            self.encoder,
            self.site,
            self.neighbours,
            partial=True,
        )
        forests: list[list[TreeArrays]] = []
        sklearn_forests: list[list[Any]] = []
        rows_used: dict[str, int] = {}
        rmse: dict[str, float] = {}
        leaves_per_tree: dict[str, list[float]] = {}
        for i, room in enumerate(self.room_names):
            room_forests, room_sklearn, room_leaves = [], [], []
            for step in range(1, self.horizon_max + 1):
                x_d, x_c, target = self._step_samples(timeline, i, step)
                forest, trees = self._fit_step(x_d, x_c, target, i, step)
                room_forests.append(trees)
                room_leaves.append(float(np.sum(trees.leaf_index >= 0)) / trees.trees)
                if self.keep_forests:
                    room_sklearn.append(forest)
                if step == 1:
                    rows_used[room] = int(target.size)
                    fitted = np.sum(trees.mean_coef(x_d) * x_c, axis=1)
                    rmse[room] = float(np.sqrt(np.mean((fitted - target) ** 2)))
            forests.append(room_forests)
            sklearn_forests.append(room_sklearn)
            leaves_per_tree[room] = room_leaves
        self.forests = forests
        self.sklearn_forests = sklearn_forests if self.keep_forests else []
        elapsed = self._mark_fitted(data, start)
        dof = {
            room: int(round(leaves[0] * self.coefficient_count(1)))
            for room, leaves in leaves_per_tree.items()
        }
        details = {
            "dof_per_room_step1": dof,
            "leaves_per_tree": leaves_per_tree,
            "p_open_w": p_open if self.encoder.kind == "energy" else {},
        }
        return self._fit_report(data, elapsed, rows_used, rmse, dof, details)

    def _step_samples(
        self, timeline: Timeline, room: int, step: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The finite training samples of one room and horizon step.

        Returns
        -------
        x_d : (S, F) array
            Disturbance features (the forest's split inputs).
        x_c : (S, C) array
            Control features (the leaf regressions' inputs).
        target : (S,) array
            Temperature change over ``step`` steps, K.

        Raises
        ------
        ValueError
            When there are fewer than ``max(min_samples_leaf, C + 1)`` samples.
        """
        x_d = self.disturbance_features(timeline, room, step)
        x_c = self.control_features(timeline, timeline.future_input, room, step)
        target = timeline.future_temperature_c[:, step - 1, room]
        target = target - timeline.temperature_c[:, -1, room]
        ok = (
            np.all(np.isfinite(x_d), axis=1)
            & np.all(np.isfinite(x_c), axis=1)
            & np.isfinite(target)
        )
        need = max(self.min_samples_leaf, x_c.shape[1] + 1)
        if ok.sum() < need:
            raise ValueError(
                f"need at least {need} rows of consecutive, finite data for room "
                f"{self.room_names[room]!r}, horizon step {step}, got {int(ok.sum())} rows"
            )
        return x_d[ok], x_c[ok], target[ok]

    def _fit_step(
        self, x_d: np.ndarray, x_c: np.ndarray, target: np.ndarray, room: int, step: int
    ) -> tuple[Any, TreeArrays]:
        """Fit the forest of one room and step, and its leaf regressions.

        Returns
        -------
        forest : sklearn forest
            The fitted scikit-learn forest (kept only with ``keep_forests``).
        trees : TreeArrays
            Its trees as arrays, with the leaf coefficients.
        """
        from sklearn.ensemble import ExtraTreesRegressor, RandomForestRegressor

        learner = ExtraTreesRegressor if self.extra_trees else RandomForestRegressor
        forest = learner(
            n_estimators=self.n_trees,
            min_samples_leaf=self.min_samples_leaf,
            max_features=self.max_features,
            n_jobs=self.n_jobs,
            # Its own seed for every room and step, so one forest does not depend on others.
            random_state=self.seed + 1000 * room + step,
        )
        forest.fit(x_d, target)
        return forest, leaf_regressions(forest, x_d, x_c, target, self.ridge)

    # ------------------------------------------------------------------ prediction
    def _check_horizon(self, horizon: int) -> None:
        if horizon > self.horizon_max:
            raise ValueError(
                f"horizon {horizon} exceeds the model's horizon_max {self.horizon_max}"
            )

    def _predict_timeline(self, timeline: Timeline, inputs: np.ndarray) -> np.ndarray:
        self._check_horizon(timeline.horizon)
        out = np.zeros((timeline.windows, timeline.horizon, self.rooms))
        for i in range(self.rooms):
            for step in range(1, timeline.horizon + 1):
                coef = self.forests[i][step - 1].mean_coef(
                    self.disturbance_features(timeline, i, step)
                )
                x_c = self.control_features(timeline, inputs, i, step)
                out[:, step - 1, i] = timeline.temperature_c[:, -1, i] + np.sum(coef * x_c, 1)
        return out

    def affine(self, history: Dataset, forecast: Forecast) -> AffinePrediction:
        """Exact affine map of :meth:`predict`: per step, the tree-averaged leaf regression.

        All forests of the horizon are traversed at once (:class:`StackedForests`): one
        vectorised descent for every tree of every room and step.
        """
        timeline = self.timeline(history, forecast)
        n, r = forecast.horizon, self.rooms
        self._check_horizon(n)
        stacked = self._stacked(n)
        # The columns shared by all rooms once per step, then the rooms' own: (R·N, F) with
        # row i·N + step - 1, zero-padded for rooms without neighbours.
        last, ahead = self._shared(timeline, np.arange(1, n + 1))
        now = [np.full(n, value[0]) for value in last]
        steps_ahead = np.array([[value[0] for value in step] for step in ahead])  # (N, 7)
        shared = _assemble(np.zeros((n, 0)), now, list(steps_ahead.T))  # (N, 13), every room
        blocks = [
            np.concatenate([np.repeat(self._room_features(timeline, i), n, axis=0), shared], axis=1)
            for i in range(r)
        ]
        x_d = np.zeros((r * n, max(stacked.features, max(b.shape[1] for b in blocks))))
        for i, block in enumerate(blocks):
            x_d[i * n : (i + 1) * n, : block.shape[1]] = block
        coef = stacked.mean_coef(x_d).reshape(r, n, -1)  # (room, step - 1, P)
        # Row step - 1 of room i: u_0..u_{step-1}, then the past inputs and the constant.
        steps = np.arange(n)
        tail = steps[:, None] + 1 + np.arange(self.input_lags + 1)[None, :]  # (N, lags + 1)
        past = timeline.past_input[0, ::-1, :][: self.input_lags]  # (input_lags, R)
        past_and_one = np.concatenate([past, np.ones((1, r))], axis=0).T  # (R, lags + 1)
        offset = timeline.temperature_c[0, -1][None, :] + np.einsum(
            "ikq,iq->ki", coef[:, steps[:, None], tail], past_and_one
        )
        planned = coef[:, :, :n] * (steps[None, :] <= steps[:, None])[None]  # (i, k, j)
        gain = np.zeros((n, r, n, r))
        rooms = np.arange(r)
        gain[:, rooms, :, rooms] = planned * timeline.future_gain[0][:, None, None]
        return AffinePrediction(offset_c=offset, gain_c=gain)

    def _stacked(self, horizon: int) -> StackedForests:
        key = (id(self.forests), horizon)
        if getattr(self, "_stacked_key", None) != key:
            self._stacked_forests = StackedForests.build([room[:horizon] for room in self.forests])
            self._stacked_key = key
        return self._stacked_forests

    # ------------------------------------------------------------------ files
    def to_arrays(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        self.check_fitted()
        description = self._common_description()
        _, has = self._neighbour_matrix()
        description.update(
            horizon_max=self.horizon_max,
            lags=self.lags,
            input_lags=self.input_lags,
            n_trees=self.n_trees,
            min_samples_leaf=self.min_samples_leaf,
            max_features=self.max_features,
            extra_trees=self.extra_trees,
            ridge=self.ridge,
            seed=self.seed,
            feature_names={
                room: self.disturbance_feature_names(bool(h))
                for room, h in zip(self.room_names, has, strict=True)
            },
        )
        arrays = self._common_arrays()
        for i, room_forests in enumerate(self.forests):
            for step, trees in enumerate(room_forests, start=1):
                arrays.update(trees.to_arrays(f"rf.{i}.{step}"))
        return description, arrays

    @classmethod
    def from_arrays(cls, description: dict[str, Any], arrays: dict[str, np.ndarray]) -> ForestModel:
        max_features = description.get("max_features", 1.0)
        if max_features is not None and not isinstance(max_features, int | float | str):
            raise ValueError(f"max_features must be a number or a string, got {max_features!r}")
        model = cls(
            description["room_names"],
            description["step_s"],
            horizon_max=require_int(description, "horizon_max", 1, MAX_HORIZON),
            lags=require_int(description, "lags", 1, MAX_LAGS),
            input_lags=require_int(description, "input_lags", 0, MAX_LAGS),
            n_trees=require_int(description, "n_trees", 1, 100_000),
            min_samples_leaf=require_int(description, "min_samples_leaf", 1, 10**9),
            max_features=max_features,
            extra_trees=bool(description.get("extra_trees", False)),
            ridge=float(description.get("ridge", 1e-6)),
            seed=int(description.get("seed", 0)),
            actuator=description["actuator"],
        )
        model._restore_common(description, arrays)
        _, has = model._neighbour_matrix()
        expected = {
            room: model.disturbance_feature_names(bool(h))
            for room, h in zip(model.room_names, has, strict=True)
        }
        if description.get("feature_names") != expected:
            raise ValueError("random forest feature definition does not match the file's")
        forests = []
        for i, room in enumerate(model.room_names):
            features = len(expected[room])
            forests.append(
                [
                    TreeArrays.from_arrays(
                        arrays, f"rf.{i}.{step}", features, model.coefficient_count(step)
                    )
                    for step in range(1, model.horizon_max + 1)
                ]
            )
        model.forests = forests
        model._fitted = True
        return model


def _assemble(room_part: np.ndarray, last: list[np.ndarray], ahead: list[np.ndarray]) -> np.ndarray:
    """``X_d`` (B, F) in the order of :meth:`ForestModel.disturbance_feature_names`."""
    ambient_last, ghi_last, day_sin, day_cos, year_sin, year_cos = last
    ambient_mean, ambient_end, ghi_mean, ivert_mean, ivert_end, end_sin, end_cos = ahead
    shared = [ambient_last, ambient_mean, ambient_end, ghi_mean, ivert_mean, ivert_end, ghi_last]
    shared += [day_sin, day_cos, end_sin, end_cos, year_sin, year_cos]
    return np.concatenate([room_part, np.stack(shared, axis=1)], axis=1)
