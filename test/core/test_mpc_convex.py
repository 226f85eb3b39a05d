"""Tests of the ICNN MPC solver (buildmpc_ros.core.mpc.convex) and of the torch plan models it
evaluates (buildmpc_ros.core.mpc.plan_models).

References, all independent of the solver under test: CVXOPT's QP solver for linear models,
a scalar root-finder for separable models, CVXOPT's convex nonlinear solver (``solvers.cp``,
with hand-written derivatives) for the convex cooling problem, multi-start SLSQP on the
original (non-linearised) problem, and COBYLA.
"""

from __future__ import annotations

import time

import cvxopt
import numpy as np
import pytest
import torch
from cvxopt import solvers
from scipy.optimize import brentq, minimize
from torch.nn import functional as F  # noqa: N812 - the usual torch alias
from two_rooms import two_room_dataset

from buildmpc_ros.core.mpc.convex import ConvexMpcSolver, solve_with_cobyla
from buildmpc_ros.core.mpc.plan_models import (
    JACOBIAN_METHODS,
    evaluate_with_jacobian,
    fastest_jacobian_method,
)
from buildmpc_ros.core.mpc.problem import MpcProblem, MpcWeights, evaluate_plan
from buildmpc_ros.core.mpc.reference import solve_with_cvxopt, synthetic_prediction
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, AffinePrediction

OBJECTIVE_RTOL = 1e-5


def _close(a: float, b: float, rtol: float = OBJECTIVE_RTOL) -> bool:
    return abs(a - b) <= rtol * max(1.0, abs(b))


def affine_predict(prediction: AffinePrediction):
    """The affine prediction as a torch function (a linear model is convex)."""
    n, r = prediction.offset_c.shape
    gain = torch.tensor(prediction.gain_c.reshape(n * r, n * r))
    offset = torch.tensor(prediction.offset_c)

    def predict(duty: torch.Tensor) -> torch.Tensor:
        return offset + (gain @ duty.reshape(-1)).reshape(n, r)

    return predict


def softplus_predict(prediction: AffinePrediction, sign: int, alpha=0.5, beta=3.0, c=1.0):
    """``y = o + z + alpha/beta (softplus(beta z - c) - softplus(-c))``, ``z = |G| (sign u)``.

    Convex non-decreasing in the signed input ``sign * u``: heating ``sign=+1``, cooling -1.
    """
    n, r = prediction.offset_c.shape
    a = torch.tensor(np.abs(prediction.gain_c).reshape(n * r, n * r))
    offset = torch.tensor(prediction.offset_c.ravel())
    base = float(F.softplus(torch.tensor(-c)))

    def predict(duty: torch.Tensor) -> torch.Tensor:
        z = a.to(duty.dtype) @ (sign * duty.reshape(-1))
        y = offset.to(duty.dtype) + z + alpha / beta * (F.softplus(beta * z - c) - base)
        return y.reshape(n, r)

    return predict


class TinyIcnn(torch.nn.Module):
    """A two-layer fully input-convex network, non-decreasing in its input (weights >= 0)."""

    def __init__(self, size: int, hidden: int, seed: int) -> None:
        super().__init__()
        gen = torch.Generator().manual_seed(seed)
        self.w0 = torch.nn.Parameter(torch.rand(hidden, size, generator=gen, dtype=torch.float64))
        self.b0 = torch.nn.Parameter(torch.randn(hidden, generator=gen, dtype=torch.float64))
        self.wz = torch.nn.Parameter(torch.rand(hidden, hidden, generator=gen, dtype=torch.float64))
        self.w1 = torch.nn.Parameter(torch.rand(hidden, size, generator=gen, dtype=torch.float64))
        self.wo = torch.nn.Parameter(
            0.3 * torch.rand(size, hidden, generator=gen, dtype=torch.float64)
        )
        self.skip = torch.nn.Parameter(
            0.3 * torch.rand(size, size, generator=gen, dtype=torch.float64)
        )
        self.offset = torch.nn.Parameter(
            20.0 + torch.rand(size, generator=gen, dtype=torch.float64)
        )

    def forward(self, s: torch.Tensor) -> torch.Tensor:
        # Non-negative weights on every path keep the output convex and non-decreasing.
        z1 = F.softplus(self.w0.clamp(min=0) @ s + self.b0)
        z2 = F.softplus(self.wz.clamp(min=0) @ z1 + self.w1.clamp(min=0) @ s - 2.0)
        return self.offset + self.wo.clamp(min=0) @ z2 + self.skip.clamp(min=0) @ s


