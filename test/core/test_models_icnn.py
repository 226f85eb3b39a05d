"""Tests of the input convex neural network models (PICNN, FICNN)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from two_rooms import two_room_dataset

from buildmpc_ros.core.models.evaluation import one_step_mse
from buildmpc_ros.core.models.icnn import ConvexNet, IcnnModel
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, Dataset, Forecast

STEP_S = 1800.0
P_OPEN_W = np.array([1500.0, 1000.0])


def first_order_dataset(rows: int = 1000, seed: int = 0) -> Dataset:
    """Two neighbouring rooms with first-order physics; heating in the first half, cooling
    (negative energy) in the second."""
    return two_room_dataset(
        rows,
        seed,
        ambient_mean_c=10.0,
        ambient_swing_k=6.0,
        ghi_peak_w_m2=700.0,
        power_w=tuple(P_OPEN_W),
        cooling_from_row=rows // 2,
    )


def forecast_from(data: Dataset, t0: int, n: int, mode: int) -> Forecast:
    return Forecast(
        time_s=data.time_s[t0 : t0 + n],
        step_s=data.step_s,
        ambient_c=data.ambient_c[t0 + 1 : t0 + n + 1],
        ghi_w_m2=data.ghi_w_m2[t0 + 1 : t0 + n + 1],
        supply_c=35.0,
        mode=mode,
    )


def small(kind: str, **extra) -> IcnnModel:
    settings = dict(kind=kind, hidden=(10, 10), epochs=25, patience=10, batch_size=128, seed=4)
    settings.update(extra)
    return IcnnModel(["a", "b"], STEP_S, **settings)


@pytest.fixture(scope="module")
def data():
    return first_order_dataset()


@pytest.fixture(scope="module", params=["picnn", "ficnn"])
def fitted(request, data):
    model = small(request.param)
    report = model.fit(data)
    return model, report


def convexity_gap(f, x: torch.Tensor, y: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """theta f(x) + (1-theta) f(y) - f(theta x + (1-theta) y): >= 0 for convex f."""
    t = theta[:, None]
    return t[:, 0] * f(x) + (1 - t[:, 0]) * f(y) - f(t * x + (1 - t) * y)


@pytest.mark.parametrize("kind", ["picnn", "ficnn"])
@pytest.mark.parametrize("activation", ["softplus", "relu"])
def test_network_is_convex_and_nondecreasing_in_convex_inputs(kind, activation):
    generator = torch.Generator().manual_seed(0)
    n_other = 3 if kind == "picnn" else 0
    net = ConvexNet(kind, 4, n_other, (16, 16), activation, generator)
    with torch.no_grad():  # large random weights, then the projection of training
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=generator, dtype=p.dtype) * 2)
    net.project()
    b = 2000
    v = torch.randn((1, n_other), generator=generator, dtype=torch.float64).expand(b, n_other)

    def f(x):
        return net(x, v)

    x = torch.randn((b, 4), generator=generator, dtype=torch.float64) * 3
    y = torch.randn((b, 4), generator=generator, dtype=torch.float64) * 3
    theta = torch.rand(b, generator=generator, dtype=torch.float64)
    with torch.no_grad():
        assert float(convexity_gap(f, x, y, theta).min()) >= -1e-6
        step = torch.rand((b, 4), generator=generator, dtype=torch.float64)
        assert bool(torch.all(f(x + step) >= f(x) - 1e-9))


def test_convexity_check_detects_negative_weights():
    generator = torch.Generator().manual_seed(1)
    net = ConvexNet("ficnn", 2, 0, (16,), "relu", generator)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=generator, dtype=p.dtype) * 2)
        net.params["wz1"].copy_(-net.params["wz1"].abs())  # breaks convexity on purpose
        x = torch.randn((2000, 2), generator=generator, dtype=torch.float64) * 3
        y = torch.randn((2000, 2), generator=generator, dtype=torch.float64) * 3
        theta = torch.rand(2000, generator=generator, dtype=torch.float64)
        assert float(convexity_gap(net, x, y, theta).min()) < -1e-3


def test_weights_stay_nonnegative_after_training(fitted):
    model, report = fitted
    for net in model.nets:
        weights = net.nonneg_weights()
        assert weights and all(bool((w >= 0).all()) for w in weights)
        assert any(bool((w > 0).any()) for w in weights)
    assert report.dof == sum(net.parameter_count() + 1 for net in model.nets)


@pytest.mark.parametrize("mode", [MODE_HEATING, MODE_COOLING])
def test_recursive_prediction_is_convex_and_monotone_in_duty(data, fitted, mode):
    model, _ = fitted
    t0 = 200 if mode == MODE_HEATING else 800
    n = 6
    history = data.select(slice(t0 - 1, t0 + 1))
    timeline = model.timeline(history, forecast_from(data, t0, n, mode))
    generator = torch.Generator().manual_seed(5)

    def f(duty_flat: torch.Tensor) -> torch.Tensor:
        rows = [model.predict_timeline_torch(timeline, d.reshape(n, 2)) for d in duty_flat]
        return torch.stack(rows)  # (B, N, R)

    b = 60
    x = torch.rand((b, n * 2), generator=generator, dtype=torch.float64)
    y = torch.rand((b, n * 2), generator=generator, dtype=torch.float64)
    theta = torch.rand(b, generator=generator, dtype=torch.float64)
    with torch.no_grad():
        t = theta[:, None, None]
        gap = t * f(x) + (1 - t) * f(y) - f(theta[:, None] * x + (1 - theta[:, None]) * y)
        assert float(gap.min()) >= -1e-6
        more = torch.clamp(x + 0.3 * torch.rand(x.shape, generator=generator), max=1.0)
        change = f(more) - f(x)
        if mode == MODE_HEATING:
            assert float(change.min()) >= -1e-9
        else:
            assert float(change.max()) <= 1e-9


def test_one_step_map_is_convex_and_nondecreasing(data, fitted):
    model, _ = fitted
    generator = torch.Generator().manual_seed(6)
    b, lags = 1000, model.lags
    v = torch.tensor([[-8.0, 0.2, 0.3, 0.5, 0.0, 1.0]], dtype=torch.float64).expand(b, 6)
    base = torch.tensor([21.0] * lags + [0.2] * lags, dtype=torch.float64)
    x = base + torch.randn((b, 2 * lags), generator=generator, dtype=torch.float64)
    y = base + torch.randn((b, 2 * lags), generator=generator, dtype=torch.float64)
    theta = torch.rand(b, generator=generator, dtype=torch.float64)

    physics = torch.tensor([[5.0, 20.0]], dtype=torch.float64).expand(b, 2)

    def f(z):
        return model.one_step_torch(0, z, v, physics)

    with torch.no_grad():
        assert float(convexity_gap(f, x, y, theta).min()) >= -1e-6
        step = torch.rand((b, 2 * lags), generator=generator, dtype=torch.float64)
        assert bool(torch.all(f(x + step) >= f(x) - 1e-9))


def test_numpy_and_torch_predictions_agree_and_gradients_are_exact(data, fitted):
    model, _ = fitted
    t0, n = 300, 5
    history = data.select(slice(t0 - 1, t0 + 1))
    forecast = forecast_from(data, t0, n, MODE_HEATING)
    duty = np.random.default_rng(7).uniform(0, 1, (n, 2))
    tensor = torch.tensor(duty, requires_grad=True)
    predicted = model.predict_torch(history, forecast, tensor)
    np.testing.assert_array_equal(
        predicted.detach().numpy(), model.predict(history, forecast, duty)
    )
    predicted[-1, 0].backward()
    h = 1e-6
    for j in range(n):
        plus, minus = duty.copy(), duty.copy()
        plus[j, 0] += h
        minus[j, 0] -= h
        numeric = (
            model.predict(history, forecast, plus)[-1, 0]
            - model.predict(history, forecast, minus)[-1, 0]
        ) / (2 * h)
        assert abs(float(tensor.grad[j, 0]) - numeric) < 1e-6
    assert np.all(tensor.grad.numpy()[:, 1] == 0)  # rooms are predicted independently


def test_learns_a_first_order_system(fitted):
    model, _ = fitted
    validation = first_order_dataset(rows=300, seed=11)
    starts = model.valid_starts(validation, 1)
    persistence = np.mean(
        (validation.temperature_c[starts + 1] - validation.temperature_c[starts]) ** 2
    )
    assert one_step_mse(model, validation) < 0.1 * persistence


def test_training_is_reproducible_with_a_seed(data):
    subset = data.select(slice(0, 300))
    first, second = small("picnn", epochs=3), small("picnn", epochs=3)
    first.fit(subset)
    second.fit(subset)
    other = small("picnn", epochs=3, seed=5)
    other.fit(subset)
    for a, b, c in zip(first.nets, second.nets, other.nets, strict=True):
        for key, value in a.state_dict().items():
            assert torch.equal(value, b.state_dict()[key])
        assert any(not torch.equal(v, c.state_dict()[k]) for k, v in a.state_dict().items())


def test_too_little_data_is_refused(data):
    with pytest.raises(ValueError, match="need at least 20 rows"):
        small("picnn").fit(data.select(slice(0, 15)))


def test_invalid_hyperparameters():
    with pytest.raises(ValueError, match="kind"):
        IcnnModel(["a"], STEP_S, kind="cnn")
    with pytest.raises(ValueError, match="activation"):
        IcnnModel(["a"], STEP_S, activation="tanh")
    with pytest.raises(ValueError, match="hidden"):
        IcnnModel(["a"], STEP_S, hidden=())


# -- NumPy plan model (what the MPC solver evaluates) -----------------------------------------
@pytest.mark.parametrize("mode", [MODE_HEATING, MODE_COOLING])
def test_plan_model_equals_the_torch_prediction_and_its_jacobian(data, fitted, mode):
    from buildmpc_ros.core.mpc.plan_models import evaluate_with_jacobian

    model, _ = fitted
    t0, n = (300, 8) if mode == MODE_HEATING else (700, 8)
    timeline = model.timeline(data.select(slice(t0 - 1, t0 + 1)), forecast_from(data, t0, n, mode))
    plan = model.plan_model(timeline)
    rng = np.random.default_rng(3)
    for duty in (np.zeros((n, 2)), np.ones((n, 2)), rng.uniform(0, 1, (n, 2))):
        y, jac = plan.value_and_jacobian(duty)
        y_torch, jac_torch = evaluate_with_jacobian(
            lambda u: model.predict_timeline_torch(timeline, u), duty
        )
        np.testing.assert_allclose(y, y_torch, rtol=0, atol=1e-11)
        np.testing.assert_allclose(jac, jac_torch, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plan.value(duty), y, rtol=0, atol=1e-12)
        with torch.no_grad():
            np.testing.assert_allclose(
                plan(torch.tensor(duty)).numpy(),
                model.predict_timeline_torch(timeline, duty).numpy(),
                rtol=0,
                atol=1e-12,
            )
        # Rooms are predicted independently and causally: block-diagonal, lower-triangular.
        assert np.all(jac[:, 0, :, 1] == 0) and np.all(jac[:, 1, :, 0] == 0)
        assert np.all(np.triu(jac[:, 0, :, 0], 1) == 0)
        assert np.any(jac[:, 0, :, 0] != 0)


def test_plan_model_of_a_relu_network_equals_the_torch_prediction(data):
    model = small("ficnn", activation="relu", epochs=3)
    model.fit(data.select(slice(0, 300)))
    t0, n = 200, 6
    timeline = model.timeline(data.select(slice(t0 - 1, t0 + 1)), forecast_from(data, t0, n, 1))
    duty = np.random.default_rng(4).uniform(0, 1, (n, 2))
    y, jac = model.plan_model(timeline).value_and_jacobian(duty)
    tensor = torch.tensor(duty)
    expected = torch.autograd.functional.jacobian(
        lambda u: model.predict_timeline_torch(timeline, u), tensor
    )
    with torch.no_grad():
        np.testing.assert_allclose(y, model.predict_timeline_torch(timeline, tensor), atol=1e-11)
    np.testing.assert_allclose(jac, expected.numpy(), rtol=0, atol=1e-12)


def test_plan_model_rejects_a_wrong_plan(data, fitted):
    model, _ = fitted
    timeline = model.timeline(data.select(slice(99, 101)), forecast_from(data, 100, 4, 1))
    plan = model.plan_model(timeline)
    with pytest.raises(ValueError, match="duty must have shape"):
        plan.value(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="not fitted|fitted"):
        small("picnn").plan_model(timeline)
