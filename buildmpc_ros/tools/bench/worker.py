"""The solver benchmark's worker: times one (model, solver) in a fresh interpreter.

Run as ``python -m buildmpc_ros.tools.bench.worker SPEC.json RESULT.json`` by
:func:`buildmpc_ros.tools.bench.solvers.run_worker`. Its memory figures start from the
interpreter's own baseline, so this module imports only the standard library and the two
standard-library modules of the package (settings, memory) at module level; NumPy, the model
and the solver are imported inside the functions, after the baseline is read, and that import
is what the "+imports" figure measures. Keep it that way.
"""

from __future__ import annotations

import json
import sys
import time
import tracemalloc
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from buildmpc_ros.tools.bench.memory import peak_rss_mb
from buildmpc_ros.tools.bench.settings import CVXOPT_DEFAULT_TOLERANCES

#: Supply temperature of a forecast when the history has none (only the "valve_supply"
#: actuator reads it), °C.
FALLBACK_SUPPLY_C = 35.0


def instant(model: Any, data: Any, config: Any, row: int) -> tuple[Any, Any, Any]:
    """History (last row = now), perfect forecast and comfort problem at ``row``."""
    import numpy as np

    from buildmpc_ros.core.mpc.policy import comfort_problem
    from buildmpc_ros.core.types import MODE_HEATING, Forecast

    n = config.horizon_steps
    history = data.select(slice(row - model.lags_required + 1, row + 1))
    supplies = data.supply_c[:row][np.isfinite(data.supply_c[:row])]
    forecast = Forecast(
        time_s=data.time_s[row] + config.step_s * np.arange(n),
        step_s=config.step_s,
        # Row k + 1 holds the means over step k of the horizon.
        ambient_c=data.ambient_c[row + 1 : row + 1 + n],
        ghi_w_m2=data.ghi_w_m2[row + 1 : row + 1 + n],
        supply_c=float(supplies[-1]) if supplies.size else FALLBACK_SUPPLY_C,
        mode=MODE_HEATING,
    )
    problem = comfort_problem(config, float(data.time_s[row]), MODE_HEATING)
    return history, forecast, problem


class TimedPredict:
    """An ICNN prediction closure that adds up the time spent in the model."""

    def __init__(self, model: Any, timeline: Any) -> None:
        self.model = model
        self.timeline = timeline
        self.seconds = 0.0
        self.calls = 0

    def __call__(self, duty: Any) -> Any:
        start = time.perf_counter()
        try:
            return self.model.predict_timeline_torch(self.timeline, duty)
        finally:
            self.seconds += time.perf_counter() - start
            self.calls += 1


def _solve_affine(spec: dict[str, Any], model: Any, qp: Any, weights: Any, case: tuple) -> tuple:
    """Affine map and OSQP or CVXOPT solve of one instant: (solution, prediction, model s)."""
    history, forecast, problem = case
    start = time.perf_counter()
    prediction = model.affine(history, forecast)
    model_s = time.perf_counter() - start
    if spec["solver"] == "osqp":
        solution = qp.solve(prediction, problem, warm_start=True)
    else:
        from buildmpc_ros.core.mpc.reference import solve_with_cvxopt

        solution = solve_with_cvxopt(
            prediction, problem, weights, tolerances=CVXOPT_DEFAULT_TOLERANCES
        )
    return solution, prediction, model_s, model_s


def _solve_convex(spec: dict[str, Any], model: Any, ccp: Any, weights: Any, case: tuple) -> tuple:
    """ICNN timeline and ccp or COBYLA solve of one instant (model time includes every
    forward evaluation inside the solver)."""
    history, forecast, problem = case
    start = time.perf_counter()
    predict = TimedPredict(model, model.timeline(history, forecast))
    model_s = time.perf_counter() - start
    if spec["solver"] == "ccp":
        solution = ccp.solve(predict, problem, warm_start=True)
    else:
        from buildmpc_ros.core.mpc.convex import solve_with_cobyla

        solution = solve_with_cobyla(predict, problem, weights, max_iter=spec["cobyla_max_iter"])
    return solution, None, model_s, model_s + predict.seconds


def case_runner(spec: dict[str, Any], model: Any, config: Any, weights: Any) -> Callable:
    """``run(history, forecast, problem) -> (record, prediction, solution)`` for the case."""
    solver = spec["solver"]
    n, r = config.horizon_steps, len(config.room_names)
    engine = None
    if solver == "osqp":
        from buildmpc_ros.core.mpc.qp import AffineMpcSolver

        engine = AffineMpcSolver(n, r, weights)
    elif solver == "ccp":
        from buildmpc_ros.core.mpc.convex import ConvexMpcSolver

        engine = ConvexMpcSolver(n, r, weights)
    solve = _solve_affine if solver in ("osqp", "cvxopt") else _solve_convex

    def run(history: Any, forecast: Any, problem: Any) -> tuple[dict[str, Any], Any, Any]:
        start = time.perf_counter()
        solution, prediction, model_s, evaluations_s = solve(
            spec, model, engine, weights, (history, forecast, problem)
        )
        record = {
            "total_s": time.perf_counter() - start,
            "model_s": model_s,
            "model_evaluations_s": evaluations_s,
            "objective": float(solution.objective),
            "status": solution.status,
            "status_text": solution.status_text,
            "usable": bool(solution.usable),
            "iterations": int(solution.iterations),
        }
        return record, prediction, solution

    return run


def save_failure(folder: Path, name: str, prediction: Any, problem: Any, weights: Any) -> Path:
    """Keep an affine problem the solver did not solve, for the solver's maintainers."""
    import numpy as np

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.npz"
    np.savez(
        path,
        offset_c=prediction.offset_c,
        gain_c=prediction.gain_c,
        lower_c=problem.lower_c,
        upper_c=problem.upper_c,
        duty_max=problem.duty_max,
        input_weight=np.atleast_1d(np.asarray(weights.input_weight, dtype=float)),
        slack_weight=np.array([weights.slack_weight]),
    )
    return path