def icnn_predict(net: TinyIcnn, n: int, r: int, sign: int):
    def predict(duty: torch.Tensor) -> torch.Tensor:
        return net(sign * duty.reshape(-1)).reshape(n, r)

    return predict


def multistart_reference(predict, problem, weights, starts: int, seed: int) -> float:
    """Best objective of SLSQP on the original problem (exact, non-linearised constraints)."""
    n, r = problem.horizon, problem.rooms
    nr = n * r
    lam = weights.slack_weight
    rw = np.tile(weights.input_weight_per_room(r), n)
    lower, upper = problem.lower_c.ravel(), problem.upper_c.ravel()

    def y_and_j(x):
        return evaluate_with_jacobian(predict, x[:nr].reshape(n, r))

    def cons(x):
        y, _ = y_and_j(x)
        y = y.ravel()
        return np.concatenate([y + x[nr:] - lower, upper + x[nr:] - y])

    def cons_jac(x):
        _, j = y_and_j(x)
        j = j.reshape(nr, nr)
        eye = np.eye(nr)
        return np.vstack([np.hstack([j, eye]), np.hstack([-j, eye])])

    rng = np.random.default_rng(seed)
    best = np.inf
    for _ in range(starts):
        u0 = rng.uniform(0, 1, nr)
        y0, _ = y_and_j(np.concatenate([u0, np.zeros(nr)]))
        s0, _ = evaluate_plan(u0.reshape(n, r), y0, problem, weights)
        res = minimize(
            lambda x: np.dot(rw, x[:nr] ** 2) / lam + np.sum(x[nr:]),
            np.concatenate([u0, s0.ravel()]),
            jac=lambda x: np.concatenate([2 * rw * x[:nr] / lam, np.ones(nr)]),
            method="SLSQP",
            bounds=[(0, 1)] * nr + [(0, None)] * nr,
            constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
            options={"ftol": 1e-12, "maxiter": 1000},
        )
        u = np.clip(res.x[:nr], 0, 1).reshape(n, r)
        y, _ = y_and_j(np.concatenate([u.ravel(), np.zeros(nr)]))
        _, obj = evaluate_plan(u, y, problem, weights)
        best = min(best, obj)
    return best


# -- gradients -------------------------------------------------------------------------------
@pytest.mark.parametrize("sign", [1, -1])
def test_jacobian_matches_finite_differences(sign: int) -> None:
    n, r = 4, 2
    predict = icnn_predict(TinyIcnn(n * r, 6, seed=1), n, r, sign)
    rng = np.random.default_rng(0)
    duty = rng.uniform(0.1, 0.9, (n, r))
    y, jac = evaluate_with_jacobian(predict, duty)
    h = 1e-6
    fd = np.zeros((n, r, n, r))
    for j in range(n):
        for m in range(r):
            e = np.zeros((n, r))
            e[j, m] = h
            with torch.no_grad():
                up = predict(torch.tensor(duty + e)).numpy()
                dn = predict(torch.tensor(duty - e)).numpy()
            fd[:, :, j, m] = (up - dn) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-8)
    with torch.no_grad():
        np.testing.assert_allclose(y, predict(torch.tensor(duty)).numpy())
    # Monotone in the signed input: heating raises, cooling lowers every temperature.
    assert np.all(sign * jac >= 0)


