"""Tests of the MPC control step and its fallback (buildmpc_ros.core.mpc.controller)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from buildmpc_ros.core.mpc.controller import (
    ControlInputs,
    ControllerConfig,
    MpcController,
    hysteresis_duty,
)
from buildmpc_ros.core.mpc.convex import ConvexMpcSolver
from buildmpc_ros.core.mpc.problem import MpcProblem, MpcSolution, MpcWeights
from buildmpc_ros.core.mpc.reference import solve_with_cvxopt, synthetic_prediction
from buildmpc_ros.core.types import (
    MODE_COOLING,
    MODE_HEATING,
    MODE_OFF,
    AffinePrediction,
    Dataset,
    Forecast,
)

ROOMS = ["bedroom_a", "bedroom_b", "living"]
N = 12
STEP_S = 1800.0
NOW_S = 1_700_000_000.0


def _forecast(start_s: float = NOW_S, horizon: int = N) -> Forecast:
    time_s = start_s + STEP_S * np.arange(horizon)
    return Forecast(
        time_s=time_s,
        step_s=STEP_S,
        ambient_c=np.full(horizon, 5.0),
        ghi_w_m2=np.zeros(horizon),
        supply_c=35.0,
        mode=MODE_HEATING,
    )


def _inputs(temperature=(20.0, 21.5, 22.0), age_s: float = 0.0, **kwargs) -> ControlInputs:
    values = {
        "temperature_c": np.asarray(temperature, dtype=float),
        "measurement_time_s": NOW_S - age_s,
        "forecast_time_s": NOW_S,
    }
    values.update(kwargs)
    return ControlInputs(**values)


def _problem() -> MpcProblem:
    return MpcProblem.constant(N, len(ROOMS), 21.0, 24.0)


class AffinePredictor:
    """A predictor that can be told to fail, to mimic a model fault and its end."""

    def __init__(self, seed: int = 0, mode: int = MODE_HEATING) -> None:
        self.prediction = synthetic_prediction(
            np.random.default_rng(seed), N, len(ROOMS), mode, start_c=20.0
        )
        self.fail = False
        self.calls = 0

    def __call__(self, history, forecast):
        self.calls += 1
        if self.fail:
            raise RuntimeError("leaf lookup failed")
        return self.prediction


class FailingSolver:
    """A solver whose every solve fails, with a status the controller must reject."""

    def __init__(self, status: str = "failed") -> None:
        self.status = status

    def solve(self, prediction, problem, warm_start=True) -> MpcSolution:
        shape = (problem.horizon, problem.rooms)
        return MpcSolution(
            duty=np.full(shape, 0.7),
            temperature_c=np.full(shape, 21.0),
            slack_k=np.zeros(shape),
            objective=float("nan"),
            status=self.status,
            status_text="injected",
            iterations=0,
            solve_time_s=0.0,
            solver="stub",
        )


def _controller(predictor, **kwargs) -> MpcController:
    config = ControllerConfig(
        horizon=N, step_s=STEP_S, weights=MpcWeights(1.0), max_input_age_s=3600.0
    )
    return MpcController(ROOMS, config, predictor, **kwargs)


def _assert_safe(duty: np.ndarray, duty_max: np.ndarray | None = None) -> None:
    duty_max = np.ones(len(ROOMS)) if duty_max is None else duty_max
    assert duty.shape == (len(ROOMS),)
    assert np.all(np.isfinite(duty))
    assert np.all((duty >= 0.0) & (duty <= duty_max))


# -- normal operation ------------------------------------------------------------------------
def test_normal_step_applies_the_first_step_of_the_optimal_plan() -> None:
    predictor = AffinePredictor()
    controller = _controller(predictor)
    problem = _problem()
    decision = controller.step(NOW_S, None, _forecast(), problem, MODE_HEATING, _inputs())
    assert not decision.fallback and decision.fallback_reason == ""
    assert not decision.fallback_started and not decision.recovered
    reference = solve_with_cvxopt(predictor.prediction, problem, MpcWeights(1.0))
    np.testing.assert_allclose(decision.duty, reference.duty[0], atol=1e-4)
    assert decision.solution is not None and decision.solution.status == "optimal"
    _assert_safe(decision.duty)


def test_torch_predictor_is_solved_with_the_convex_solver() -> None:
    prediction = synthetic_prediction(np.random.default_rng(4), N, len(ROOMS), MODE_HEATING)
    gain = torch.tensor(prediction.gain_c.reshape(N * 3, N * 3))
    offset = torch.tensor(prediction.offset_c)

    def predict(duty: torch.Tensor) -> torch.Tensor:
        z = (gain @ duty.reshape(-1)).reshape(N, 3)
        return offset + z + 0.2 * torch.nn.functional.softplus(z - 1.0)

    # A fixed Jacobian method and no time limit keep both solves on the same numerical path.
    solver = ConvexMpcSolver(N, 3, MpcWeights(1.0), jacobian="vmap")
    controller = _controller(lambda history, forecast: predict, convex_solver=solver)
    problem = _problem()
    decision = controller.step(NOW_S, None, _forecast(), problem, MODE_HEATING, _inputs())
    direct = ConvexMpcSolver(N, 3, MpcWeights(1.0), jacobian="vmap").solve(predict, problem)
    assert not decision.fallback, decision.fallback_reason
    assert decision.solution.solver == "ccp-slsqp"
    np.testing.assert_allclose(decision.duty, direct.duty[0], atol=1e-6)


def test_mode_off_closes_every_valve_without_fallback() -> None:
    predictor = AffinePredictor()
    decision = _controller(predictor).step(NOW_S, None, _forecast(), _problem(), MODE_OFF)
    np.testing.assert_array_equal(decision.duty, 0.0)
    assert not decision.fallback and decision.solution is None
    assert predictor.calls == 0


def test_start_up_default_mode_is_a_flagged_fallback_then_the_mpc_runs() -> None:
    predictor = AffinePredictor()
    controller = _controller(predictor)
    first = controller.step(
        NOW_S, None, _forecast(), _problem(), MODE_OFF, _inputs(), mode_known=False
    )
    assert first.fallback and first.fallback_started and "mode unknown" in first.fallback_reason
    np.testing.assert_array_equal(first.duty, 0.0)  # no mode: no heat or cold on a guess
    assert predictor.calls == 0
    later = controller.step(NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs())
    assert not later.fallback and later.recovered


def test_mode_is_metered_only_once_the_history_holds_an_energy_estimate() -> None:
    from buildmpc_ros.core.mpc.policy import mode_is_metered

    def history(energy: float, supply: float, mode: int) -> Dataset:
        return Dataset(
            room_names=ROOMS,
            step_s=STEP_S,
            time_s=np.array([NOW_S]),
            temperature_c=np.full((1, 3), 21.0),
            energy_j=np.full((1, 3), energy),
            duty=np.full((1, 3), np.nan),
            supply_c=np.array([supply]),
            mode=np.array([mode]),
            ambient_c=np.array([0.0]),
            ghi_w_m2=np.array([0.0]),
        )

    assert not mode_is_metered(history(np.nan, np.nan, MODE_OFF), MODE_OFF)
    assert mode_is_metered(history(0.0, 30.0, MODE_OFF), MODE_OFF)  # metered off
    assert mode_is_metered(history(np.nan, np.nan, MODE_OFF), MODE_HEATING)


def test_inputs_are_read_from_a_dataset_history() -> None:
    k = 4
    history = Dataset(
        room_names=ROOMS,
        step_s=STEP_S,
        time_s=NOW_S - STEP_S * np.arange(k)[::-1],
        temperature_c=np.full((k, 3), 21.0),
        ambient_c=np.zeros(k),
        ghi_w_m2=np.zeros(k),
        energy_j=np.zeros((k, 3)),
        duty=np.zeros((k, 3)),
        supply_c=np.full(k, 35.0),
        mode=np.full(k, MODE_HEATING),
    )
    controller = _controller(AffinePredictor())
    assert not controller.step(NOW_S, history, _forecast(), _problem(), MODE_HEATING).fallback
    history.temperature_c[-1, 2] = np.nan
    decision = controller.step(NOW_S, history, _forecast(), _problem(), MODE_HEATING)
    assert decision.fallback and "living" in decision.fallback_reason
    late = controller.step(NOW_S + 7200.0, history, _forecast(), _problem(), MODE_HEATING)
    assert late.fallback
    # Without inputs and without a Dataset history there is nothing to check: fall back.
    blind = controller.step(NOW_S, None, None, _problem(), MODE_HEATING)
    assert blind.fallback and "missing inputs" in blind.fallback_reason


# -- fallback and recovery -------------------------------------------------------------------
def test_predictor_exception_falls_back_and_recovers_on_the_next_good_step() -> None:
    predictor = AffinePredictor()
    controller = _controller(predictor)
    problem, forecast = _problem(), _forecast()
    assert not controller.step(NOW_S, None, forecast, problem, MODE_HEATING, _inputs()).fallback

    predictor.fail = True
    first = controller.step(NOW_S, None, forecast, problem, MODE_HEATING, _inputs())
    assert first.fallback and first.fallback_started and not first.recovered
    assert first.fallback_reason == "predictor raised RuntimeError: leaf lookup failed"
    _assert_safe(first.duty)
    second = controller.step(NOW_S, None, forecast, problem, MODE_HEATING, _inputs())
    assert second.fallback and not second.fallback_started  # logged once at onset
    assert controller.in_fallback

    predictor.fail = False
    back = controller.step(NOW_S, None, forecast, problem, MODE_HEATING, _inputs())
    assert not back.fallback and back.recovered and not back.fallback_started
    again = controller.step(NOW_S, None, forecast, problem, MODE_HEATING, _inputs())
    assert not again.recovered


@pytest.mark.parametrize("status", ["failed", "time_limit"])
def test_solver_failure_falls_back(status: str) -> None:
    controller = _controller(AffinePredictor(), affine_solver=FailingSolver(status))
    decision = controller.step(NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs())
    assert decision.fallback and decision.fallback_started
    assert f"solver status {status}" in decision.fallback_reason
    assert decision.solution is not None and decision.solution.status == status
    # The rejected plan (0.7) is not applied: the fallback law is.
    np.testing.assert_array_equal(decision.duty, [1.0, 0.0, 0.0])


def test_solver_exception_falls_back() -> None:
    class Raising:
        def solve(self, prediction, problem, warm_start=True):
            raise ArithmeticError("factorisation failed")

    controller = _controller(AffinePredictor(), affine_solver=Raising())
    decision = controller.step(NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs())
    assert decision.fallback
    assert decision.fallback_reason == "solver raised ArithmeticError: factorisation failed"


@pytest.mark.parametrize(
    ("inputs", "fragment"),
    [
        (_inputs(age_s=3601.0), "stale measurement"),
        (_inputs(forecast_time_s=NOW_S - 4000.0), "stale forecast"),
        (_inputs(energy_time_s=NOW_S - 9000.0), "stale energy estimate"),
        (_inputs(temperature=(20.0, np.nan, 22.0)), "missing temperature in bedroom_b"),
        (_inputs(temperature=(20.0, 21.0)), "measurement is for 2 rooms"),
        (_inputs(measurement_time_s=float("nan")), "missing measurement time"),
    ],
)
def test_bad_inputs_fall_back_without_calling_the_model(inputs, fragment) -> None:
    predictor = AffinePredictor()
    decision = _controller(predictor).step(
        NOW_S, None, _forecast(), _problem(), MODE_HEATING, inputs
    )
    assert decision.fallback and fragment in decision.fallback_reason
    assert predictor.calls == 0
    _assert_safe(decision.duty)


def test_invalid_clock_falls_back() -> None:
    decision = _controller(AffinePredictor()).step(
        float("nan"), None, _forecast(), _problem(), MODE_HEATING, _inputs()
    )
    assert decision.fallback and "invalid current time" in decision.fallback_reason


def test_stale_then_fresh_inputs_recover() -> None:
    controller = _controller(AffinePredictor())
    stale = controller.step(
        NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs(age_s=5000.0)
    )
    assert stale.fallback and stale.fallback_started
    fresh = controller.step(NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs())
    assert not fresh.fallback and fresh.recovered


def test_short_or_broken_forecast_falls_back() -> None:
    controller = _controller(AffinePredictor())
    short = controller.step(
        NOW_S, None, _forecast(horizon=N - 2), _problem(), MODE_HEATING, _inputs()
    )
    assert short.fallback and "forecast covers" in short.fallback_reason
    broken = _forecast()
    broken.ambient_c[3] = np.nan
    decision = controller.step(NOW_S, None, broken, _problem(), MODE_HEATING, _inputs())
    assert decision.fallback and "non-finite" in decision.fallback_reason


def test_model_that_does_not_match_the_rooms_falls_back() -> None:
    two_rooms = synthetic_prediction(np.random.default_rng(1), N, 2, MODE_HEATING)
    decision = _controller(lambda h, f: two_rooms).step(
        NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs()
    )
    assert decision.fallback and "model does not match" in decision.fallback_reason
    short = AffinePrediction(
        offset_c=np.full((N - 1, 3), 20.0), gain_c=np.zeros((N - 1, 3, N - 1, 3))
    )
    decision = _controller(lambda h, f: short).step(
        NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs()
    )
    assert decision.fallback and "model does not match" in decision.fallback_reason
    torch_wrong = _controller(lambda h, f: lambda u: u[:, :2]).step(
        NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs()
    )
    assert torch_wrong.fallback and "solver raised ValueError" in torch_wrong.fallback_reason
    unsupported = _controller(lambda h, f: "not a model").step(
        NOW_S, None, _forecast(), _problem(), MODE_HEATING, _inputs()
    )
    assert unsupported.fallback and "predictor returned str" in unsupported.fallback_reason


def test_configuration_errors_raise() -> None:
    controller = _controller(AffinePredictor())
    with pytest.raises(ValueError, match="problem"):
        controller.step(NOW_S, None, _forecast(), MpcProblem.constant(N, 2, 21, 24), 1)
    with pytest.raises(ValueError, match="mode"):
        controller.step(NOW_S, None, _forecast(), _problem(), 7, _inputs())
    with pytest.raises(ValueError):
        ControllerConfig(horizon=0)
    with pytest.raises(ValueError):
        ControllerConfig(horizon=4, band_k=0.0)
    with pytest.raises(ValueError):
        MpcController(["a", "a"], ControllerConfig(horizon=4), AffinePredictor())


# -- the fallback law ------------------------------------------------------------------------
def test_heating_hysteresis_sequence() -> None:
    lower, upper, band = np.array([21.0]), np.array([24.0]), 1.0
    duty_max = np.array([0.8])
    state = None
    expected = [
        (21.2, 0.8),  # first step of the episode, lower half of the band: on
        (21.8, 0.8),  # inside the band: keep on
        (22.0, 0.0),  # at lower + band: off
        (21.5, 0.0),  # inside the band: keep off
        (20.9, 0.8),  # below the bound: on
        (float("nan"), 0.0),  # no measurement: off
    ]
    for temperature, duty in expected:
        out, state = hysteresis_duty(
            np.array([temperature]), lower, upper, MODE_HEATING, band, state, duty_max
        )
        assert out[0] == duty, temperature
    out, _ = hysteresis_duty(np.array([21.7]), lower, upper, MODE_HEATING, band, None, duty_max)
    assert out[0] == 0.0  # first step, upper half of the band: off


def test_cooling_hysteresis_sequence() -> None:
    lower, upper, band = np.array([21.0]), np.array([24.0]), 1.0
    ones = np.ones(1)
    state = None
    for temperature, duty in [(23.8, 1.0), (23.2, 1.0), (23.0, 0.0), (23.9, 0.0), (24.1, 1.0)]:
        out, state = hysteresis_duty(
            np.array([temperature]), lower, upper, MODE_COOLING, band, state, ones
        )
        assert out[0] == duty, temperature
    # Without a finite bound nothing is sent.
    out, _ = hysteresis_duty(
        np.array([30.0]), lower, np.array([np.inf]), MODE_COOLING, band, None, ones
    )
    assert out[0] == 0.0


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    temperature=st.lists(
        st.one_of(st.floats(-50, 80), st.just(float("nan"))), min_size=3, max_size=3
    ),
    lower=st.floats(10, 25),
    width=st.floats(0, 10),
    band=st.floats(0.01, 5),
    mode=st.sampled_from([MODE_OFF, MODE_HEATING, MODE_COOLING]),
    duty_max=st.lists(st.floats(0, 1), min_size=3, max_size=3),
    previous=st.one_of(st.none(), st.lists(st.booleans(), min_size=3, max_size=3)),
)
def test_fallback_duty_is_always_finite_and_within_limits(
    temperature, lower, width, band, mode, duty_max, previous
) -> None:
    duty, on = hysteresis_duty(
        np.array(temperature),
        np.full(3, lower),
        np.full(3, lower + width),
        mode,
        band,
        None if previous is None else np.array(previous),
        np.array(duty_max),
    )
    assert np.all(np.isfinite(duty))
    assert np.all((duty >= 0.0) & (duty <= np.array(duty_max)))
    assert not np.any(on[np.isnan(temperature)])


def test_fallback_respects_duty_max() -> None:
    predictor = AffinePredictor()
    predictor.fail = True
    problem = MpcProblem(
        np.full((N, 3), 21.0), np.full((N, 3), 24.0), duty_max=np.array([0.5, 1.0, 0.0])
    )
    decision = _controller(predictor).step(
        NOW_S, None, _forecast(), problem, MODE_HEATING, _inputs(temperature=(18, 18, 18))
    )
    np.testing.assert_array_equal(decision.duty, [0.5, 1.0, 0.0])
