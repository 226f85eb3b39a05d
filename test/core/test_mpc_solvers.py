"""The exact MPC QP solvers (DAQP condensed, PIQP sparse, Clarabel) against CVXOPT."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.models.files import load_model
from buildmpc_ros.core.mpc import solvers
from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings, comfort_problem
from buildmpc_ros.core.mpc.problem import MpcProblem, MpcWeights, clip_duty, evaluate_plan
from buildmpc_ros.core.mpc.recursion import RecursivePrediction, random_recursion_problem
from buildmpc_ros.core.mpc.reference import solve_with_cvxopt, synthetic_prediction
from buildmpc_ros.core.mpc.solvers import MpcQpSolver, solve_qp
from buildmpc_ros.core.mpc.sparse import condensed_qp, sparse_qp
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING

MODEL = Path(__file__).resolve().parents[2] / "bags" / "models" / "armax_apartment.npz"
#: Objective agreement with CVXOPT at 1e-14, relative to max(1, |objective|).
OBJECTIVE_TOL = 1e-6


def _relative(a: float, b: float) -> float:
    return abs(a - b) / max(1.0, abs(b))


def _random_case(rng: np.random.Generator, index: int) -> tuple:
    horizon, rooms = [(12, 3), (14, 3), (12, 1), (24, 2)][index % 4]
    mode = MODE_HEATING if index % 2 else MODE_COOLING
    prediction = synthetic_prediction(rng, horizon, rooms, mode)
    lower = rng.uniform(20.0, 22.0) if mode == MODE_HEATING else rng.uniform(22.0, 24.0)
    return prediction, MpcProblem.constant(horizon, rooms, lower, lower + 2.0)


@pytest.mark.parametrize("input_weight", [0.0, 1.0])
@pytest.mark.parametrize("name", ["daqp", "piqp", "clarabel"])
def test_each_solver_matches_cvxopt_on_random_problems(name: str, input_weight: float) -> None:
    rng = np.random.default_rng(11)
    weights = MpcWeights(input_weight, 100.0)
    for index in range(12):
        prediction, problem = _random_case(rng, index)
        qp = condensed_qp(prediction, problem, weights)
        result = solve_qp(qp, (name,))
        assert result.x is not None, result.text
        duty = clip_duty(result.x[qp.duty].reshape(problem.horizon, problem.rooms), problem)
        _, objective = evaluate_plan(duty, prediction.temperatures(duty), problem, weights)
        reference = solve_with_cvxopt(prediction, problem, weights)
        assert _relative(objective, reference.objective) < OBJECTIVE_TOL, (name, index)
        if input_weight > 0:  # strictly convex: the plan is unique
            np.testing.assert_allclose(duty, reference.duty, atol=1e-4)


def test_recursion_condenses_to_its_own_prediction() -> None:
    rng = np.random.default_rng(3)
    prediction, _ = random_recursion_problem(rng, 10, 7, lags=3, neighbours=3)
    affine = prediction.to_affine()
    duty = rng.uniform(0.0, 1.0, (10, 7))
    np.testing.assert_allclose(affine.temperatures(duty), prediction.temperatures(duty), atol=1e-12)
    steps = np.arange(10)
    noncausal = affine.gain_c.transpose(0, 2, 1, 3)[steps[:, None] < steps[None, :]]
    assert np.all(noncausal == 0)
    with pytest.raises(ValueError, match="input_gain"):
        RecursivePrediction(
            prediction.free_c,
            prediction.own_gain,
            prediction.neighbour_gain,
            prediction.neighbours,
            np.zeros((2, 3)),
        )


@pytest.mark.parametrize("input_weight", [0.0, 1.0])
def test_sparse_and_condensed_forms_agree(input_weight: float) -> None:
    rng = np.random.default_rng(5)
    for horizon, rooms in [(12, 3), (16, 9), (24, 5)]:
        prediction, problem = random_recursion_problem(
            rng, horizon, rooms, input_weight=input_weight
        )
        dense = MpcQpSolver(horizon, rooms, problem.weights, dense_max_duties=10**6)
        sparse = MpcQpSolver(horizon, rooms, problem.weights, dense_max_duties=0)
        a, b = dense.solve(prediction, problem), sparse.solve(prediction, problem)
        # DAQP for the condensed form, the linear programme of R = 0 included
        assert a.solver == "daqp" and b.solver == "piqp"
        assert a.status == b.status == "optimal"
        reference = solve_with_cvxopt(prediction.to_affine(), problem, problem.weights)
        assert _relative(a.objective, reference.objective) < OBJECTIVE_TOL
        assert _relative(b.objective, reference.objective) < OBJECTIVE_TOL
        # the sparse QP keeps N·R·(terms per room) non-zeros, not N²R²
        qp = sparse_qp(prediction, problem, problem.weights)
        assert qp.a.nnz < 40 * horizon * rooms


def test_lags_a_model_does_not_use_leave_no_entries_in_the_sparse_qp() -> None:
    # A fitted block ARMAX has most lag coefficients exactly zero; they must not enter the
    # pattern every interior-point iteration factorises, nor change the optimum.
    rng = np.random.default_rng(8)
    horizon, rooms = 12, 9
    prediction, problem = random_recursion_problem(rng, horizon, rooms, lags=4, neighbours=3)
    prediction.own_gain[1:3] = 0.0
    prediction.neighbour_gain[1:] = 0.0
    prediction.input_gain[2:] = 0.0
    qp = sparse_qp(prediction, problem, problem.weights)
    assert np.all(qp.a.data != 0.0)
    full = random_recursion_problem(np.random.default_rng(8), horizon, rooms, lags=4, neighbours=3)
    assert qp.a.nnz < sparse_qp(*full, full[1].weights).a.nnz
    solution = MpcQpSolver(horizon, rooms, problem.weights, dense_max_duties=0).solve(
        prediction, problem
    )
    assert solution.solver == "piqp" and solution.status == "optimal"
    reference = solve_with_cvxopt(prediction.to_affine(), problem, problem.weights)
    assert _relative(solution.objective, reference.objective) < OBJECTIVE_TOL


def test_a_failed_attempt_goes_to_the_next_solver(monkeypatch) -> None:
    def stalled(qp, warm_x, time_left_s):
        return solvers._Attempt(None, "daqp: iteration limit", 1000)

    monkeypatch.setitem(solvers._SOLVERS, "daqp", stalled)
    rng = np.random.default_rng(2)
    prediction, problem = _random_case(rng, 0)
    solution = MpcQpSolver(12, 3, MpcWeights(1.0)).solve(prediction, problem)
    assert solution.status == "optimal" and solution.solver == "piqp"
    assert "daqp: iteration limit" in solution.status_text
    reference = solve_with_cvxopt(prediction, problem, MpcWeights(1.0))
    assert _relative(solution.objective, reference.objective) < OBJECTIVE_TOL


def test_every_solver_failing_is_a_failure_and_a_point_off_the_constraints_is_refused(
    monkeypatch,
) -> None:
    def wrong(qp, warm_x, time_left_s):
        return solvers._Attempt(np.full(qp.variables, -5.0), "wrong: solved", 1)

    for name in ("daqp", "piqp", "clarabel"):
        monkeypatch.setitem(solvers._SOLVERS, name, wrong)
    rng = np.random.default_rng(2)
    prediction, problem = _random_case(rng, 0)
    solution = MpcQpSolver(12, 3, MpcWeights(1.0)).solve(prediction, problem)
    assert solution.status == "failed" and not solution.usable
    assert "rejected: violates a constraint" in solution.status_text


def test_time_limit_is_a_time_limit_status() -> None:
    rng = np.random.default_rng(4)
    prediction, problem = _random_case(rng, 2)
    solution = MpcQpSolver(12, 1, MpcWeights(1.0), time_limit_s=1e-9).solve(prediction, problem)
    assert solution.status == "time_limit" and not solution.usable


@pytest.fixture(scope="module")
def real_instants():
    """(prediction, problem) of the control instants of a one-day core loop with the ARMAX
    model of the sample bags, at R = 0 and R = 1."""
    config = LoopConfig()
    model = load_model(MODEL, room_names=config.room_names, step_s=config.step_s)
    cases = {}
    for input_weight in (0.0, 1.0):
        policy = MpcPolicy(config, model, MpcSettings(input_weight=input_weight))
        seen = []
        original = policy.predict

        def recording(history, forecast, original=original, seen=seen):
            prediction = original(history, forecast)
            problem = comfort_problem(config, float(forecast.time_s[0]), forecast.mode)
            seen.append((prediction, problem))
            return prediction

        policy.controller.predictor = recording
        result = simulate(config, policy, parse_time("2025-01-14"), 1.0)
        for report in result.decisions:  # only the start: no mode, then a short history
            reason = report.get("fallback_reason", "")
            assert not report.get("fallback") or "history needs" in reason or "mode" in reason
        assert sum(bool(report.get("fallback")) for report in result.decisions) <= 3
        # the first instant comes before any energy estimate: flagged, valves closed
        assert "mode unknown" in result.decisions[0]["fallback_reason"]
        cases[input_weight] = seen
    return cases


@pytest.mark.parametrize("input_weight", [0.0, 1.0])
def test_real_instants_match_cvxopt_without_fallback(real_instants, input_weight) -> None:
    instants = real_instants[input_weight]
    assert len(instants) >= 40
    weights = MpcWeights(input_weight, 100.0)
    n, r = instants[0][0].horizon, instants[0][0].rooms
    solver = MpcQpSolver(n, r, weights)
    rng = np.random.default_rng(0)
    for prediction, real in instants:
        assert isinstance(prediction, RecursivePrediction)
        lower = rng.uniform(19.0, 22.0)  # a band that the free response crosses, too
        for problem in (real, MpcProblem.constant(n, r, lower, lower + 2.0)):
            solution = solver.solve(prediction, problem)
            assert solution.status == "optimal", solution.status_text
            reference = solve_with_cvxopt(prediction.to_affine(), problem, weights)
            assert _relative(solution.objective, reference.objective) < OBJECTIVE_TOL
            if input_weight > 0:
                np.testing.assert_allclose(solution.duty, reference.duty, atol=1e-4)


@pytest.mark.parametrize("input_weight", [0.0, 1.0])
def test_kept_matrices_and_active_set_give_the_optimum_of_a_fresh_solve(
    real_instants, input_weight
) -> None:
    """Receding instants of one model reuse the condensed matrices and DAQP's workspace (the
    linear programme of R = 0 included); every plan is still the optimum of a fresh solve."""
    instants = real_instants[input_weight]
    weights = MpcWeights(input_weight, 100.0)
    n, r = instants[0][0].horizon, instants[0][0].rooms
    kept = MpcQpSolver(n, r, weights)
    forms = set()
    for prediction, problem in instants:
        solution = kept.solve(prediction, problem)
        forms.add(id(kept._form))
        fresh = MpcQpSolver(n, r, weights).solve(prediction, problem, warm_start=False)
        assert solution.solver == fresh.solver == "daqp", solution.status_text
        assert _relative(solution.objective, fresh.objective) < 1e-9
        assert np.all((solution.duty >= 0) & (solution.duty <= 1))
    assert len(forms) == 1  # one model, one set of condensed matrices


@pytest.mark.parametrize("solver_class", ["MpcQpSolver", "AffineMpcSolver"])
def test_solvers_refuse_a_prediction_or_problem_of_another_shape(solver_class: str) -> None:
    from buildmpc_ros.core.mpc.qp import AffineMpcSolver

    cls = {"MpcQpSolver": MpcQpSolver, "AffineMpcSolver": AffineMpcSolver}[solver_class]
    prediction, problem = random_recursion_problem(np.random.default_rng(3), 6, 3)
    if cls is AffineMpcSolver:  # OSQP's solver takes the dense affine form only
        prediction = prediction.to_affine()
    solver = cls(6, 2, MpcWeights(1.0, 100.0))
    with pytest.raises(ValueError, match=r"prediction is for \(N, R\) = \(6, 3\)"):
        solver.solve(prediction, problem)
    wrong_problem = MpcProblem.constant(5, 3, 21.0, 24.0)
    with pytest.raises(ValueError, match=r"problem is for \(N, R\) = \(5, 3\)"):
        cls(6, 3, MpcWeights(1.0, 100.0)).solve(prediction, wrong_problem)