def test_jacobian_falls_back_for_modules_that_vmap_cannot_trace() -> None:
    prediction = synthetic_prediction(np.random.default_rng(2), 4, 2, MODE_HEATING)
    plain = softplus_predict(prediction, 1)

    def in_place(duty: torch.Tensor) -> torch.Tensor:
        out = torch.zeros(4, 2, dtype=duty.dtype)
        out[:] = plain(duty)  # writing into a fresh tensor defeats vmap, not autograd
        return out

    duty = np.full((4, 2), 0.4)
    y1, j1 = evaluate_with_jacobian(plain, duty)
    y2, j2 = evaluate_with_jacobian(in_place, duty)
    np.testing.assert_allclose(y1, y2)
    np.testing.assert_allclose(j1, j2, rtol=1e-12, atol=1e-14)


def test_jacobian_methods_agree_and_auto_picks_one() -> None:
    n, r = 4, 2
    predict = icnn_predict(TinyIcnn(n * r, 6, seed=2), n, r, 1)
    duty = np.full((n, r), 0.3)
    y1, j1 = evaluate_with_jacobian(predict, duty, method="vmap")
    y2, j2 = evaluate_with_jacobian(predict, duty, method="loop")
    np.testing.assert_allclose(y1, y2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(j1, j2, rtol=1e-12, atol=1e-14)
    assert fastest_jacobian_method(predict, duty) in JACOBIAN_METHODS
    with pytest.raises(ValueError, match="method"):
        evaluate_with_jacobian(predict, duty, method="forward")
    solver = ConvexMpcSolver(n, r, MpcWeights(1.0))
    assert solver.jacobian is None
    solver.solve(predict, MpcProblem.constant(n, r, 21.0, 24.0))
    assert solver.jacobian in JACOBIAN_METHODS
    with pytest.raises(ValueError, match="jacobian"):
        ConvexMpcSolver(n, r, MpcWeights(1.0), jacobian="numeric")


def test_wrong_output_shape_is_rejected() -> None:
    with pytest.raises(ValueError, match="predict must map"):
        evaluate_with_jacobian(lambda u: u.sum(dim=1), np.zeros((3, 2)))


# -- optimality against references -----------------------------------------------------------
@pytest.mark.parametrize("mode", [MODE_HEATING, MODE_COOLING])
@pytest.mark.parametrize("input_weight", [0.0, 1.0])
def test_linear_model_matches_cvxopt_qp(mode: int, input_weight: float) -> None:
    rng = np.random.default_rng(4)
    start = 19.5 if mode == MODE_HEATING else 26.0
    prediction = synthetic_prediction(rng, 12, 2, mode, start_c=start)
    problem = MpcProblem.constant(12, 2, 21.0, 24.0)
    weights = MpcWeights(input_weight)
    solution = ConvexMpcSolver(12, 2, weights).solve(affine_predict(prediction), problem)
    reference = solve_with_cvxopt(prediction, problem, weights)
    assert solution.status == "optimal", solution.status_text
    assert _close(solution.objective, reference.objective), (
        solution.objective,
        reference.objective,
    )
    if input_weight > 0:
        np.testing.assert_allclose(solution.duty, reference.duty, atol=1e-4)
    np.testing.assert_allclose(solution.temperature_c, prediction.temperatures(solution.duty))


@pytest.mark.parametrize("mode", [MODE_HEATING, MODE_COOLING])
def test_separable_nonlinear_model_matches_root_finding(mode: int) -> None:
    # y[k, i] depends on u[k, i] only, so the optimum of each entry is where the binding
    # bound is met exactly (the slack price lambda exceeds the marginal input cost).
    n, r = 6, 2
    rng = np.random.default_rng(8)
    a = rng.uniform(0.5, 1.5, (n, r))
    base = (
        rng.uniform(19.0, 20.5, (n, r)) if mode == MODE_HEATING else rng.uniform(24.5, 26.0, (n, r))
    )
    base[1, 0] = 17.0 if mode == MODE_HEATING else 28.0  # out of reach even at full duty
    sign = 1.0 if mode == MODE_HEATING else -1.0
    at, bt = torch.tensor(a), torch.tensor(base)

    def predict(duty: torch.Tensor) -> torch.Tensor:
        s = sign * duty
        return (
            bt + at * s + 0.8 * (F.softplus(3.0 * s - 1.0) - float(F.softplus(torch.tensor(-1.0))))
        )

    def scalar(k, i, u):
        with torch.no_grad():
            d = torch.zeros(n, r, dtype=torch.float64)
            d[k, i] = u
            return float(predict(d)[k, i])

    problem = MpcProblem.constant(n, r, 21.0, 24.0)
    weights = MpcWeights(1.0, 100.0)
    expected = np.zeros((n, r))
    expected_slack = np.zeros((n, r))
    target = 21.0 if mode == MODE_HEATING else 24.0
    for k in range(n):
        for i in range(r):

            def gap(u, k=k, i=i):
                return scalar(k, i, u) - target

            if gap(0.0) * gap(1.0) < 0:
                expected[k, i] = brentq(gap, 0.0, 1.0, xtol=1e-14)
            else:  # the bound cannot be met: full duty, the rest is slack
                expected[k, i] = 1.0
                expected_slack[k, i] = abs(gap(1.0))
    assert 0 < np.count_nonzero(expected_slack) < n * r  # both kinds of entries occur
    solution = ConvexMpcSolver(n, r, weights).solve(predict, problem)
    assert solution.status == "optimal", solution.status_text
    np.testing.assert_allclose(solution.duty, expected, atol=1e-6)
    np.testing.assert_allclose(solution.slack_k, expected_slack, atol=1e-6)


def _cvxopt_cp_cooling(prediction, problem, weights, alpha=0.5, beta=3.0, c=1.0):
    """Solve the convex cooling problem (upper bounds only) for ``softplus_predict`` with CP."""
    n, r = prediction.offset_c.shape
    nr = n * r
    a = np.abs(prediction.gain_c).reshape(nr, nr)
    o = prediction.offset_c.ravel()
    hi = problem.upper_c.ravel()
    lam = weights.slack_weight
    rw = np.tile(weights.input_weight_per_room(r), n)
    base = np.logaddexp(0.0, -c)

    def model(u):
        z = a @ (-u)
        sig = 1.0 / (1.0 + np.exp(-(beta * z - c)))
        y = o + z + alpha / beta * (np.logaddexp(0.0, beta * z - c) - base)
        jac = -(1.0 + alpha * sig)[:, None] * a  # dy/du
        curv = alpha * beta * sig * (1.0 - sig)  # d2y/dz2 (diagonal)
        return y, jac, curv

    def f(x=None, z=None):
        if x is None:
            x0 = np.concatenate([np.full(nr, 0.5), np.zeros(nr)])
            y0, _, _ = model(x0[:nr])
            x0[nr:] = np.maximum(0.0, y0 - hi) + 1.0
            return nr, cvxopt.matrix(x0)
        x = np.asarray(x).ravel()
        u, eps = x[:nr], x[nr:]
        y, jac, curv = model(u)
        fx = np.concatenate([[np.dot(rw, u**2) / lam + eps.sum()], y - eps - hi])
        df = np.zeros((1 + nr, 2 * nr))
        df[0, :nr] = 2 * rw * u / lam
        df[0, nr:] = 1.0
        df[1:, :nr] = jac
        df[1:, nr:] = -np.eye(nr)
        if z is None:
            return cvxopt.matrix(fx), cvxopt.matrix(df)
        zz = np.asarray(z).ravel()
        h = np.zeros((2 * nr, 2 * nr))
        h[:nr, :nr] = zz[0] * np.diag(2 * rw / lam) + a.T @ (a * (zz[1:] * curv)[:, None])
        return cvxopt.matrix(fx), cvxopt.matrix(df), cvxopt.matrix(h)

    g = np.vstack(
        [
            np.hstack([-np.eye(nr), np.zeros((nr, nr))]),
            np.hstack([np.eye(nr), np.zeros((nr, nr))]),
            np.hstack([np.zeros((nr, nr)), -np.eye(nr)]),
        ]
    )
    h = np.concatenate([np.zeros(nr), np.ones(nr), np.zeros(nr)])
    result = solvers.cp(
        f,
        G=cvxopt.matrix(g),
        h=cvxopt.matrix(h),
        options={"show_progress": False, "abstol": 1e-10, "reltol": 1e-10, "feastol": 1e-10},
    )
    assert result["status"] == "optimal", result["status"]
    u = np.clip(np.asarray(result["x"]).ravel()[:nr], 0, 1).reshape(n, r)
    with torch.no_grad():
        y = softplus_predict(prediction, -1, alpha, beta, c)(torch.tensor(u)).numpy()
    return evaluate_plan(u, y, problem, weights)[1], u


def test_convex_cooling_problem_matches_cvxopt_cp() -> None:
    rng = np.random.default_rng(12)
    prediction = synthetic_prediction(rng, 8, 2, MODE_COOLING, start_c=25.5)
    problem = MpcProblem(np.full((8, 2), -np.inf), np.full((8, 2), 24.0))
    weights = MpcWeights(1.0, 100.0)
    reference, ref_duty = _cvxopt_cp_cooling(prediction, problem, weights)
    solution = ConvexMpcSolver(8, 2, weights).solve(softplus_predict(prediction, -1), problem)
    assert solution.status == "optimal", solution.status_text
    assert solution.iterations > 0
    assert _close(solution.objective, reference, 1e-6), (solution.objective, reference)
    np.testing.assert_allclose(solution.duty, ref_duty, atol=1e-4)


@pytest.mark.parametrize("mode", [MODE_HEATING, MODE_COOLING])
def test_coupled_icnn_matches_multistart_reference(mode: int) -> None:
    n, r = 5, 2
    sign = 1 if mode == MODE_HEATING else -1
    net = TinyIcnn(n * r, 8, seed=3)
    predict = icnn_predict(net, n, r, sign)
    with torch.no_grad():
        free = net(torch.zeros(n * r, dtype=torch.float64)).reshape(n, r).numpy()
    # Bounds that bind: heating must lift the free response, cooling must lower it.
    if mode == MODE_HEATING:
        lower, upper = free + 0.8, free + 3.0
    else:
        lower, upper = free - 3.0, free - 0.5
    problem = MpcProblem(lower, upper)
    weights = MpcWeights(1.0, 100.0)
    solution = ConvexMpcSolver(n, r, weights).solve(predict, problem)
    reference = multistart_reference(predict, problem, weights, starts=6, seed=1)
    assert solution.status == "optimal", solution.status_text
    assert solution.objective <= reference * (1 + 1e-6) + 1e-9
    assert _close(solution.objective, reference, 1e-5), (solution.objective, reference)
    # Every reported plan is feasible for the true (non-linearised) constraints.
    y = solution.temperature_c
    assert np.all(y + solution.slack_k >= lower - 1e-9)
    assert np.all(y - solution.slack_k <= upper + 1e-9)


def test_ccp_is_faster_than_cobyla_and_agrees(capsys) -> None:
    rng = np.random.default_rng(21)
    prediction = synthetic_prediction(rng, 4, 2, MODE_HEATING, start_c=20.0)
    predict = softplus_predict(prediction, 1)
    problem = MpcProblem.constant(4, 2, 21.0, 24.0)
    weights = MpcWeights(1.0, 100.0)
    ConvexMpcSolver(4, 2, weights).solve(predict, problem)  # torch's one-time start-up
    start = time.perf_counter()
    ccp = ConvexMpcSolver(4, 2, weights).solve(predict, problem)
    ccp_s = time.perf_counter() - start
    start = time.perf_counter()
    cobyla = solve_with_cobyla(predict, problem, weights, tol=1e-7)
    cobyla_s = time.perf_counter() - start
    assert ccp.status == "optimal"
    assert cobyla.solver == "cobyla" and cobyla.status in ("optimal", "inaccurate")
    assert ccp.objective <= cobyla.objective * (1 + 1e-6) + 1e-9
    assert _close(cobyla.objective, ccp.objective, 1e-4)
    with capsys.disabled():
        print(
            f"\n[N=4 R=2] ccp-slsqp {ccp_s * 1e3:.1f} ms ({ccp.iterations} SLSQP iterations), "
            f"cobyla {cobyla_s * 1e3:.1f} ms ({cobyla.iterations} evaluations)"
        )


# -- behaviour ---------------------------------------------------------------------------------
def test_warm_start_reaches_the_same_optimum() -> None:
    rng = np.random.default_rng(30)
    prediction = synthetic_prediction(rng, 8, 2, MODE_HEATING, start_c=20.0)
    predict = softplus_predict(prediction, 1)
    problem = MpcProblem.constant(8, 2, 21.0, 24.0)
    solver = ConvexMpcSolver(8, 2, MpcWeights(1.0))
    first = solver.solve(predict, problem)
    second = solver.solve(predict, problem, warm_start=True)
    cold = ConvexMpcSolver(8, 2, MpcWeights(1.0)).solve(predict, problem, warm_start=False)
    assert first.status == second.status == cold.status == "optimal"
    assert _close(second.objective, cold.objective, 1e-6)


def test_time_limit_returns_a_finite_plan() -> None:
    prediction = synthetic_prediction(np.random.default_rng(31), 12, 3, MODE_HEATING)
    problem = MpcProblem.constant(12, 3, 21.0, 24.0)
    solver = ConvexMpcSolver(12, 3, MpcWeights(1.0), time_limit_s=1e-9)
    solution = solver.solve(softplus_predict(prediction, 1), problem)
    assert solution.status == "time_limit"
    assert np.all(np.isfinite(solution.duty))
    assert np.all((solution.duty >= 0) & (solution.duty <= 1))


def test_non_finite_model_fails() -> None:
    problem = MpcProblem.constant(3, 1, 21.0, 24.0)
    solution = ConvexMpcSolver(3, 1, MpcWeights(1.0)).solve(lambda u: u * float("nan"), problem)
    assert solution.status == "failed"
    assert not solution.usable


def test_solver_rejects_wrong_problem_shape() -> None:
    with pytest.raises(ValueError, match="problem"):
        ConvexMpcSolver(3, 2, MpcWeights()).solve(lambda u: u, MpcProblem.constant(3, 1, 0, 1))


# -- trained ICNN models: the NumPy plan model against torch autograd and COBYLA --------------
ICNN_STEP_S = 1800.0


@pytest.fixture(scope="module")
def icnn_history():
    """Two neighbouring rooms with first-order physics under random heating."""
    return two_room_dataset(700, open_share=0.6)


@pytest.fixture(scope="module", params=["picnn", "ficnn"])
def trained_icnn(request, icnn_history):
    from buildmpc_ros.core.models.icnn import IcnnModel

    model = IcnnModel(
        ["a", "b"],
        ICNN_STEP_S,
        kind=request.param,
        hidden=(10, 10),
        epochs=25,
        patience=10,
        batch_size=128,
        seed=4,
    )
    model.fit(icnn_history)
    return model


def _icnn_instant(model, data, row: int, n: int):
    """Plan model, torch function and a comfort problem whose lower bound binds at ``row``."""
    from buildmpc_ros.core.types import Forecast

    forecast = Forecast(
        time_s=data.time_s[row : row + n],
        step_s=data.step_s,
        ambient_c=data.ambient_c[row + 1 : row + n + 1],
        ghi_w_m2=data.ghi_w_m2[row + 1 : row + n + 1],
        supply_c=35.0,
        mode=MODE_HEATING,
    )
    timeline = model.timeline(data.select(slice(row - model.lags + 1, row + 1)), forecast)
    plan = model.plan_model(timeline)
    free = plan.value(np.zeros((n, 2)))
    # Above the free response (heating needed), below the response at full duty except in
    # the first step (a slack that no plan avoids, so the optimum costs something at R = 0).
    full = plan.value(np.ones((n, 2)))
    lower = free + 0.6 * (full - free)
    lower[0] = full[0] + 0.3
    problem = MpcProblem(lower, lower + 2.5)
    return plan, (lambda duty: model.predict_timeline_torch(timeline, duty)), problem


@pytest.mark.parametrize("input_weight", [0.0, 1.0])
def test_trained_icnn_plan_model_matches_autograd_and_cobyla(
    trained_icnn, icnn_history, input_weight, capsys
) -> None:
    n = 6
    weights = MpcWeights(input_weight, 100.0)
    for row in (420,) if input_weight == 0 else (150, 420):
        plan, torch_predict, problem = _icnn_instant(trained_icnn, icnn_history, row, n)
        start = time.perf_counter()
        new = ConvexMpcSolver(n, 2, weights).solve(plan, problem)
        new_s = time.perf_counter() - start
        start = time.perf_counter()
        old = ConvexMpcSolver(n, 2, weights).solve(torch_predict, problem)
        old_s = time.perf_counter() - start
        cobyla = solve_with_cobyla(plan, problem, weights, tol=1e-8)
        assert new.status == old.status == "optimal", (new.status_text, old.status_text)
        assert new.objective > 0 and new.duty.max() > 0.1  # the lower bound binds
        assert _close(new.objective, old.objective, 1e-6), (new.objective, old.objective)
        assert new.objective <= cobyla.objective * (1 + 1e-6) + 1e-9
        assert _close(new.objective, cobyla.objective, 1e-4), (new.objective, cobyla.objective)
        # The reported plan is priced on the torch prediction and meets the true bounds.
        with torch.no_grad():
            y = torch_predict(torch.tensor(new.duty)).numpy()
        np.testing.assert_allclose(new.temperature_c, y, rtol=0, atol=1e-10)
        assert np.all(y + new.slack_k >= problem.lower_c - 1e-9)
        assert np.all(y - new.slack_k <= problem.upper_c + 1e-9)
        with capsys.disabled():
            print(
                f"\n[{trained_icnn.kind} R={input_weight:g} row {row}] plan model "
                f"{new_s * 1e3:.0f} ms, torch autograd {old_s * 1e3:.0f} ms, "
                f"objective {new.objective:.6g} (COBYLA {cobyla.objective:.6g})"
            )


def test_trained_icnn_ccp_cost_never_rises_and_stays_feasible(trained_icnn, icnn_history):
    n = 6
    plan, _, problem = _icnn_instant(trained_icnn, icnn_history, 300, n)
    weights = MpcWeights(1.0, 100.0)
    start = np.full((n, 2), 0.05)  # far from the optimum: several linearisations
    objectives = []
    for limit in range(1, 6):
        solver = ConvexMpcSolver(n, 2, weights, max_ccp_iter=limit)
        solution = solver.solve(plan, problem, initial_duty=start)
        assert solution.status in ("optimal", "inaccurate")
        y = plan.value(solution.duty)
        assert np.all(y + solution.slack_k >= problem.lower_c - 1e-9)
        objectives.append(solution.objective)
    assert all(b <= a + 1e-12 for a, b in zip(objectives, objectives[1:], strict=False))
    assert objectives[-1] < objectives[0]
