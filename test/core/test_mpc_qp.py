"""Tests of the affine MPC problem and its OSQP solver (buildmpc_ros.core.mpc.problem, qp).

The references are CVXOPT interior-point solutions of a differently written formulation
(``reference.py``: temperatures as variables tied by equality rows), stored by
``make_mpc_reference.py`` and, for a few cases, recomputed here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from buildmpc_ros.core.mpc.problem import MpcProblem, MpcSolution, MpcWeights, evaluate_plan
from buildmpc_ros.core.mpc.qp import AffineMpcSolver, shift_plan
from buildmpc_ros.core.mpc.reference import solve_with_cvxopt, synthetic_prediction
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, AffinePrediction

DATA = Path(__file__).resolve().parent / "data" / "mpc_reference_problems.npz"
OBJECTIVE_RTOL = 1e-5
DUTY_ATOL = 1e-4
CONSTRAINT_ATOL = 1e-6


def _load_cases() -> list[dict]:
    with np.load(DATA, allow_pickle=False) as data:
        count = int(data["count"])
        cases = []
        for index in range(count):
            prefix = f"c{index}_"
            cases.append(
                {key[len(prefix) :]: data[key] for key in data.files if key.startswith(prefix)}
            )
    return cases


CASES = _load_cases()


def _case(case: dict) -> tuple[AffinePrediction, MpcProblem, MpcWeights]:
    prediction = AffinePrediction(offset_c=case["offset_c"], gain_c=case["gain_c"])
    weights = MpcWeights(
        input_weight=tuple(float(v) for v in case["input_weight"]),
        slack_weight=float(case["slack_weight"]),
    )
    problem = MpcProblem(case["lower_c"], case["upper_c"], duty_max=case["duty_max"])
    return prediction, problem, weights


def _objective_close(a: float, b: float) -> bool:
    return abs(a - b) <= OBJECTIVE_RTOL * max(1.0, abs(b))


def _check_constraints(
    solution: MpcSolution, prediction: AffinePrediction, problem: MpcProblem
) -> None:
    duty, eps = solution.duty, solution.slack_k
    assert np.all(duty >= -CONSTRAINT_ATOL)
    assert np.all(duty <= problem.duty_max[None, :] + CONSTRAINT_ATOL)
    assert np.all(eps >= -CONSTRAINT_ATOL)
    # Temperatures recomputed from the prediction, independent of what the solver reports.
    y = prediction.offset_c + np.einsum("kijm,jm->ki", prediction.gain_c, duty)
    np.testing.assert_allclose(solution.temperature_c, y, atol=1e-9)
    assert np.all(y + eps >= problem.lower_c - CONSTRAINT_ATOL)
    assert np.all(y - eps <= problem.upper_c + CONSTRAINT_ATOL)


def test_reference_file_covers_the_required_shapes() -> None:
    shapes = {(c["offset_c"].shape, int(c["mode"])) for c in CASES}
    for n in (12, 14):
        for r in (2, 3):
            for mode in (MODE_HEATING, MODE_COOLING):
                assert ((n, r), mode) in shapes
    weights = {float(c["input_weight"][0]) for c in CASES}
    assert {0.0, 1.0} <= weights
    assert any(bool(c["infeasible"]) for c in CASES)
    assert any(not bool(c["infeasible"]) for c in CASES)


@pytest.mark.parametrize("index", range(len(CASES)))
def test_osqp_matches_stored_cvxopt_reference(index: int) -> None:
    case = CASES[index]
    prediction, problem, weights = _case(case)
    solution = AffineMpcSolver(prediction.horizon, prediction.rooms, weights).solve(
        prediction, problem
    )
    assert solution.status == "optimal", solution.status_text
    assert solution.solver == "osqp"
    assert _objective_close(solution.objective, float(case["objective"])), (
        solution.objective,
        float(case["objective"]),
    )
    if np.all(case["input_weight"] > 0):
        # Strictly convex in the duties: the optimal plan is unique.
        np.testing.assert_allclose(solution.duty, case["duty"], atol=DUTY_ATOL)
    _check_constraints(solution, prediction, problem)
    # The reported objective is the cost of the reported plan.
    _, cost = evaluate_plan(solution.duty, solution.temperature_c, problem, weights)
    assert solution.objective == pytest.approx(cost, rel=1e-12)


@pytest.mark.parametrize("index", [1, 6, 13, 26, 33])
def test_stored_reference_is_reproduced_by_live_cvxopt(index: int) -> None:
    case = CASES[index]
    prediction, problem, weights = _case(case)
    live = solve_with_cvxopt(prediction, problem, weights)
    assert live.status == "optimal", live.status_text
    assert _objective_close(live.objective, float(case["objective"]))
    osqp_solution = AffineMpcSolver(prediction.horizon, prediction.rooms, weights).solve(
        prediction, problem
    )
    assert _objective_close(osqp_solution.objective, live.objective)


def test_infeasible_heating_case_heats_at_full_duty_first() -> None:
    # Start 2.5 K below the band: any optimum heats flat out in the first steps.
    case = next(c for c in CASES if int(c["mode"]) == MODE_HEATING and bool(c["infeasible"]))
    prediction, problem, weights = _case(case)
    solution = AffineMpcSolver(prediction.horizon, prediction.rooms, weights).solve(
        prediction, problem
    )
    np.testing.assert_allclose(solution.duty[:2], 1.0, atol=1e-6)
    assert solution.slack_k[0].max() > 1.0


def test_zero_input_weight_gives_lp_solution_with_cvxopt_objective() -> None:
    rng = np.random.default_rng(7)
    prediction = synthetic_prediction(rng, 12, 2, MODE_COOLING, start_c=26.5)
    problem = MpcProblem.constant(12, 2, 21.0, 24.0)
    weights = MpcWeights(0.0, 100.0)
    solution = AffineMpcSolver(12, 2, weights).solve(prediction, problem)
    reference = solve_with_cvxopt(prediction, problem, weights)
    assert solution.status == "optimal"
    assert _objective_close(solution.objective, reference.objective)
    _check_constraints(solution, prediction, problem)


def _closed_loop_predictions(seed: int, mode: int, steps: int) -> list[AffinePrediction]:
    """Predictions of one network over consecutive steps (start temperature drifting)."""
    out = []
    start = 19.0 if mode == MODE_HEATING else 26.0
    for k in range(steps):
        rng = np.random.default_rng(seed)
        out.append(
            synthetic_prediction(
                rng, 14, 3, mode, start_c=start + 0.3 * k, start_hour=(8.0 + 0.5 * k) % 24
            )
        )
    return out


@pytest.mark.parametrize("mode", [MODE_HEATING, MODE_COOLING])
@pytest.mark.parametrize("input_weight", [0.0, 1.0])
def test_warm_started_and_cold_solves_agree(mode: int, input_weight: float) -> None:
    weights = MpcWeights(input_weight)
    warm = AffineMpcSolver(14, 3, weights)
    problem = MpcProblem.constant(14, 3, 21.0, 24.0)
    for prediction in _closed_loop_predictions(11, mode, 6):
        a = warm.solve(prediction, problem, warm_start=True)
        b = AffineMpcSolver(14, 3, weights).solve(prediction, problem, warm_start=False)
        c = warm.solve(prediction, problem, warm_start=False)  # same object, cold
        assert a.status == b.status == c.status == "optimal"
        assert _objective_close(a.objective, b.objective)
        assert _objective_close(c.objective, b.objective)
        if input_weight > 0:
            np.testing.assert_allclose(a.duty, b.duty, atol=DUTY_ATOL)
            np.testing.assert_allclose(c.duty, b.duty, atol=DUTY_ATOL)


def test_repeated_solves_with_changing_gains_match_cvxopt() -> None:
    # Random-forest-like: each step the leaves change, so gains and offsets change values
    # (never the causal pattern); one solver object handles them by updates only.
    rng = np.random.default_rng(3)
    base = synthetic_prediction(rng, 12, 3, MODE_HEATING)
    weights = MpcWeights((1.0, 0.0, 2.0))
    solver = AffineMpcSolver(12, 3, weights)
    lower = np.full((12, 3), 21.0)
    upper = np.full((12, 3), 24.0)
    for step in range(8):
        factor = rng.lognormal(0.0, 0.3, size=(12, 3, 12, 3))
        gain = base.gain_c * factor
        offset = base.offset_c + rng.normal(0.0, 1.0, size=(1, 3)) - 0.1 * step
        prediction = AffinePrediction(offset_c=offset, gain_c=gain)
        problem = MpcProblem(lower + 0.2 * (step % 3), upper)
        solution = solver.solve(prediction, problem)
        reference = solve_with_cvxopt(prediction, problem, weights)
        assert solution.status == "optimal", solution.status_text
        assert reference.status == "optimal"
        assert _objective_close(solution.objective, reference.objective), step
        # Room 1 has R = 0, so only rooms 0 and 2 have unique duties.
        np.testing.assert_allclose(
            solution.duty[:, [0, 2]], reference.duty[:, [0, 2]], atol=DUTY_ATOL
        )
        _check_constraints(solution, prediction, problem)
    assert solver._osqp is not None  # set up once, then updated


def test_problem_weights_override_solver_weights() -> None:
    rng = np.random.default_rng(5)
    prediction = synthetic_prediction(rng, 12, 2, MODE_HEATING, start_c=20.0)
    solver = AffineMpcSolver(12, 2, MpcWeights(0.0))
    own = MpcWeights(3.0, 20.0)
    problem = MpcProblem(np.full((12, 2), 21.0), np.full((12, 2), 24.0), weights=own)
    solution = solver.solve(prediction, problem)
    reference = solve_with_cvxopt(prediction, problem, MpcWeights(0.0))
    assert _objective_close(solution.objective, reference.objective)
    np.testing.assert_allclose(solution.duty, reference.duty, atol=DUTY_ATOL)
    # Back to the solver's weights on the same object.
    plain = MpcProblem(problem.lower_c, problem.upper_c)
    again = solver.solve(prediction, plain)
    assert _objective_close(
        again.objective, solve_with_cvxopt(prediction, plain, MpcWeights(0.0)).objective
    )


def test_time_limit_and_iteration_limit_statuses() -> None:
    rng = np.random.default_rng(9)
    prediction = synthetic_prediction(rng, 14, 3, MODE_HEATING, start_c=18.5)
    problem = MpcProblem.constant(14, 3, 21.0, 24.0)
    timed = AffineMpcSolver(14, 3, MpcWeights(0.0), time_limit_s=1e-6).solve(prediction, problem)
    assert timed.status == "time_limit"
    assert not timed.usable
    limited = AffineMpcSolver(14, 3, MpcWeights(0.0), max_iter=5).solve(prediction, problem)
    assert limited.status == "failed"
    assert "maximum iterations" in limited.status_text
    assert np.all(np.isfinite(limited.duty)) and np.isnan(limited.objective)


def test_solver_rejects_bad_inputs() -> None:
    rng = np.random.default_rng(1)
    prediction = synthetic_prediction(rng, 12, 2, MODE_HEATING)
    solver = AffineMpcSolver(12, 2, MpcWeights())
    with pytest.raises(ValueError, match="problem"):
        solver.solve(prediction, MpcProblem.constant(12, 3, 21.0, 24.0))
    with pytest.raises(ValueError, match="prediction"):
        solver.solve(
            synthetic_prediction(rng, 14, 2, MODE_HEATING), MpcProblem.constant(12, 2, 21, 24)
        )
    gain = prediction.gain_c.copy()
    gain[0, 0, 3, 1] = 0.1
    with pytest.raises(ValueError, match="causal"):
        solver.solve(
            AffinePrediction(prediction.offset_c, gain), MpcProblem.constant(12, 2, 21, 24)
        )
    offset = prediction.offset_c.copy()
    offset[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        solver.solve(
            AffinePrediction(offset, prediction.gain_c), MpcProblem.constant(12, 2, 21, 24)
        )
    with pytest.raises(ValueError):
        AffineMpcSolver(12, 2, MpcWeights((1.0, 2.0, 3.0)))


def test_problem_and_weights_validation() -> None:
    with pytest.raises(ValueError, match="lower_c must not exceed"):
        MpcProblem(np.full((3, 2), 25.0), np.full((3, 2), 24.0))
    with pytest.raises(ValueError, match="NaN"):
        MpcProblem(np.full((3, 2), np.nan), np.full((3, 2), 24.0))
    with pytest.raises(ValueError, match="shape"):
        MpcProblem(np.full((3, 2), 20.0), np.full((3, 1), 24.0))
    with pytest.raises(ValueError, match="duty_max"):
        MpcProblem(np.full((3, 2), 20.0), np.full((3, 2), 24.0), duty_max=np.array([1.0, 1.5]))
    with pytest.raises(ValueError):
        MpcWeights(-1.0)
    with pytest.raises(ValueError):
        MpcWeights(1.0, 0.0)
    weights = MpcWeights([1.0, 2.0])
    assert weights.input_weight == (1.0, 2.0)
    np.testing.assert_array_equal(MpcWeights(0.5).input_weight_per_room(3), [0.5, 0.5, 0.5])
    problem = MpcProblem(np.full((2, 1), -np.inf), np.full((2, 1), np.inf))
    slack, cost = evaluate_plan(np.zeros((2, 1)), np.full((2, 1), 40.0), problem, MpcWeights())
    assert cost == 0.0 and np.all(slack == 0.0)


def test_evaluate_plan_slack_and_cost() -> None:
    problem = MpcProblem(np.array([[21.0, 21.0]]), np.array([[24.0, 24.0]]))
    weights = MpcWeights((2.0, 0.0), 10.0)
    slack, cost = evaluate_plan(np.array([[0.5, 1.0]]), np.array([[20.5, 24.25]]), problem, weights)
    np.testing.assert_allclose(slack, [[0.5, 0.25]])
    assert cost == pytest.approx(2.0 * 0.25 + 10.0 * 0.75)


def test_shift_plan_drops_first_and_repeats_last() -> None:
    plan = np.arange(8.0).reshape(4, 2)
    np.testing.assert_array_equal(shift_plan(plan), [[2, 3], [4, 5], [6, 7], [6, 7]])
    np.testing.assert_array_equal(shift_plan(plan, 0), plan)
    np.testing.assert_array_equal(shift_plan(plan[:1]), plan[:1])


def test_stalled_warm_start_is_retried_cold() -> None:
    rng = np.random.default_rng(13)
    prediction = synthetic_prediction(rng, 12, 2, MODE_HEATING, start_c=19.5)
    problem = MpcProblem.constant(12, 2, 21.0, 24.0)
    weights = MpcWeights(0.0)
    solver = AffineMpcSolver(12, 2, weights)
    assert solver.solve(prediction, problem).status == "optimal"

    class StallOnce:
        """Delegates to OSQP; the first solve runs with a budget of one iteration."""

        def __init__(self, inner) -> None:
            self.inner, self.calls = inner, 0

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def solve(self, raise_error=None):
            self.calls += 1
            if self.calls == 1:
                self.inner.update_settings(max_iter=1)
                result = self.inner.solve(raise_error=raise_error)
                self.inner.update_settings(max_iter=solver.settings["max_iter"])
                return result
            return self.inner.solve(raise_error=raise_error)

    solver._osqp = proxy = StallOnce(solver._osqp)
    solution = solver.solve(prediction, problem, warm_start=True)
    assert proxy.calls == 2
    assert solution.status == "optimal"
    assert _objective_close(
        solution.objective, solve_with_cvxopt(prediction, problem, weights).objective
    )
