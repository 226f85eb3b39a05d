"""The solver benchmark's worker: times one (model, solver) in a fresh interpreter.

Run as ``python -m buildmpc_ros.tools.bench.worker SPEC.json RESULT.json`` by
:func:`buildmpc_ros.tools.bench.solvers.run_worker`. Its memory figures start from the
interpreter's own baseline, so this module imports only the standard library and the two
standard-library modules of the package (settings, memory) at module level; NumPy, the model
and the solver are imported inside the functions, after the baseline is read, and that import
is what the "+imports" figure measures. Keep it that way.

Our solvers ("mpc" for ARMAX and RF, "ccp" for the ICNNs) are timed through the controller's
own path: :meth:`~buildmpc_ros.core.mpc.policy.MpcPolicy.step` as the ``mpc_node`` calls it
(features, prediction, comfort bounds, QP or NLP build, solve, fallback checks), with the
solver's own time from :attr:`~buildmpc_ros.core.mpc.problem.MpcSolution.solve_time_s`. The
references (CVXOPT at tight tolerances, COBYLA) solve the same problems from the same
prediction.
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

#: Supply temperature of a forecast when the history has none (only the "valve_supply"
#: actuator reads it), °C.
FALLBACK_SUPPLY_C = 35.0
#: Libraries an ARMAX controller must not load (checked in every worker's ``sys.modules``).
HEAVY_MODULES = ("torch", "pandas", "pvlib", "rclpy", "sklearn")


class HistoryWindow:
    """The recent rows of an evaluation data set, read the way the node reads its history.

    ``dataset(until_s, rows)`` is what :meth:`MpcPolicy.step` calls on the node's
    :class:`~buildmpc_ros.core.history.DatasetBuilder`; here it slices the stored data set.
    """

    def __init__(self, data: Any, row: int) -> None:
        self.data = data
        self.row = row

    def dataset(self, until_s: float, rows: int) -> Any:
        return self.data.select(slice(self.row - int(rows) + 1, self.row + 1))


def forecast_at_row(data: Any, config: Any, row: int) -> Any:
    """The perfect forecast of the horizon that starts at ``row``."""
    import numpy as np

    from buildmpc_ros.core.mpc.policy import forecast_at
    from buildmpc_ros.core.types import MODE_HEATING

    n = config.horizon_steps
    supplies = data.supply_c[:row][np.isfinite(data.supply_c[:row])]
    # Row k + 1 holds the means over step k of the horizon.
    return forecast_at(
        config,
        float(data.time_s[row]),
        data.ambient_c[row + 1 : row + 1 + n],
        data.ghi_w_m2[row + 1 : row + 1 + n],
        float(supplies[-1]) if supplies.size else FALLBACK_SUPPLY_C,
        MODE_HEATING,
    )


class TimedPredictor:
    """The policy's predictor, adding up the time spent in it (features and prediction)."""

    def __init__(self, predict: Callable[[Any, Any], Any]) -> None:
        self.predict = predict
        self.seconds = 0.0

    def __call__(self, history: Any, forecast: Any) -> Any:
        start = time.perf_counter()
        try:
            return self.predict(history, forecast)
        finally:
            self.seconds += time.perf_counter() - start


def make_policy(model: Any, config: Any, input_weight: float, slack_weight: float) -> tuple:
    """An :class:`MpcPolicy` as the node builds it, with its predictor timed."""
    from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings

    settings = MpcSettings(input_weight=input_weight, slack_weight=slack_weight)
    policy = MpcPolicy(config, model, settings)
    timed = TimedPredictor(policy.controller.predictor)
    policy.controller.predictor = timed
    return policy, timed


def _record(solution: Any, total_s: float, model_s: float) -> dict[str, Any]:
    return {
        "total_s": total_s,
        "solve_s": float(solution.solve_time_s) if solution is not None else None,
        "model_s": model_s,
        "objective": float(solution.objective) if solution is not None else float("nan"),
        "status": solution.status if solution is not None else "none",
        "status_text": solution.status_text if solution is not None else "",
        "usable": bool(solution is not None and solution.usable),
        "iterations": int(solution.iterations) if solution is not None else 0,
        "solver_used": solution.solver if solution is not None else "",
    }


def controller_step(policy: Any, timed: TimedPredictor, data: Any, row: int, forecast: Any):
    """One :meth:`MpcPolicy.step` at ``row``: its record and the decision."""
    from buildmpc_ros.core.types import MODE_HEATING

    timed.seconds = 0.0
    window = HistoryWindow(data, row)
    start = time.perf_counter()
    decision = policy.step(float(data.time_s[row]), window, forecast, MODE_HEATING)
    total = time.perf_counter() - start
    record = _record(decision.solution, total, timed.seconds)
    record.update(fallback=bool(decision.fallback), fallback_reason=decision.fallback_reason)
    return record, decision


def reference_step(spec: dict[str, Any], policy: Any, data: Any, row: int, forecast: Any):
    """The reference solver on the problem the policy builds at ``row``: its record."""
    from buildmpc_ros.core.mpc.policy import comfort_problem
    from buildmpc_ros.core.mpc.problem import MpcWeights
    from buildmpc_ros.core.types import MODE_HEATING

    weights = MpcWeights(policy.settings.input_weight, policy.settings.slack_weight)
    window = HistoryWindow(data, row)
    start = time.perf_counter()
    recent = window.dataset(float(data.time_s[row]), policy.history_rows)
    problem = comfort_problem(policy.config, float(data.time_s[row]), MODE_HEATING)
    prediction = policy.predict(recent, forecast)
    model_s = time.perf_counter() - start
    if spec["solver"] == "cvxopt":
        from buildmpc_ros.core.mpc.reference import solve_with_cvxopt

        if hasattr(prediction, "to_affine"):
            prediction = prediction.to_affine()
        solution = solve_with_cvxopt(prediction, problem, weights)
    else:
        from buildmpc_ros.core.mpc.convex import solve_with_cobyla

        solution = solve_with_cobyla(
            prediction, problem, weights, max_iter=int(spec["cobyla_max_iter"])
        )
    record = _record(solution, time.perf_counter() - start, model_s)
    record.update(fallback=not solution.usable, fallback_reason="")
    return record


