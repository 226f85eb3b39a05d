"""Tests of the random forest with linear regression leaves."""

from __future__ import annotations

import numpy as np
import pytest
from two_rooms import two_room_dataset

from buildmpc_ros.core.models.evaluation import one_step_mse, open_loop_mse
from buildmpc_ros.core.models.features import data_timelines, run_lengths
from buildmpc_ros.core.models.forest import ForestModel
from buildmpc_ros.core.types import MODE_HEATING, Dataset, Forecast

STEP_S = 1800.0
P_OPEN_W = np.array([1200.0, 900.0])


def first_order_dataset(rows: int = 1200, seed: int = 0) -> Dataset:
    """Two neighbouring rooms, first-order physics with a heating gain that depends on the
    ambient temperature (so the leaves differ)."""
    return two_room_dataset(
        rows,
        seed,
        ghi_peak_w_m2=700.0,
        power_w=tuple(P_OPEN_W),
        loss_per_step=0.05,
        solar_k_per_w_m2=2e-5,
        heating_k_per_kwh=lambda ambient_c: 0.8 + 0.04 * (ambient_c - 5),
        noise_k=0.01,
    )


def forecast_from(data: Dataset, t0: int, n: int) -> Forecast:
    return Forecast(
        time_s=data.time_s[t0 : t0 + n],
        step_s=data.step_s,
        ambient_c=data.ambient_c[t0 + 1 : t0 + n + 1],
        ghi_w_m2=data.ghi_w_m2[t0 + 1 : t0 + n + 1],
        supply_c=35.0,
        mode=MODE_HEATING,
    )


@pytest.fixture(scope="module")
def data():
    return first_order_dataset()


@pytest.fixture(scope="module")
def fitted(data):
    model = ForestModel(
        data.room_names,
        STEP_S,
        horizon_max=4,
        n_trees=8,
        min_samples_leaf=40,
        keep_forests=True,
        seed=1,
    )
    report = model.fit(data)
    return model, report


def test_array_traversal_equals_sklearn_apply(data, fitted):
    model, _ = fitted
    rng = np.random.default_rng(0)
    starts = model.valid_starts(data, 4)
    tl = data_timelines(
        data, starts, model.past_steps, 4, model.encoder, model.site, model.neighbours
    )
    for room in range(2):
        for step in (1, 3):
            x_d = model.disturbance_features(tl, room, step)
            noisy = x_d + rng.normal(0, 1, x_d.shape) * (np.std(x_d, axis=0) + 1e-3)
            trees = model.forests[room][step - 1]
            forest = model.sklearn_forests[room][step - 1]
            for sample in (x_d, noisy):
                expected = forest.apply(sample) + trees.roots[None]
                np.testing.assert_array_equal(trees.leaves(sample), expected)


def test_per_step_affine_map_reproduces_the_forest_prediction(data, fitted):
    model, _ = fitted
    rng = np.random.default_rng(2)
    starts = model.valid_starts(data, 4)[:200]
    tl = data_timelines(
        data, starts, model.past_steps, 4, model.encoder, model.site, model.neighbours
    )
    for room in range(2):
        for step in range(1, 5):
            x_d = model.disturbance_features(tl, room, step)
            x_d = x_d + rng.normal(0, 0.3, x_d.shape) * np.std(x_d, axis=0)
            x_c = rng.uniform(-1, 1, (x_d.shape[0], model.coefficient_count(step)))
            x_c[:, -1] = 1.0
            # Reference: each sklearn tree's leaf (apply), that leaf's regression, averaged.
            forest = model.sklearn_forests[room][step - 1]
            trees = model.forests[room][step - 1]
            leaves = forest.apply(x_d) + trees.roots[None]
            per_tree = np.einsum("btp,bp->bt", trees.leaf_coef[trees.leaf_index[leaves]], x_c)
            reference = per_tree.mean(axis=1)
            affine = np.sum(trees.mean_coef(x_d) * x_c, axis=1)
            np.testing.assert_allclose(affine, reference, atol=1e-9, rtol=0)