def forget_solar_positions() -> None:
    """Empty the feature builder's cache of sun positions (keyed by the exact times)."""
    from buildmpc_ros.core.models import features

    clear = getattr(getattr(features, "_cached_elevation", None), "cache_clear", None)
    if clear is not None:
        clear()


def _import_case_libraries(spec: dict[str, Any]) -> None:
    """Import the model's and the solver's libraries (torch for the networks)."""
    from buildmpc_ros.core.models.files import model_class

    model_class(spec["family"])
    if spec["solver"] == "osqp":
        import buildmpc_ros.core.mpc.qp  # noqa: F401
    elif spec["solver"] == "cvxopt":
        import cvxopt  # noqa: F401

        import buildmpc_ros.core.mpc.reference  # noqa: F401
    else:
        import buildmpc_ros.core.mpc.convex  # noqa: F401


def _warm_up(spec: dict[str, Any], model: Any, config: Any, run: Callable, warmup: tuple):
    """The untimed solve before the first instant; its time (None for COBYLA)."""
    if spec["solver"] == "cobyla":
        # No warm start to build; one model call takes torch's one-time set-up.
        import numpy as np

        TimedPredict(model, model.timeline(*warmup[:2]))(
            np.zeros((config.horizon_steps, len(config.room_names)))
        )
        return None
    # A controller that has been running: set-up, Jacobian method, warm start.
    record, _, _ = run(*warmup)
    return record["total_s"]


def _timed_passes(spec: dict[str, Any], run: Callable, weights: Any, instants: list) -> tuple:
    """``repeat`` passes over the instants with one R: (records, failure files)."""
    records, failures = [], []
    input_weight = weights.input_weight
    for repetition in range(int(spec["repeat"])):
        # Each instant of a running controller is new: no cached solar positions.
        forget_solar_positions()
        for row, (history, forecast, problem) in zip(spec["rows"], instants, strict=True):
            record, prediction, _ = run(history, forecast, problem)
            record.update(input_weight=float(input_weight), row=row, pass_=repetition)
            records.append(record)
            if not record["usable"] and prediction is not None and spec.get("failures_dir"):
                name = f"{spec['family']}_{spec['solver']}_R{input_weight:g}_row{row}"
                path = save_failure(Path(spec["failures_dir"]), name, prediction, problem, weights)
                failures.append(str(path))
    return records, failures


def solver_worker(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one (model, solver) case; called in a fresh process by ``run_worker``.

    Returns the per-instant records and the memory figures (see the package documentation).
    """
    baseline_mb = peak_rss_mb()
    began = time.perf_counter()
    _import_case_libraries(spec)
    from buildmpc_ros.bags.dataset import load_dataset_csv
    from buildmpc_ros.core.config import LoopConfig
    from buildmpc_ros.core.models.files import load_model
    from buildmpc_ros.core.mpc.problem import MpcWeights

    import_s = time.perf_counter() - began
    imports_mb = peak_rss_mb()

    model = load_model(spec["model_file"])
    data = load_dataset_csv(spec["eval_file"])
    config = LoopConfig(horizon_steps=int(spec["horizon"]))
    instants = [instant(model, data, config, row) for row in spec["rows"]]
    warmup = instant(model, data, config, spec["warmup_row"])
    loaded_mb = peak_rss_mb()

    records: list[dict[str, Any]] = []
    first: dict[str, float] = {}
    failures: list[str] = []
    runners = {}
    for input_weight in spec["input_weights"]:
        weights = MpcWeights(float(input_weight), float(spec["slack_weight"]))
        run = case_runner(spec, model, config, weights)
        runners[input_weight] = (run, weights)
        first_s = _warm_up(spec, model, config, run, warmup)
        if first_s is not None:
            first[str(input_weight)] = first_s
        passes, kept = _timed_passes(spec, run, weights, instants)
        records += passes
        failures += kept
    solved_mb = peak_rss_mb()
    traced_peak = _traced_peak(spec, model, config, runners, instants[0])
    return {
        "family": spec["family"],
        "solver": spec["solver"],
        "horizon": int(spec["horizon"]),
        "records": records,
        "first_solve_s": first,
        "failures": failures,
        "import_s": import_s,
        "memory_mb": {
            "baseline_rss": baseline_mb,
            "after_imports_rss": imports_mb,
            "after_loading_rss": loaded_mb,
            "peak_rss": solved_mb,
            "solve_increment_rss": solved_mb - loaded_mb,
            "solve_traced_peak": traced_peak / 1024.0**2,
        },
    }


def _traced_peak(spec: dict, model: Any, config: Any, runners: dict, case: tuple) -> float:
    """Python-level peak (bytes) of one instant, measured apart from the timings (tracing
    is slow; COBYLA gets a smaller budget)."""
    run, weights = runners[spec["input_weights"][0]]
    if spec["solver"] == "cobyla":
        budget = min(int(spec["traced_cobyla_iter"]), int(spec["cobyla_max_iter"]))
        run = case_runner(dict(spec, cobyla_max_iter=budget), model, config, weights)
    forget_solar_positions()
    tracemalloc.start()
    run(*case)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def main(argv: Sequence[str]) -> int:
    if len(argv) != 2:
        print(
            "usage: python -m buildmpc_ros.tools.bench.worker SPEC.json RESULT.json "
            "(started by buildmpc bench)",
            file=sys.stderr,
        )
        return 2
    spec = json.loads(Path(argv[0]).read_text())
    Path(argv[1]).write_text(json.dumps(solver_worker(spec)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
