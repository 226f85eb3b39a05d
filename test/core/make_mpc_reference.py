"""Generate ``data/mpc_reference_problems.npz``: affine MPC problems with CVXOPT solutions.

Run from the repository root::

    .venv/bin/python test/core/make_mpc_reference.py

The problems are random stable thermal networks of realistic size (``synthetic_prediction``):
N = 12 and 14 steps of 30 min, 2 and 3 rooms, heating and cooling, input weight R = 0 (a
linear programme, the paper's computational study) and R = 1, comfort bounds that can be met
and bounds that cannot (a start far outside the band, so the slack is needed), plus a few
variants (per-room weights, reduced ``duty_max``, a missing upper bound). Each is solved with
CVXOPT's interior-point QP solver at tolerances of 1e-14 (``REFERENCE_TOLERANCES``) in the
non-condensed formulation of ``reference.py``; only ``optimal`` solutions are stored.

The file holds plain arrays only (``np.load(..., allow_pickle=False)``), one set of keys per
case ``c<index>_<name>``.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from buildmpc_ros.core.mpc.problem import MpcProblem, MpcWeights
from buildmpc_ros.core.mpc.reference import solve_with_cvxopt, synthetic_prediction
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, AffinePrediction

OUTPUT = Path(__file__).resolve().parent / "data" / "mpc_reference_problems.npz"
SEED = 20240611


def comfort_bounds(
    rng: np.random.Generator, horizon: int, rooms: int
) -> tuple[np.ndarray, np.ndarray]:
    """Day band 21..24 °C with a 4-step night setback (20..25 °C) somewhere in the horizon."""
    lower = np.full((horizon, rooms), 21.0)
    upper = np.full((horizon, rooms), 24.0)
    k0 = int(rng.integers(0, horizon))
    lower[k0 : k0 + 4] -= 1.0
    upper[k0 : k0 + 4] += 1.0
    return lower, upper


def build_cases(seed: int = SEED) -> list[dict]:
    """Return the reference cases as dicts of plain values and arrays (no solution yet)."""
    rng = np.random.default_rng(seed)
    cases: list[dict] = []
    grid = itertools.product(
        (12, 14), (2, 3), (MODE_HEATING, MODE_COOLING), (0.0, 1.0), (False, True)
    )
    for horizon, rooms, mode, input_weight, infeasible in grid:
        start = None
        if infeasible:
            start = (18.5 if mode == MODE_HEATING else 27.5) + rng.uniform(-0.5, 0.5, rooms)
        prediction = synthetic_prediction(rng, horizon, rooms, mode, start_c=start)
        lower, upper = comfort_bounds(rng, horizon, rooms)
        cases.append(
            {
                "mode": mode,
                "infeasible": infeasible,
                "offset_c": prediction.offset_c,
                "gain_c": prediction.gain_c,
                "lower_c": lower,
                "upper_c": upper,
                "duty_max": np.ones(rooms),
                "input_weight": np.full(rooms, input_weight),
                "slack_weight": 100.0,
            }
        )
    # Variants: per-room weights, a room with reduced / no actuation, no upper bound.
    for mode in (MODE_HEATING, MODE_COOLING):
        prediction = synthetic_prediction(rng, 14, 3, mode)
        lower, upper = comfort_bounds(rng, 14, 3)
        upper[:, 1] = np.inf
        cases.append(
            {
                "mode": mode,
                "infeasible": False,
                "offset_c": prediction.offset_c,
                "gain_c": prediction.gain_c,
                "lower_c": lower,
                "upper_c": upper,
                "duty_max": np.array([1.0, 0.5, 0.0]),
                "input_weight": np.array([0.5, 2.0, 1.0]),
                "slack_weight": 50.0,
            }
        )
    return cases


def case_problem(case: dict) -> tuple[AffinePrediction, MpcProblem, MpcWeights]:
    """Build the prediction, problem and weights of a case dict (as stored or as built)."""
    prediction = AffinePrediction(offset_c=case["offset_c"], gain_c=case["gain_c"])
    weights = MpcWeights(
        input_weight=tuple(float(v) for v in np.asarray(case["input_weight"])),
        slack_weight=float(case["slack_weight"]),
    )
    problem = MpcProblem(
        lower_c=case["lower_c"], upper_c=case["upper_c"], duty_max=case["duty_max"]
    )
    return prediction, problem, weights


def main() -> None:
    arrays: dict[str, np.ndarray] = {}
    cases = build_cases()
    for index, case in enumerate(cases):
        prediction, problem, weights = case_problem(case)
        solution = solve_with_cvxopt(prediction, problem, weights)
        if solution.status != "optimal":
            raise RuntimeError(f"case {index}: CVXOPT status {solution.status_text}")
        case = {**case, "duty": solution.duty, "objective": solution.objective}
        for key, value in case.items():
            arrays[f"c{index}_{key}"] = np.asarray(value)
        print(
            f"case {index:2d}: N={prediction.horizon} R={prediction.rooms} mode={case['mode']} "
            f"objective={solution.objective:.6f} iterations={solution.iterations}"
        )
    arrays["count"] = np.asarray(len(cases))
    OUTPUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUTPUT, **arrays)
    print(f"wrote {len(cases)} cases to {OUTPUT.name}")


if __name__ == "__main__":
    main()