def forget_solar_positions() -> None:
    """Empty the feature builder's cache of sun positions (keyed by the exact times)."""
    from buildmpc_ros.core.models.features import clear_elevation_cache

    clear_elevation_cache()


def _import_case_libraries(spec: dict[str, Any]) -> None:
    """Import the model's and the solver's libraries (torch for the networks only)."""
    from buildmpc_ros.core.models.files import model_class

    model_class(spec["family"])
    import buildmpc_ros.core.mpc.policy  # noqa: F401

    if spec["solver"] == "cvxopt":
        import cvxopt  # noqa: F401

        import buildmpc_ros.core.mpc.reference  # noqa: F401
    elif spec["solver"] in ("ccp", "cobyla"):
        import buildmpc_ros.core.mpc.convex  # noqa: F401
    else:
        import buildmpc_ros.core.mpc.solvers  # noqa: F401


def _passes(spec: dict[str, Any], step: Callable[[int, Any], dict], data: Any, config: Any):
    """``repeat`` passes over the instants of ``spec["rows"]``: their records."""
    forecasts = {row: forecast_at_row(data, config, row) for row in spec["rows"]}
    records = []
    for repetition in range(int(spec["repeat"])):
        # Each instant of a running controller is new: no cached solar positions.
        forget_solar_positions()
        for row in spec["rows"]:
            record = step(row, forecasts[row])
            record.update(row=row, pass_=repetition)
            records.append(record)
    return records


def run_weight(spec: dict[str, Any], model: Any, data: Any, config: Any, input_weight: float):
    """Warm-up and timed passes with one R: (first solve s, records, (policy, step))."""
    policy, timed = make_policy(model, config, input_weight, float(spec["slack_weight"]))
    ours = spec["solver"] in ("mpc", "ccp")

    def step(row: int, forecast: Any) -> dict[str, Any]:
        if ours:
            return controller_step(policy, timed, data, row, forecast)[0]
        return reference_step(spec, policy, data, row, forecast)

    warm_row = int(spec["warmup_row"])
    forecast = forecast_at_row(data, config, warm_row)
    if spec["solver"] == "cobyla":
        # No warm start to build (and a full solve takes seconds): one model evaluation
        # takes the one-time set-up.
        import numpy as np

        recent = HistoryWindow(data, warm_row).dataset(0.0, policy.history_rows)
        plan_model = policy.predict(recent, forecast)
        plan_model.value(np.zeros((config.horizon_steps, len(config.room_names))))
        first_s = None
    else:
        # A controller that has been running: set-up, Jacobian method, warm start.
        first_s = step(warm_row, forecast)["total_s"]
    records = _passes(spec, step, data, config)
    for record in records:
        record["input_weight"] = float(input_weight)
    return first_s, records, (policy, step)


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

    import_s = time.perf_counter() - began
    imports_mb = peak_rss_mb()

    model = load_model(spec["model_file"])
    data = load_dataset_csv(spec["eval_file"])
    config = LoopConfig(horizon_steps=int(spec["horizon"]))
    loaded_mb = peak_rss_mb()

    records: list[dict[str, Any]] = []
    first: dict[str, float] = {}
    steps = {}
    for input_weight in spec["input_weights"]:
        first_s, passes, step = run_weight(spec, model, data, config, float(input_weight))
        if first_s is not None:
            first[str(input_weight)] = first_s
        records += passes
        steps[input_weight] = step
    solved_mb = peak_rss_mb()
    traced_peak = _traced_peak(spec, steps, data, config)
    return {
        "family": spec["family"],
        "solver": spec["solver"],
        "horizon": int(spec["horizon"]),
        "records": records,
        "first_solve_s": first,
        "import_s": import_s,
        "heavy_modules": [name for name in HEAVY_MODULES if name in sys.modules],
        "memory_mb": {
            "baseline_rss": baseline_mb,
            "after_imports_rss": imports_mb,
            "after_loading_rss": loaded_mb,
            "peak_rss": solved_mb,
            "solve_increment_rss": solved_mb - loaded_mb,
            "solve_traced_peak": traced_peak / 1024.0**2,
        },
    }


def _traced_peak(spec: dict, steps: dict, data: Any, config: Any) -> float:
    """Python-level peak (bytes) of one instant, measured apart from the timings (tracing
    is slow; COBYLA gets a smaller budget)."""
    row = int(spec["rows"][0])
    policy, step = steps[spec["input_weights"][0]]
    if spec["solver"] == "cobyla":
        budget = min(int(spec["traced_cobyla_iter"]), int(spec["cobyla_max_iter"]))
        traced = dict(spec, cobyla_max_iter=budget)

        def step(row: int, forecast: Any) -> dict[str, Any]:
            return reference_step(traced, policy, data, row, forecast)

    forecast = forecast_at_row(data, config, row)
    forget_solar_positions()
    tracemalloc.start()
    step(row, forecast)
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