def test_leaf_regression_is_ridge_least_squares(data):
    model = ForestModel(
        data.room_names,
        STEP_S,
        horizon_max=2,
        n_trees=3,
        min_samples_leaf=60,
        ridge=1e-3,
        keep_forests=True,
    )
    model.fit(data)
    backward, forward = run_lengths(data.time_s, data.step_s)
    starts = np.flatnonzero((backward >= model.past_steps) & (forward >= 1))
    tl = data_timelines(
        data,
        starts,
        model.past_steps,
        2,
        model.encoder,
        model.site,
        model.neighbours,
        partial=True,
    )
    step, room = 2, 0
    x_d = model.disturbance_features(tl, room, step)
    x_c = model.control_features(tl, tl.future_input, room, step)
    target = tl.future_temperature_c[:, step - 1, room] - tl.temperature_c[:, -1, room]
    ok = np.isfinite(target) & np.all(np.isfinite(x_c), axis=1)
    x_d, x_c, target = x_d[ok], x_c[ok], target[ok]
    trees = model.forests[room][step - 1]
    leaves = model.sklearn_forests[room][step - 1].apply(x_d)[:, 0]
    for leaf in np.unique(leaves)[:3]:
        rows = leaves == leaf
        n, p = rows.sum(), x_c.shape[1]
        penalty = np.sqrt(1e-3 * n) * np.eye(p)[:-1]  # the constant is not penalised
        a = np.vstack([x_c[rows], penalty])
        b = np.concatenate([target[rows], np.zeros(p - 1)])
        reference = np.linalg.lstsq(a, b, rcond=None)[0]
        coef = trees.leaf_coef[trees.leaf_index[leaf + trees.roots[0]]]
        np.testing.assert_allclose(coef, reference, atol=1e-7)


def test_affine_equals_predict_and_is_causal(data, fitted):
    model, _ = fitted
    t0, n = 600, 4
    history = data.select(slice(t0 - 2, t0 + 1))
    forecast = forecast_from(data, t0, n)
    affine = model.affine(history, forecast)
    rng = np.random.default_rng(3)
    for _ in range(5):
        duty = rng.uniform(0, 1, (n, 2))
        np.testing.assert_allclose(
            affine.temperatures(duty), model.predict(history, forecast, duty), atol=1e-9
        )
    for k in range(n):
        assert np.all(affine.gain_c[k, :, k + 1 :, :] == 0)
    assert np.all(affine.gain_c[:, 0, :, 1] == 0)  # each room's forest reads its own valve


def test_learns_better_than_persistence(data, fitted):
    model, report = fitted
    validation = first_order_dataset(rows=400, seed=9)
    mse = open_loop_mse(model, validation, 2)
    starts = model.valid_starts(validation, 2)
    persistence = np.mean(
        (validation.temperature_c[starts + 2] - validation.temperature_c[starts]) ** 2
    )
    assert mse < 0.3 * persistence
    assert one_step_mse(model, validation) < mse
    assert report.dof > 0
    assert report.rows_used["a"] == len(data) - model.past_steps - 1


def test_horizon_beyond_the_forests_is_refused(data, fitted):
    model, _ = fitted
    with pytest.raises(ValueError, match="horizon_max"):
        model.predict(data.select(slice(10, 13)), forecast_from(data, 12, 5), np.zeros((5, 2)))


def test_too_little_data_is_refused(data):
    model = ForestModel(data.room_names, STEP_S, horizon_max=2, n_trees=2, min_samples_leaf=200)
    with pytest.raises(ValueError, match="need at least 200 rows"):
        model.fit(data.select(slice(0, 150)))


def test_invalid_hyperparameters():
    with pytest.raises(ValueError, match="horizon_max"):
        ForestModel(["a"], STEP_S, horizon_max=0)
    with pytest.raises(ValueError, match="lags"):
        ForestModel(["a"], STEP_S, lags=0)


def test_stacked_forests_average_the_same_leaves_as_each_forest(data, fitted):
    from buildmpc_ros.core.models.forest import StackedForests

    model, _ = fitted
    t0, n = 700, 4
    timeline = model.timeline(data.select(slice(t0 - 2, t0 + 1)), forecast_from(data, t0, n))
    stacked = StackedForests.build([room[:n] for room in model.forests])
    features = [
        model.disturbance_features(timeline, i, step)[0]
        for i in range(model.rooms)
        for step in range(1, n + 1)
    ]
    coef = stacked.mean_coef(features)
    for i in range(model.rooms):
        for step in range(1, n + 1):
            direct = model.forests[i][step - 1].mean_coef(features[i * n + step - 1][None])[0]
            row = coef[i * n + step - 1]
            np.testing.assert_allclose(row[: direct.size], direct, rtol=0, atol=1e-14)
            assert np.all(row[direct.size :] == 0)
