"""``buildmpc bench``: benchmarks that print their figures beside references from the same run.

Machines that run the benchmarks are shared and noisy, so every figure is printed next to a
reference measured in the same run (the paper's solvers, the core simulation), never against
numbers from another day. Sections (``--only``):

``solvers``
    The paper's computation table (section "Computational performance": N = 6 h at
    Δt = 30 min, λ = 100, R = 0 as in the table and R = 1). Models are identified on a
    baseline data set simulated with the hysteresis controller; the control instants come from
    another simulated period (history and perfect forecasts from its data set). Each
    (model, solver) pair runs in a fresh Python process, timed per instant as model
    evaluation + solve (as in the paper): ARMAX and RF give an affine map solved by OSQP
    (:class:`~buildmpc_ros.core.mpc.qp.AffineMpcSolver`, warm-started over consecutive
    instants as in the controller) and, for reference, by CVXOPT at its default tolerances
    (the paper's solver); PICNN and FICNN are solved by the convex-concave procedure with
    exact gradients (:class:`~buildmpc_ros.core.mpc.convex.ConvexMpcSolver`) and, for
    reference, by SciPy's COBYLA (the paper's solver). Memory: peak resident set size of the
    process (its own high-water mark ``VmHWM``) at start, after imports and model loading,
    and after the solves, and the Python-level peak (``tracemalloc``: NumPy and Python
    objects, not torch's, OSQP's or CVXOPT's C allocations) of one instant's model evaluation
    and solve.
``scaling``
    QP solve time per step for 2, 20 and 100 rooms and N = 14 and 48 on random stable affine
    predictions with the block-lower-triangular shape of an ARMAX model, solved along a closed
    loop of that model (consecutive, similar problems: OSQP warm-starts), OSQP against CVXOPT;
    cases above a size cap are skipped with a note.
``loop``
    Sim-time speed-up of the closed loop: the hysteresis loop through ROS topics
    (:func:`~buildmpc_ros.tools.loop.run_loop`) beside the core simulation of the same days,
    and the MPC-ARMAX loop through ROS beside the core; wall time of a year extrapolated and
    checked against the target of ten minutes.
``bags``
    Record and replay throughput on a year of the graph's topics (the 1-min topics and the
    30-min topics, ~3.7 M messages): BagWriter from serialized messages (messages/s, MB/s,
    file size, resident memory while writing), BagReader, and the bag_player node at rate 0
    into a subscriber node in the same process for a bounded slice.

``--quick`` runs tiny versions of each (for the tests). Intermediate files (simulated data
sets, fitted models, the bag) go to ``--work-dir`` (default ``results/tmp/bench``); data sets
and models are reused by later runs with the same settings unless ``--fresh``.
"""

from __future__ import annotations

# Only the standard library at module level: the benchmark's worker processes import this
# module first, and their baseline memory must not include NumPy or the solvers.
import argparse
import datetime as dt
import hashlib
import json
import math
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

SECTIONS = ("solvers", "scaling", "loop", "bags")
FAMILIES = ("armax", "rf", "picnn", "ficnn")
AFFINE_FAMILIES = ("armax", "rf")
#: Solver pairs per family: (ours, the paper's reference).
SOLVER_PAIRS = {"affine": ("osqp", "cvxopt"), "convex": ("ccp", "cobyla")}
#: The paper's Table "Computational resources" (i7-7500U, N = 6 h, R = 0, λ = 100):
#: solve time, s, and memory, MB. FICNN: "similar results" to PICNN, no figures.
PAPER_FIGURES = {"armax": (0.2, 36.0), "rf": (1.5, 68.0), "picnn": (3.0, 158.0)}
#: CVXOPT's own default tolerances (what the paper ran), not the tests' tight reference ones.
CVXOPT_DEFAULT_TOLERANCES = {"abstol": 1e-7, "reltol": 1e-6, "feastol": 1e-7, "maxiters": 100}
#: Target of the issue: a year of closed loop in under ten minutes of wall time.
YEAR_TARGET_S = 600.0
YEAR_S = 365.0 * 86400.0
#: Objective differences are relative to max(|reference|, OBJECTIVE_FLOOR): the cost of one
#: kelvin-step of comfort violation is λ = 100, so a floor of 1 keeps plans that cost
#: (almost) nothing from turning round-off into large relative figures.
OBJECTIVE_FLOOR = 1.0
DEFAULT_WORK_DIR = Path("results") / "tmp" / "bench"


# ---------------------------------------------------------------------------------------------
# Settings


@dataclass(frozen=True)
class BenchSettings:
    """Sizes of every benchmark; :meth:`full` and :meth:`quick` are the two presets.

    Attributes
    ----------
    quick : bool
    repeat : int
        Passes over each timed measurement (solver instants, scaling sequences, loop runs,
        bag reads); statistics pool all passes.
    families : tuple of str
        Model families of the solver section.
    train_start, eval_start : str
        ISO dates (UTC) of the simulated training and evaluation periods.
    train_days, eval_days : float
        Their lengths, days.
    instants : int
        Consecutive control instants of the affine models (ARMAX, RF).
    convex_instants, cobyla_instants : int
        The first instants of those solved by the convex-concave procedure and by COBYLA.
    input_weights : tuple of float
        R of the cases (λ is ``slack_weight``); COBYLA runs ``cobyla_input_weights`` only.
    convex_horizon : int
        Horizon of the ICNN cases (12 steps = 6 h; the quick preset shortens it).
    cobyla_max_iter : int
        COBYLA's budget of model evaluations.
    traced_cobyla_iter : int
        Its budget in the tracemalloc run: its arrays are allocated in the first iterations,
        while tracing slows its pure-Python iterations down many times.
    hyperparameters : dict family -> dict
        Keyword arguments of the model classes.
    scaling_cases : tuple of (rooms, horizon)
    scaling_solves, cvxopt_solves : int
        Consecutive problems per scaling case for OSQP and (the first of them) CVXOPT.
    scaling_budget_s : float
        Wall time after which a scaling case stops adding solves (at least two are made:
        the first, with OSQP's set-up, and one warm-started).
    osqp_max_entries, cvxopt_max_variables : int
        Size caps of the scaling cases: structural entries of the gain pattern
        (N (N + 1) / 2 R²) for OSQP, duties N R for the dense CVXOPT formulation.
    loop_days, mpc_days : float
        Sim days of the hysteresis loop and of the MPC-ARMAX loop.
    bag_days : float
        Sim days of the benchmark bag (365: a year).
    replay_messages : int
        Replay slice: stop after this many messages ...
    replay_timeout_s : float
        ... or this much wall time.
    """

    quick: bool = False
    repeat: int = 1
    families: tuple[str, ...] = FAMILIES
    train_start: str = "2024-11-10"
    train_days: float = 56.0
    eval_start: str = "2025-01-20"
    eval_days: float = 3.0
    instants: int = 60
    convex_instants: int = 6
    cobyla_instants: int = 1
    input_weights: tuple[float, ...] = (0.0, 1.0)
    cobyla_input_weights: tuple[float, ...] = (0.0, 1.0)
    slack_weight: float = 100.0
    convex_horizon: int = 12
    cobyla_max_iter: int = 20_000
    traced_cobyla_iter: int = 50
    hyperparameters: dict[str, dict[str, Any]] = field(
        default_factory=lambda: {
            "armax": {},
            "rf": {"n_jobs": -1},
            "picnn": {},
            "ficnn": {},
        }
    )
    scaling_cases: tuple[tuple[int, int], ...] = (
        (2, 14),
        (2, 48),
        (20, 14),
        (20, 48),
        (100, 14),
        (100, 48),
    )
    scaling_solves: int = 20
    cvxopt_solves: int = 5
    scaling_budget_s: float = 20.0
    osqp_max_entries: int = 3_000_000
    cvxopt_max_variables: int = 300
    loop_days: float = 14.0
    mpc_days: float = 2.0
    bag_days: float = 365.0
    replay_messages: int = 100_000
    replay_timeout_s: float = 30.0

    @classmethod
    def full(cls, repeat: int = 1) -> BenchSettings:
        return cls(repeat=repeat)

    @classmethod
    def quick_preset(cls, repeat: int = 1) -> BenchSettings:
        small_net = {"hidden": (8,), "epochs": 5, "patience": 5}
        return cls(
            quick=True,
            repeat=repeat,
            families=("armax", "rf", "picnn"),
            train_days=3.0,
            eval_days=1.0,
            instants=6,
            convex_instants=2,
            cobyla_instants=1,
            convex_horizon=4,
            cobyla_input_weights=(0.0,),
            cobyla_max_iter=3000,
            traced_cobyla_iter=20,
            hyperparameters={
                "armax": {},
                "rf": {"n_trees": 8, "min_samples_leaf": 20},
                "picnn": dict(small_net),
                "ficnn": dict(small_net),
            },
            scaling_cases=((2, 14),),
            scaling_solves=5,
            cvxopt_solves=3,
            scaling_budget_s=5.0,
            loop_days=0.25,
            mpc_days=0.25,
            bag_days=20_000 / _MESSAGES_PER_MINUTE / 1440.0,
            replay_messages=2000,
            replay_timeout_s=10.0,
        )

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))


# ---------------------------------------------------------------------------------------------
# Output helpers


class Log:
    """Progress lines on stderr (timestamped), tables on stdout."""

    def __init__(self, progress: bool = True) -> None:
        self.progress = progress
        self.start = time.monotonic()

    def info(self, text: str) -> None:
        print(f"[{time.monotonic() - self.start:7.1f} s] {text}", file=sys.stderr, flush=True)

    @staticmethod
    def out(text: str = "") -> None:
        print(text, flush=True)


def format_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown pipe table with aligned columns."""
    cells = [[_cell(v) for v in row] for row in rows]
    widths = [len(h) for h in headers]
    for row in cells:
        widths = [max(w, len(c)) for w, c in zip(widths, row, strict=True)]

    def line(values: Sequence[str]) -> str:
        return "| " + " | ".join(v.ljust(w) for v, w in zip(values, widths, strict=True)) + " |"

    return "\n".join(
        [line(headers), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
        + [line(r) for r in cells]
    )


def _cell(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        return _number(value)
    return str(value)


def _number(value: float) -> str:
    magnitude = abs(value)
    if magnitude == 0:
        return "0"
    if magnitude >= 1e5:
        return f"{value:,.0f}"
    if magnitude >= 100 or value == round(value):
        return f"{value:.0f}"
    if magnitude >= 1:
        return f"{value:.2f}"
    if magnitude >= 1e-3:
        return f"{value:.3g}"
    return f"{value:.1e}"


def _ms(seconds: float | None) -> float | None:
    return None if seconds is None else 1e3 * seconds


def _median(values: Sequence[float]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(finite) if finite else None


def _percentile(values: Sequence[float], q: float) -> float | None:
    finite = sorted(v for v in values if v is not None and math.isfinite(v))
    if not finite:
        return None
    position = (len(finite) - 1) * q / 100.0
    low, high = math.floor(position), math.ceil(position)
    return finite[low] + (finite[high] - finite[low]) * (position - low)


def relative_difference(ours: float, reference: float) -> float:
    """``(ours - reference) / max(|reference|, OBJECTIVE_FLOOR)``; negative: ours is cheaper."""
    return (ours - reference) / max(abs(reference), OBJECTIVE_FLOOR)


def machine_info() -> dict[str, Any]:
    """nproc, CPU model, memory, load, versions: what the figures were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory_gb = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                memory_gb = round(int(line.split()[1]) / 1024**2, 1)
    except OSError:
        pass
    versions = {"python": platform.python_version()}
    for name in ("numpy", "scipy", "osqp", "cvxopt", "torch", "sklearn", "mcap", "rosbags"):
        try:
            from importlib.metadata import version

            dist = {"sklearn": "scikit-learn"}.get(name, name)
            versions[name] = version(dist)
        except Exception:  # a missing distribution only leaves the version out
            versions[name] = "?"
    return {
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "memory_gb": memory_gb,
        "load_average_start": [round(v, 2) for v in os.getloadavg()],
        "platform": platform.platform(),
        "versions": versions,
    }


def _peak_rss_mb() -> float:
    """Peak resident set size of this process so far, MB.

    Linux's ``VmHWM`` where available: ``ru_maxrss`` survives ``fork`` and ``exec``, so in a
    worker started by a large parent it would report the parent's peak, not the worker's.
    Elsewhere ``ru_maxrss`` (KiB on Linux, bytes on macOS).
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    scale = 1024.0**2 if sys.platform == "darwin" else 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / scale


def _current_rss_mb() -> float | None:
    """Current resident set size, MB (Linux ``/proc``), None where unavailable."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _digest(payload: Any) -> str:
    return hashlib.sha1(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:10]


# ---------------------------------------------------------------------------------------------
# Data sets and models (shared by the solver and loop sections)


@dataclass
class Prepared:
    """Files made by :func:`prepare`.

    Attributes
    ----------
    eval_file : Path
        The evaluation period's data set (CSV).
    model_files : dict family -> Path
    models : dict family -> dict
        Fit time, degrees of freedom and 12-step open-loop MSE on the evaluation data.
    warmup_row : int
        Row of the untimed warm-up instant (the one before the first timed one).
    rows : list of int
        Rows of the evaluation data set that are the timed control instants.
    """

    eval_file: Path
    model_files: dict[str, Path]
    models: dict[str, dict[str, Any]]
    warmup_row: int
    rows: list[int]


#: Rows of history kept before an instant (more than any model's lags).
_HISTORY_MARGIN = 8


def _simulated_dataset(path: Path, start: str, days: float, seed: int, log: Log) -> Any:
    from buildmpc_ros.bags.dataset import load_dataset_csv, save_dataset_csv
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.config import LoopConfig, parse_time
    from buildmpc_ros.core.simulation import simulate
    from buildmpc_ros.tools.progress import SimProgress

    if path.is_file():
        log.info(f"data set {path} (cached)")
        return load_dataset_csv(path)
    config = LoopConfig()
    log.info(f"simulating {days:g} days of the hysteresis baseline from {start} ...")
    began = time.perf_counter()
    with SimProgress(enabled=log.progress, desc="baseline") as bar:
        result = simulate(
            config,
            BaselineController(config),
            parse_time(start),
            days,
            seed=seed,
            progress=bar.update,
        )
    save_dataset_csv(result.dataset, path)
    log.info(f"  {len(result.dataset)} rows in {time.perf_counter() - began:.1f} s -> {path}")
    return result.dataset


def control_rows(data: Any, horizon: int, count: int) -> tuple[int, list[int]]:
    """The warm-up row and ``count`` consecutive heating instants of a data set.

    An instant needs ``_HISTORY_MARGIN`` rows of history before it, ``horizon`` rows after it
    (the perfect forecast) and heating in the step before it.

    Raises
    ------
    ValueError
        If the data set has fewer than ``count + 1`` such consecutive rows.
    """
    import numpy as np

    from buildmpc_ros.core.types import MODE_HEATING

    last = len(data) - horizon - 1
    eligible = [
        row
        for row in range(_HISTORY_MARGIN, last + 1)
        if data.mode[row - 1] == MODE_HEATING
        and np.all(np.isfinite(data.temperature_c[row - _HISTORY_MARGIN : row + 1]))
    ]
    for i in range(len(eligible) - count):
        run = eligible[i : i + count + 1]
        if run[-1] - run[0] == count:
            return run[0], run[1:]
    raise ValueError(
        f"the evaluation data set has no {count + 1} consecutive heating instants with "
        f"{horizon} rows of forecast; lengthen the evaluation period"
    )


def prepare(settings: BenchSettings, work: Path, families: Sequence[str], fresh: bool, log: Log):
    """Simulate (or reuse) the training and evaluation data sets and fit (or reuse) models."""
    from buildmpc_ros.core.models.evaluation import make_model, open_loop_mse
    from buildmpc_ros.core.models.files import save_model

    work.mkdir(parents=True, exist_ok=True)
    data_key = _digest([settings.train_start, settings.train_days, 0])
    eval_key = _digest([settings.eval_start, settings.eval_days, 1])
    train_file = work / f"train_{data_key}.csv"
    eval_file = work / f"eval_{eval_key}.csv"
    if fresh:
        for path in (train_file, eval_file):
            path.unlink(missing_ok=True)
    train = _simulated_dataset(train_file, settings.train_start, settings.train_days, 0, log)
    evaluation = _simulated_dataset(eval_file, settings.eval_start, settings.eval_days, 1, log)
    model_files: dict[str, Path] = {}
    models: dict[str, dict[str, Any]] = {}
    for family in families:
        hyper = settings.hyperparameters.get(family, {})
        key = _digest([data_key, family, hyper])
        path = work / f"{family}_{key}.npz"
        info_path = work / f"{family}_{key}.json"
        if fresh:
            path.unlink(missing_ok=True)
        if path.is_file() and info_path.is_file():
            log.info(f"model {family}: {path} (cached)")
            models[family] = json.loads(info_path.read_text())
        else:
            log.info(f"fitting {family} on {len(train)} rows ...")
            model = make_model(family, train.room_names, train.step_s, **hyper)
            report = model.fit(train)
            save_model(model, path)
            try:
                mse = open_loop_mse(model, evaluation, 12)
            except ValueError:
                mse = float("nan")
            models[family] = {
                "fit_time_s": report.fit_time_s,
                "dof": report.dof,
                "train_rows": len(train),
                "mse_12_steps_c2": mse,
            }
            info_path.write_text(json.dumps(models[family], indent=1))
            log.info(f"  fitted in {report.fit_time_s:.1f} s, {report.dof} parameters")
        model_files[family] = path
    horizon = max(12, settings.convex_horizon)
    warmup, rows = control_rows(evaluation, horizon, settings.instants)
    return Prepared(eval_file, model_files, models, warmup, rows)


# ---------------------------------------------------------------------------------------------
# Solver section: one worker process per (model, solver)


#: Supply temperature of a forecast when the history has none (only the "valve_supply"
#: actuator reads it), °C.
_FALLBACK_SUPPLY_C = 35.0


def _instant(model: Any, data: Any, config: Any, row: int) -> tuple[Any, Any, Any]:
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
        supply_c=float(supplies[-1]) if supplies.size else _FALLBACK_SUPPLY_C,
        mode=MODE_HEATING,
    )
    problem = comfort_problem(config, float(data.time_s[row]), MODE_HEATING)
    return history, forecast, problem


class _TimedPredict:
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


def _case_runner(spec: dict[str, Any], model: Any, config: Any, weights: Any) -> Callable:
    """``run(history, forecast, problem) -> record`` for the case's solver."""
    solver = spec["solver"]
    n, r = config.horizon_steps, len(config.room_names)
    if solver == "osqp":
        from buildmpc_ros.core.mpc.qp import AffineMpcSolver

        qp = AffineMpcSolver(n, r, weights)
    elif solver == "ccp":
        from buildmpc_ros.core.mpc.convex import ConvexMpcSolver

        ccp = ConvexMpcSolver(n, r, weights)

    def run(history: Any, forecast: Any, problem: Any) -> tuple[dict[str, Any], Any, Any]:
        start = time.perf_counter()
        prediction = None
        if solver in ("osqp", "cvxopt"):
            prediction = model.affine(history, forecast)
            model_s = time.perf_counter() - start
            if solver == "osqp":
                solution = qp.solve(prediction, problem, warm_start=True)
            else:
                from buildmpc_ros.core.mpc.reference import solve_with_cvxopt

                solution = solve_with_cvxopt(
                    prediction, problem, weights, tolerances=CVXOPT_DEFAULT_TOLERANCES
                )
            evaluations_s = model_s
        else:
            predict = _TimedPredict(model, model.timeline(history, forecast))
            model_s = time.perf_counter() - start
            if solver == "ccp":
                solution = ccp.solve(predict, problem, warm_start=True)
            else:
                from buildmpc_ros.core.mpc.convex import solve_with_cobyla

                solution = solve_with_cobyla(
                    predict, problem, weights, max_iter=spec["cobyla_max_iter"]
                )
            evaluations_s = model_s + predict.seconds
        total = time.perf_counter() - start
        record = {
            "total_s": total,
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


def _save_failure(folder: Path, name: str, prediction: Any, problem: Any, weights: Any) -> Path:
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


def _forget_solar_positions() -> None:
    """Empty the feature builder's cache of sun positions (keyed by the exact times)."""
    from buildmpc_ros.core.models import features

    clear = getattr(getattr(features, "_cached_elevation", None), "cache_clear", None)
    if clear is not None:
        clear()


def solver_worker(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one (model, solver) case; called in a fresh process by :func:`_run_worker`.

    Returns the per-instant records and the memory figures (see the module documentation).
    """
    baseline_mb = _peak_rss_mb()
    began = time.perf_counter()
    import tracemalloc

    from buildmpc_ros.bags.dataset import load_dataset_csv
    from buildmpc_ros.core.config import LoopConfig
    from buildmpc_ros.core.models.files import load_model, model_class
    from buildmpc_ros.core.mpc.problem import MpcWeights

    model_class(spec["family"])  # the model's own imports (torch for the networks)
    if spec["solver"] == "osqp":
        import buildmpc_ros.core.mpc.qp  # noqa: F401
    elif spec["solver"] == "cvxopt":
        import cvxopt  # noqa: F401

        import buildmpc_ros.core.mpc.reference  # noqa: F401
    else:
        import buildmpc_ros.core.mpc.convex  # noqa: F401
    import_s = time.perf_counter() - began
    imports_mb = _peak_rss_mb()

    model = load_model(spec["model_file"])
    data = load_dataset_csv(spec["eval_file"])
    config = LoopConfig(horizon_steps=int(spec["horizon"]))
    instants = [_instant(model, data, config, row) for row in spec["rows"]]
    warmup = _instant(model, data, config, spec["warmup_row"])
    loaded_mb = _peak_rss_mb()

    records: list[dict[str, Any]] = []
    first: dict[str, float] = {}
    failures: list[str] = []
    runners = {}
    for input_weight in spec["input_weights"]:
        weights = MpcWeights(float(input_weight), float(spec["slack_weight"]))
        run = _case_runner(spec, model, config, weights)
        runners[input_weight] = (run, weights)
        if spec["solver"] == "cobyla":
            # No warm start to build; one model call takes torch's one-time set-up.
            import numpy as np

            _TimedPredict(model, model.timeline(*warmup[:2]))(
                np.zeros((config.horizon_steps, len(config.room_names)))
            )
        else:
            # A controller that has been running: set-up, Jacobian method, warm start.
            record, _, _ = run(*warmup)
            first[str(input_weight)] = record["total_s"]
        for repetition in range(int(spec["repeat"])):
            # Each instant of a running controller is new: no cached solar positions.
            _forget_solar_positions()
            for row, (history, forecast, problem) in zip(spec["rows"], instants, strict=True):
                record, prediction, _ = run(history, forecast, problem)
                record.update(input_weight=float(input_weight), row=row, pass_=repetition)
                records.append(record)
                if not record["usable"] and prediction is not None and spec.get("failures_dir"):
                    name = f"{spec['family']}_{spec['solver']}_R{input_weight:g}_row{row}"
                    path = _save_failure(
                        Path(spec["failures_dir"]), name, prediction, problem, weights
                    )
                    failures.append(str(path))
    solved_mb = _peak_rss_mb()

    # Python-level peak of one instant, measured apart from the timings (tracing is slow).
    run, weights = runners[spec["input_weights"][0]]
    if spec["solver"] == "cobyla":
        budget = min(int(spec["traced_cobyla_iter"]), int(spec["cobyla_max_iter"]))
        traced = dict(spec, cobyla_max_iter=budget)
        run = _case_runner(traced, model, config, weights)
    _forget_solar_positions()
    tracemalloc.start()
    run(*instants[0])
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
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


def _run_worker(spec: dict[str, Any], work: Path) -> dict[str, Any]:
    """Run :func:`solver_worker` in a fresh interpreter and return its result."""
    with tempfile.TemporaryDirectory(dir=work) as folder:
        spec_file = Path(folder) / "spec.json"
        out_file = Path(folder) / "result.json"
        spec_file.write_text(json.dumps(spec))
        completed = subprocess.run(
            [sys.executable, "-m", "buildmpc_ros.tools.bench", "--worker", str(spec_file)],
            env=dict(os.environ, BUILDMPC_BENCH_RESULT=str(out_file)),
            capture_output=True,
            text=True,
        )
        if completed.returncode != 0 or not out_file.is_file():
            tail = "\n".join(completed.stderr.strip().splitlines()[-15:])
            raise RuntimeError(
                f"benchmark worker {spec['family']}/{spec['solver']} failed "
                f"(exit {completed.returncode}):\n{tail}"
            )
        return json.loads(out_file.read_text())


def _worker_main(argv: Sequence[str]) -> int:
    spec = json.loads(Path(argv[0]).read_text())
    result = solver_worker(spec)
    Path(os.environ["BUILDMPC_BENCH_RESULT"]).write_text(json.dumps(result))
    return 0


def _summarise_case(result: dict[str, Any], input_weight: float) -> dict[str, Any]:
    records = [r for r in result["records"] if r["input_weight"] == input_weight]
    totals = [r["total_s"] for r in records]
    return {
        "family": result["family"],
        "solver": result["solver"],
        "input_weight": input_weight,
        "horizon": result["horizon"],
        "solves": len(records),
        "usable": sum(r["usable"] for r in records),
        "statuses": sorted({r["status"] for r in records}),
        "median_s": _median(totals),
        "p99_s": _percentile(totals, 99),
        "max_s": max(totals) if totals else None,
        "first_solve_s": result["first_solve_s"].get(str(input_weight)),
        "model_median_s": _median([r["model_s"] for r in records]),
        "model_share": _median(
            [r["model_evaluations_s"] / r["total_s"] for r in records if r["total_s"] > 0]
        ),
        "iterations_median": _median([float(r["iterations"]) for r in records]),
        "instants": [
            {k: r[k] for k in ("row", "pass_", "total_s", "objective", "status")} for r in records
        ],
    }


def _compare(ours: dict[str, Any], reference: dict[str, Any], input_weight: float) -> dict:
    """Objective of our solver against the reference's on the instants both solved."""
    ref = {
        r["row"]: r["objective"]
        for r in reference["records"]
        if r["input_weight"] == input_weight and r["pass_"] == 0 and r["usable"]
    }
    pairs = [
        (r["objective"], ref[r["row"]])
        for r in ours["records"]
        if r["input_weight"] == input_weight and r["pass_"] == 0 and r["usable"] and r["row"] in ref
    ]
    diffs = [relative_difference(mine, theirs) for mine, theirs in pairs]
    return {
        "pairs": len(diffs),
        "reference_objective_median": _median([theirs for _, theirs in pairs]),
        "median_abs": _median([abs(d) for d in diffs]),
        "max": max(diffs) if diffs else None,
        "min": min(diffs) if diffs else None,
    }


def run_solvers(
    settings: BenchSettings, work: Path, prepared: Prepared, log: Log
) -> dict[str, Any]:
    cases: list[dict[str, Any]] = []
    memory: list[dict[str, Any]] = []
    comparisons: list[dict[str, Any]] = []
    failures: list[str] = []
    for old in (work / "failures").glob("*.npz"):  # from an earlier run
        old.unlink()
    for family in settings.families:
        kind = "affine" if family in AFFINE_FAMILIES else "convex"
        results = {}
        for solver in SOLVER_PAIRS[kind]:
            if kind == "affine":
                rows, weights, horizon = prepared.rows, settings.input_weights, 12
            elif solver == "ccp":
                rows = prepared.rows[: settings.convex_instants]
                weights, horizon = settings.input_weights, settings.convex_horizon
            else:
                rows = prepared.rows[: settings.cobyla_instants]
                weights, horizon = settings.cobyla_input_weights, settings.convex_horizon
            spec = {
                "family": family,
                "solver": solver,
                "model_file": str(prepared.model_files[family]),
                "eval_file": str(prepared.eval_file),
                "rows": rows,
                "warmup_row": prepared.warmup_row,
                "input_weights": list(weights),
                "slack_weight": settings.slack_weight,
                "horizon": horizon,
                "repeat": settings.repeat,
                "cobyla_max_iter": settings.cobyla_max_iter,
                "traced_cobyla_iter": settings.traced_cobyla_iter,
                "failures_dir": str(work / "failures"),
            }
            log.info(
                f"solvers: {family} / {solver}: {len(rows)} instants x R in {list(weights)}"
                f" x {settings.repeat} pass(es), N = {horizon} ..."
            )
            began = time.perf_counter()
            result = _run_worker(spec, work)
            log.info(f"  done in {time.perf_counter() - began:.1f} s")
            results[solver] = result
            failures.extend(result["failures"])
            memory.append({"family": family, "solver": solver, **result["memory_mb"]})
            for input_weight in weights:
                cases.append(_summarise_case(result, float(input_weight)))
        ours, reference = SOLVER_PAIRS[kind]
        reference_weights = (
            settings.cobyla_input_weights if reference == "cobyla" else settings.input_weights
        )
        for input_weight in reference_weights:
            comparison = _compare(results[ours], results[reference], float(input_weight))
            comparisons.append(
                {
                    "family": family,
                    "solver": ours,
                    "reference": reference,
                    "input_weight": float(input_weight),
                    **comparison,
                }
            )
    return {
        "models": prepared.models,
        "instants": {"warmup_row": prepared.warmup_row, "rows": prepared.rows},
        "cases": cases,
        "objective_differences": comparisons,
        "memory_mb": memory,
        "failures": failures,
    }


def print_solvers(section: dict[str, Any], settings: BenchSettings, log: Log) -> None:
    log.out("## solvers: one MPC step, model evaluation + solve")
    log.out()
    log.out(
        f"Horizon 12 steps of 30 min (ICNN: {settings.convex_horizon}), λ = "
        f"{settings.slack_weight:g}; models fitted on {settings.train_days:g} days of the "
        f"hysteresis baseline from {settings.train_start}; instants: consecutive heating steps "
        f"from {settings.eval_start} (another simulated period, perfect forecasts). One untimed "
        "warm-up solve at the instant before the first (a controller that has been running); "
        "OSQP and the convex-concave procedure (ccp) warm-start over consecutive instants, "
        "CVXOPT (default tolerances) and COBYLA start cold as in the paper."
    )
    log.out()
    paper_mb = {}
    headers = [
        "model",
        "R",
        "solver",
        "solves",
        "usable",
        "median ms",
        "p99 ms",
        "max ms",
        "warm-up ms",
        "model ms",
        "model share",
        "iters",
        "paper s",
    ]
    rows = []
    for case in section["cases"]:
        paper = PAPER_FIGURES.get(case["family"])
        reference = case["solver"] in ("cvxopt", "cobyla")
        paper_s = f"{paper[0]:g}" if paper and case["input_weight"] == 0 and reference else None
        if paper:
            paper_mb[case["family"]] = paper[1]
        rows.append(
            [
                case["family"],
                f"{case['input_weight']:g}",
                case["solver"] + (" (paper's)" if reference else ""),
                case["solves"],
                case["usable"],
                _ms(case["median_s"]),
                _ms(case["p99_s"]),
                _ms(case["max_s"]),
                _ms(case["first_solve_s"]),
                _ms(case["model_median_s"]),
                None if case["model_share"] is None else f"{100 * case['model_share']:.0f} %",
                case["iterations_median"],
                paper_s,
            ]
        )
    log.out(format_table(headers, rows))
    log.out()
    log.out(
        "warm-up ms: the untimed first solve (OSQP set-up; for ccp also the choice of the "
        "Jacobian method). model ms: building the prediction (affine map, or the ICNN's input "
        "timeline); model share: median fraction of the step spent in the model (for the ICNN "
        "solvers including every forward evaluation inside the solver, not the backward passes "
        "of its Jacobians); iters: OSQP ADMM iterations, CVXOPT interior-point "
        "iterations, SLSQP iterations summed over the ccp linearisations, COBYLA model "
        "evaluations. paper s: the paper's solve time (i7-7500U, R = 0) beside the run of its "
        "solver."
    )
    log.out()
    rows = []
    for item in section["objective_differences"]:
        rows.append(
            [
                item["family"],
                f"{item['input_weight']:g}",
                f"{item['solver']} vs {item['reference']}",
                item["pairs"],
                item["reference_objective_median"],
                item["median_abs"],
                item["max"],
                item["min"],
            ]
        )
    log.out(
        format_table(
            [
                "model",
                "R",
                "objective",
                "pairs",
                "ref objective",
                "median |rel diff|",
                "max",
                "min",
            ],
            rows,
        )
    )
    log.out()
    log.out(
        "ref objective: median cost of the reference's plans (λ · K-steps of violation + R "
        "duty²); rel diff = (ours - reference) / max(|reference|, 1) per instant solved by "
        "both; negative: our plan is cheaper."
    )
    log.out()
    rows = []
    for item in section["memory_mb"]:
        rows.append(
            [
                item["family"],
                item["solver"],
                item["baseline_rss"],
                item["after_imports_rss"],
                item["after_loading_rss"],
                item["peak_rss"],
                item["peak_rss"] - item["baseline_rss"],
                item["solve_traced_peak"],
                paper_mb.get(item["family"]) if item["solver"] in ("cvxopt", "cobyla") else None,
            ]
        )
    log.out(
        format_table(
            [
                "model",
                "solver",
                "start MB",
                "+imports MB",
                "+model MB",
                "peak MB",
                "peak - start MB",
                "solve traced MB",
                "paper MB",
            ],
            rows,
        )
    )
    log.out()
    log.out(
        "Peak resident set size (the process's own high-water mark VmHWM; ru_maxrss would "
        "carry the parent's peak across fork and exec) of a fresh process per (model, solver): "
        "at start (interpreter + this module), after importing the model's and the solver's "
        "libraries, after loading the model and the instants, and after all solves. solve "
        "traced: tracemalloc peak of one instant's model evaluation and solve (NumPy and "
        "Python objects only; torch, OSQP and CVXOPT allocate in C outside it; COBYLA with "
        f"{settings.traced_cobyla_iter} evaluations, as tracing slows it down many times)."
    )
    if section["failures"]:
        log.out()
        log.out(f"Unsolved instants kept for inspection: {len(section['failures'])} in")
        log.out(f"{Path(section['failures'][0]).parent}")
    log.out()
    rows = [
        [family, info["dof"], info["train_rows"], info["fit_time_s"], info["mse_12_steps_c2"]]
        for family, info in section["models"].items()
    ]
    log.out(
        format_table(["model", "parameters", "training rows", "fit s", "MSE 12 steps K²"], rows)
    )
    log.out()


# ---------------------------------------------------------------------------------------------
# Scaling section


def random_building(rng: Any, rooms: int, step_s: float = 1800.0) -> tuple[Any, Any, Any]:
    """A random stable thermal model of ``rooms`` rooms on a ring, one state per room.

    ``x[k+1] = A x[k] + b * u[k] + c_amb * ambient[k]``: each room loses heat to the ambient
    (time constant chosen so that holding 21 °C at 2 °C takes a duty of 0.2-0.6) and exchanges
    heat with its two ring neighbours (10-30 h); a unit duty raises the room by 0.05-0.5 K per
    step. Rows of ``A`` are positive and sum to less than one, so the model is stable.

    Returns
    -------
    a : (R, R) array
    b : (R,) array, K per unit duty and step
    c_amb : (R,) array, weight of the ambient temperature
    """
    import numpy as np

    dt_h = step_s / 3600.0
    b = rng.uniform(0.05, 0.5, rooms)
    tau_amb = dt_h * 19.0 / (b * rng.uniform(0.2, 0.6, rooms))
    tau_nb = rng.uniform(10.0, 30.0, rooms)
    a = np.diag(1.0 - dt_h / tau_amb)
    if rooms > 1:
        for i in range(rooms):
            for j in {(i - 1) % rooms, (i + 1) % rooms} - {i}:
                a[i, i] -= dt_h / tau_nb[i] / 2.0
                a[i, j] += dt_h / tau_nb[i] / 2.0
    return a, b, dt_h / tau_amb


def impulse_gains(a: Any, b: Any, horizon: int) -> Any:
    """Gains (N, R, N, R) of the duty of step j on the temperature at the end of step k >= j."""
    import numpy as np

    rooms = a.shape[0]
    gain = np.zeros((horizon, rooms, horizon, rooms))
    power = np.diag(b)
    for lag in range(horizon):
        for j in range(horizon - lag):
            gain[j + lag, :, j, :] = power
        power = a @ power
    return gain


def _scaling_case(rooms: int, horizon: int, settings: BenchSettings, log: Log) -> dict[str, Any]:
    import numpy as np

    from buildmpc_ros.core.mpc.problem import MpcProblem, MpcWeights
    from buildmpc_ros.core.mpc.qp import AffineMpcSolver
    from buildmpc_ros.core.mpc.reference import solve_with_cvxopt
    from buildmpc_ros.core.types import AffinePrediction

    entries = horizon * (horizon + 1) // 2 * rooms**2
    variables = horizon * rooms
    case: dict[str, Any] = {
        "rooms": rooms,
        "horizon": horizon,
        "gain_entries": entries,
        "osqp": {"skipped": None},
        "cvxopt": {"skipped": None},
    }
    if entries > settings.osqp_max_entries:
        case["osqp"]["skipped"] = (
            f"{entries:,} structural gain entries > cap {settings.osqp_max_entries:,}"
        )
    if variables > settings.cvxopt_max_variables:
        case["cvxopt"]["skipped"] = (
            f"{variables} duties > cap {settings.cvxopt_max_variables} (dense interior point)"
        )
    if case["osqp"]["skipped"]:
        return case
    rng = np.random.default_rng(1000 * rooms + horizon)
    a, b, c_amb = random_building(rng, rooms)
    gain = impulse_gains(a, b, horizon)
    weights = MpcWeights(1.0, settings.slack_weight)
    solver = AffineMpcSolver(horizon, rooms, weights)
    state = rng.uniform(20.0, 22.0, rooms)
    problems: list[tuple[Any, Any]] = []
    times, iterations, objectives = [], [], []
    first_s = None
    began = time.perf_counter()
    for repetition in range(settings.repeat):
        for step in range(settings.scaling_solves):
            hours = (step + np.arange(horizon)) * 0.5
            ambient = 2.0 + 5.0 * np.sin(2 * np.pi * (hours - 9.0) / 24.0)
            offset = np.zeros((horizon, rooms))
            free = state.copy()
            for k in range(horizon):
                free = a @ free + c_amb * ambient[k]
                offset[k] = free
            ends = (hours + 0.5) % 24.0
            lower = np.where((ends >= 7.0) & (ends < 22.0), 21.0, 20.0)
            problem = MpcProblem(
                lower_c=np.repeat(lower[:, None], rooms, 1), upper_c=np.full((horizon, rooms), 24.0)
            )
            prediction = AffinePrediction(offset, gain)
            start = time.perf_counter()
            solution = solver.solve(prediction, problem, warm_start=True)
            elapsed = time.perf_counter() - start
            if first_s is None:
                first_s = elapsed  # includes OSQP's set-up and factorisation
            else:
                times.append(elapsed)
                iterations.append(float(solution.iterations))
            if repetition == 0:
                problems.append((prediction, problem))
                objectives.append(solution.objective if solution.usable else math.nan)
            duty = solution.duty[0] if solution.usable else np.zeros(rooms)
            state = a @ state + c_amb * ambient[0] + b * duty
            if step >= 1 and time.perf_counter() - began > settings.scaling_budget_s:
                break
    case["osqp"].update(
        solves=len(times) + 1,
        first_s=first_s,
        median_s=_median(times),
        iterations_median=_median(iterations),
    )
    if case["cvxopt"]["skipped"]:
        return case
    ctimes, diffs = [], []
    began = time.perf_counter()
    for i, (prediction, problem) in enumerate(problems[: settings.cvxopt_solves]):
        start = time.perf_counter()
        reference = solve_with_cvxopt(
            prediction, problem, weights, tolerances=CVXOPT_DEFAULT_TOLERANCES
        )
        ctimes.append(time.perf_counter() - start)
        if reference.usable and math.isfinite(objectives[i]):
            diffs.append(relative_difference(objectives[i], reference.objective))
        if i >= 1 and time.perf_counter() - began > settings.scaling_budget_s:
            break
    case["cvxopt"].update(solves=len(ctimes), median_s=_median(ctimes))
    case["objective_max_abs_rel_diff"] = max(abs(d) for d in diffs) if diffs else None
    return case


def run_scaling(settings: BenchSettings, log: Log) -> dict[str, Any]:
    cases = []
    for rooms, horizon in settings.scaling_cases:
        log.info(f"scaling: {rooms} rooms, N = {horizon} ...")
        began = time.perf_counter()
        cases.append(_scaling_case(rooms, horizon, settings, log))
        log.info(f"  done in {time.perf_counter() - began:.1f} s")
    return {"input_weight": 1.0, "slack_weight": settings.slack_weight, "cases": cases}


def print_scaling(section: dict[str, Any], settings: BenchSettings, log: Log) -> None:
    log.out("## scaling: QP solve time per step against the number of rooms and the horizon")
    log.out()
    log.out(
        "Random stable ring-coupled room models (0.05-0.5 K per unit duty and step), comfort "
        f"20/21-24 °C, R = 1, λ = {settings.slack_weight:g}; consecutive problems along the "
        "closed loop of the random model (OSQP warm-starts from the previous plan; its first "
        "solve includes set-up and factorisation and is shown apart); CVXOPT (default "
        "tolerances, dense) on the first of the same problems."
    )
    log.out()
    rows, notes = [], []
    for case in section["cases"]:
        osqp_, cvx = case["osqp"], case["cvxopt"]
        ratio = None
        if osqp_.get("median_s") and cvx.get("median_s"):
            ratio = cvx["median_s"] / osqp_["median_s"]
        rows.append(
            [
                case["rooms"],
                case["horizon"],
                case["horizon"] * case["rooms"],
                case["gain_entries"],
                osqp_.get("solves"),
                _ms(osqp_.get("first_s")),
                _ms(osqp_.get("median_s")),
                osqp_.get("iterations_median"),
                cvx.get("solves"),
                _ms(cvx.get("median_s")),
                ratio,
                case.get("objective_max_abs_rel_diff"),
            ]
        )
        for solver, part in (("OSQP", osqp_), ("CVXOPT", cvx)):
            if part.get("skipped"):
                notes.append(
                    f"{case['rooms']} rooms, N = {case['horizon']}: {solver} skipped, "
                    f"{part['skipped']}"
                )
    log.out(
        format_table(
            [
                "rooms",
                "N",
                "duties",
                "gain entries",
                "OSQP solves",
                "first ms",
                "median ms",
                "iters",
                "CVXOPT solves",
                "CVXOPT median ms",
                "CVXOPT/OSQP",
                "max |rel diff|",
            ],
            rows,
        )
    )
    if notes:
        log.out()
        for note in notes:
            log.out(f"- {note}")
    log.out()


# ---------------------------------------------------------------------------------------------
# Loop section


def run_loop_section(
    settings: BenchSettings, prepared: Prepared | None, log: Log, progress: bool
) -> dict[str, Any]:
    import numpy as np

    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.config import parse_time
    from buildmpc_ros.core.models.files import load_model
    from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings
    from buildmpc_ros.core.simulation import simulate
    from buildmpc_ros.tools.loop import LoopOptions, read_loop_config, run_loop
    from buildmpc_ros.tools.progress import SimProgress

    runs: list[dict[str, Any]] = []

    def record(name: str, via: str, days: float, walls: list[float], **extra: Any) -> None:
        wall = statistics.median(walls)
        sim_s = days * 86400.0
        year = wall * YEAR_S / sim_s
        runs.append(
            {
                "name": name,
                "via": via,
                "days": days,
                "wall_s": wall,
                "walls_s": walls,
                "speedup": sim_s / wall,
                "year_wall_s": year,
                "meets_year_target": year < YEAR_TARGET_S,
                **extra,
            }
        )

    options = LoopOptions(days=settings.loop_days)
    config = read_loop_config(options)
    start_s = parse_time(options.start)
    walls, lost = [], 0
    for _ in range(settings.repeat):
        log.info(f"loop: hysteresis through ROS, {settings.loop_days:g} days ...")
        with SimProgress(enabled=progress, desc="ros hysteresis") as bar:
            result = run_loop(options, progress=bar.update)
        walls.append(result.wall_s)
        lost += result.lost_commands
        log.info(f"  {result.wall_s:.1f} s")
    record("hysteresis", "ROS graph", settings.loop_days, walls, lost_commands=lost)
    walls = []
    for _ in range(settings.repeat):
        log.info(f"loop: hysteresis in the core, {settings.loop_days:g} days ...")
        began = time.perf_counter()
        with SimProgress(enabled=progress, desc="core hysteresis") as bar:
            simulate(
                config, BaselineController(config), start_s, settings.loop_days, progress=bar.update
            )
        walls.append(time.perf_counter() - began)
        log.info(f"  {walls[-1]:.1f} s")
    record("hysteresis", "core simulate", settings.loop_days, walls)

    if prepared is not None and "armax" in prepared.model_files:
        model_file = prepared.model_files["armax"]
        mpc_options = LoopOptions(days=settings.mpc_days, controller="mpc", model=model_file)
        walls, lost = [], 0
        for _ in range(settings.repeat):
            log.info(f"loop: MPC-ARMAX through ROS, {settings.mpc_days:g} days ...")
            with SimProgress(enabled=progress, desc="ros mpc") as bar:
                result = run_loop(mpc_options, progress=bar.update)
            walls.append(result.wall_s)
            lost += result.lost_commands
            log.info(f"  {result.wall_s:.1f} s")
        record("MPC-ARMAX", "ROS graph", settings.mpc_days, walls, lost_commands=lost)
        walls, fallbacks, solve_times = [], 0, []
        for _ in range(settings.repeat):
            log.info(f"loop: MPC-ARMAX in the core, {settings.mpc_days:g} days ...")
            model = load_model(model_file, room_names=config.room_names, step_s=config.step_s)
            policy = MpcPolicy(config, model, MpcSettings())
            began = time.perf_counter()
            with SimProgress(enabled=progress, desc="core mpc") as bar:
                result = simulate(config, policy, start_s, settings.mpc_days, progress=bar.update)
            walls.append(time.perf_counter() - began)
            fallbacks += sum(bool(d.get("fallback")) for d in result.decisions)
            solve_times += [d.get("solve_time_s", math.nan) for d in result.decisions]
            log.info(f"  {walls[-1]:.1f} s")
        record(
            "MPC-ARMAX",
            "core simulate",
            settings.mpc_days,
            walls,
            fallbacks=fallbacks,
            solve_median_s=float(np.nanmedian(solve_times)) if solve_times else None,
        )
    return {"start": options.start, "year_target_s": YEAR_TARGET_S, "runs": runs}


def print_loop(section: dict[str, Any], settings: BenchSettings, log: Log) -> None:
    log.out("## loop: closed-loop sim-time speed-up")
    log.out()
    log.out(
        f"From {section['start']}, default apartment; ROS graph: every node in one process "
        "through real topics in lock step on sim time (run_loop, no recording); core: "
        "simulate() with the same core objects. year: wall time extrapolated to 365 days, "
        f"target {YEAR_TARGET_S / 60:.0f} min."
    )
    log.out()
    rows = []
    for run in section["runs"]:
        extra = []
        if "lost_commands" in run:
            extra.append(f"lost commands {run['lost_commands']}")
        if "fallbacks" in run:
            extra.append(f"fallbacks {run['fallbacks']}")
        if run.get("solve_median_s") is not None:
            extra.append(f"median solve {1e3 * run['solve_median_s']:.1f} ms")
        rows.append(
            [
                run["name"],
                run["via"],
                run["days"],
                run["wall_s"],
                f"{run['speedup']:,.0f}x",
                f"{run['year_wall_s'] / 60:.1f} min",
                "yes" if run["meets_year_target"] else "no",
                ", ".join(extra),
            ]
        )
    log.out(
        format_table(
            ["controller", "via", "sim days", "wall s", "speed-up", "year", "< 10 min", "notes"],
            rows,
        )
    )
    log.out()


# ---------------------------------------------------------------------------------------------
# Bag section

#: Raw 1-minute topics per minute: 3 room temperatures, heat meter, valve states, weather,
#: valve command.
_MESSAGES_PER_MINUTE = 7


@dataclass
class _Template:
    """A serialized message whose stamp and some float64 fields are patched per message."""

    topic: str
    type_name: str
    data: bytes
    value_offsets: list[int]
    little: bool


def _locate(data: bytes, value: float, little: bool) -> int:
    import struct

    needle = struct.pack("<d" if little else ">d", value)
    index = data.find(needle)
    if index < 0 or data.find(needle, index + 1) >= 0:
        raise RuntimeError(f"marker value {value} not found exactly once in the template")
    return index


def _templates(room_names: Sequence[str]) -> tuple[list[_Template], list[_Template]]:
    """1-minute and 30-minute message templates of the graph's topics.

    Fields to vary are set to marker values, serialized with rclpy, and their byte offsets
    located, so messages can be made by patching bytes (fast) rather than serializing each.
    """
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import Header

    from buildmpc_ros.bags import topics
    from buildmpc_ros.msg import (
        DutyCycles,
        HeatMeter,
        RoomEnergy,
        RoomStates,
        ValveStates,
        WeatherForecast,
        WeatherObservation,
    )

    rooms = list(room_names)
    marker = iter(1000.0 + 0.123456789 * k for k in range(1, 10_000))

    def header(frame: str = "") -> Header:
        return Header(stamp=Time(sec=1_700_000_000, nanosec=0), frame_id=frame)

    def build(topic: str, msg: Any, markers: list[float]) -> _Template:
        data = bytes(serialize_message(msg))
        little = data[1] == 1
        if not little:  # the patching below writes little-endian values
            raise RuntimeError(f"{topic}: expected little-endian CDR from rclpy")
        return _Template(
            topic,
            topics.type_for_topic(topic),
            data,
            [_locate(data, m, little) for m in markers],
            little,
        )

    minute, half_hour = [], []
    for room in rooms:
        m = next(marker)
        minute.append(
            build(
                topics.room_temperature_topic(room),
                Temperature(header=header(room), temperature=m, variance=0.01),
                [m],
            )
        )
    m = [next(marker) for _ in range(3)]
    minute.append(
        build(
            topics.HEAT_METER,
            HeatMeter(
                header=header(),
                thermal_power_w=m[0],
                period_s=60.0,
                heating_energy_j=m[1],
                cooling_energy_j=0.0,
                supply_temperature_c=m[2],
                return_temperature_c=30.0,
                mass_flow_kg_s=0.1,
                mode=1,
                valid=True,
            ),
            m,
        )
    )
    for topic in (topics.VALVE_STATES, topics.VALVE_COMMAND):
        minute.append(
            build(
                topic,
                ValveStates(header=header(), room_names=rooms, open=[True] * len(rooms)),
                [],
            )
        )
    m = [next(marker) for _ in range(2)]
    minute.append(
        build(
            topics.WEATHER_OBSERVATION,
            WeatherObservation(
                header=header(),
                ambient_temperature_c=m[0],
                global_horizontal_irradiance_w_m2=m[1],
            ),
            m,
        )
    )
    m = [next(marker) for _ in rooms]
    half_hour.append(
        build(
            topics.ROOM_STATES,
            RoomStates(
                header=header(),
                room_names=rooms,
                temperature_c=m,
                last_temperature_c=[21.0] * len(rooms),
                quality=[0] * len(rooms),
                sample_count=[30] * len(rooms),
                period_s=1800.0,
            ),
            m,
        )
    )
    m = [next(marker) for _ in range(24)]
    half_hour.append(
        build(
            topics.WEATHER_FORECAST,
            WeatherForecast(
                header=header(),
                start=Time(sec=1_700_000_000, nanosec=0),
                step_s=1800.0,
                ambient_temperature_c=m[:12],
                global_horizontal_irradiance_w_m2=m[12:],
                source="file",
                error_model="none",
            ),
            m,
        )
    )
    m = [next(marker) for _ in rooms]
    half_hour.append(
        build(
            topics.ROOM_ENERGY,
            RoomEnergy(
                header=header(),
                period_start=Time(sec=1_700_000_000, nanosec=0),
                period_s=1800.0,
                room_names=rooms,
                energy_j=m,
                mean_power_w=[500.0] * len(rooms),
                valve_duty=[0.5] * len(rooms),
                supply_temperature_c=34.0,
                mode=1,
                metered_energy_j=1e6,
                unallocated_energy_j=0.0,
                valid=True,
            ),
            m,
        )
    )
    m = [next(marker) for _ in rooms]
    half_hour.append(
        build(
            topics.DUTY_CYCLES,
            DutyCycles(
                header=header(),
                room_names=rooms,
                duty=m,
                period_s=1800.0,
                controller="hysteresis",
                fallback=False,
            ),
            m,
        )
    )
    return minute, half_hour


def _folder_size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.iterdir() if p.is_file())


def run_bags(settings: BenchSettings, work: Path, keep: bool, log: Log) -> dict[str, Any]:
    import struct

    import numpy as np

    from buildmpc_ros.bags.reader import BagReader
    from buildmpc_ros.bags.writer import BagWriter
    from buildmpc_ros.core.building import default_building
    from buildmpc_ros.core.config import parse_time

    rooms = default_building().room_names
    minute, half_hour = _templates(rooms)
    minutes = max(30, int(round(settings.bag_days * 1440)))
    start_ns = int(parse_time("2025-01-01") * 1e9)
    folder = work / ("bag_quick" if settings.quick else "bag_year")
    rng = np.random.default_rng(0)

    def messages(count_minutes: int):
        """(topic, cdr, stamp_ns) in time order, values a daily sine plus noise."""
        pack_stamp = struct.Struct("<iI")
        for block in range(0, count_minutes, 1440):
            span = min(1440, count_minutes - block)
            phase = np.sin(2 * np.pi * (block + np.arange(span)) / 1440.0)
            noise = rng.normal(0.0, 0.05, (span, 64))
            for i in range(span):
                stamp_ns = start_ns + (block + i) * 60_000_000_000
                sec, nanosec = divmod(stamp_ns, 1_000_000_000)
                group = minute + (half_hour if (block + i) % 30 == 0 else [])
                for template in group:
                    data = bytearray(template.data)
                    pack_stamp.pack_into(data, 4, sec, nanosec)
                    for j, offset in enumerate(template.value_offsets):
                        struct.pack_into(
                            "<d", data, offset, 20.0 + 2.0 * phase[i] + noise[i, j % 64]
                        )
                    yield template.topic, data, stamp_ns

    # Cost of making the messages alone, to tell it apart from the writer's.
    sample_minutes = min(minutes, 20_000)
    began = time.perf_counter()
    made = sum(1 for _ in messages(sample_minutes))
    make_per_message_s = (time.perf_counter() - began) / made

    log.info(f"bags: writing {minutes / 1440:g} days of the graph's topics to {folder} ...")
    if folder.exists():
        shutil.rmtree(folder)
    rss_samples: list[tuple[int, float | None]] = []
    payload = 0
    count = 0
    rss_before = _current_rss_mb()
    began = time.perf_counter()
    with BagWriter(folder) as writer:
        for template in minute + half_hour:
            writer.add_topic(template.topic, template.type_name)
        sample_every = max(1, minutes * _MESSAGES_PER_MINUTE // 20)
        for topic, data, stamp_ns in messages(minutes):
            writer.write(topic, data, stamp_ns)
            payload += len(data)
            count += 1
            if count % sample_every == 0:
                rss_samples.append((count, _current_rss_mb()))
    write_s = time.perf_counter() - began
    rss_after = _current_rss_mb()
    size = _folder_size(folder)
    rss_values = [v for _, v in rss_samples if v is not None]
    write = {
        "messages": count,
        "topics": len(minute) + len(half_hour),
        "sim_days": minutes / 1440.0,
        "wall_s": write_s,
        "messages_per_s": count / write_s,
        "payload_mb": payload / 1e6,
        "payload_mb_per_s": payload / 1e6 / write_s,
        "file_mb": size / 1e6,
        "file_mb_per_s": size / 1e6 / write_s,
        "make_message_us": 1e6 * make_per_message_s,
        "rss_before_mb": rss_before,
        "rss_first_sample_mb": rss_values[0] if rss_values else None,
        "rss_max_mb": max(rss_values) if rss_values else None,
        "rss_after_mb": rss_after,
        "rss_samples": rss_samples,
    }
    log.info(f"  {count:,} messages in {write_s:.1f} s, {size / 1e6:.1f} MB")

    reads = []
    for _ in range(settings.repeat):
        log.info("bags: reading it back with BagReader.messages ...")
        began = time.perf_counter()
        read_count = read_bytes = 0
        with BagReader(folder) as reader:
            for _, _, _, data in reader.messages():
                read_count += 1
                read_bytes += len(data)
        reads.append(time.perf_counter() - began)
        if read_count != count or read_bytes != payload:
            raise RuntimeError(
                f"read back {read_count} messages / {read_bytes} bytes, wrote {count} / {payload}"
            )
        log.info(f"  {reads[-1]:.1f} s")
    read_s = statistics.median(reads)
    read = {
        "messages": count,
        "wall_s": read_s,
        "messages_per_s": count / read_s,
        "payload_mb_per_s": payload / 1e6 / read_s,
    }

    replays = []
    for history, own_executor in REPLAY_VARIANTS:
        where = "its own executor thread" if own_executor else "the player's executor"
        log.info(
            f"bags: replaying with bag_player at rate 0 into a {history} subscriber in {where} "
            f"(up to {settings.replay_messages:,} messages or {settings.replay_timeout_s:g} s) ..."
        )
        replays.append(_replay(folder, settings, minute + half_hour, history, own_executor))
        log.info(
            f"  {replays[-1]['received']:,} of {replays[-1]['published']:,} messages received "
            f"in {replays[-1]['wall_s']:.1f} s"
        )
    if not keep:
        shutil.rmtree(folder)
    return {"bag": str(folder), "kept": keep, "write": write, "read": read, "replay": replays}


#: Replay variants: (subscriber history, subscriber in an executor thread of its own). The
#: first gives the player's lossless pace; the others use the nodes' own QoS (reliable, keep
#: last 50), beside the player in its own thread and in the player's executor (as
#: InProcessGraph runs a whole graph).
REPLAY_VARIANTS = (("keep-all", True), ("keep-last-50", True), ("keep-last-50", False))


def _replay(
    folder: Path,
    settings: BenchSettings,
    templates: Sequence[_Template],
    history: str,
    own_executor: bool,
) -> dict:
    """Play the first ``replay_messages`` (in bag time) at rate 0 into a subscriber node."""
    import threading

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSHistoryPolicy, QoSProfile

    from buildmpc_ros.nodes.bag_player import BagPlayerNode
    from buildmpc_ros.nodes.bag_recorder import message_class
    from buildmpc_ros.nodes.base import RELIABLE_QOS
    from buildmpc_ros.testing import RosHarness

    qos = RELIABLE_QOS
    if history == "keep-all":
        qos = QoSProfile(
            depth=RELIABLE_QOS.depth,
            history=QoSHistoryPolicy.KEEP_ALL,
            reliability=RELIABLE_QOS.reliability,
            durability=RELIABLE_QOS.durability,
        )
    received = [0]
    last = [0.0]

    def count(_: Any) -> None:
        received[0] += 1
        last[0] = time.monotonic()

    # Every 1-min topic once a minute, the others (30-min topics) once in 30 minutes.
    per_minute = _MESSAGES_PER_MINUTE + (len(templates) - _MESSAGES_PER_MINUTE) / 30.0
    duration_s = 60.0 * settings.replay_messages / per_minute
    with RosHarness() as ros:
        subscriber = Node("bench_subscriber", context=ros.context)
        for template in templates:
            subscriber.create_subscription(
                message_class(template.type_name), template.topic, count, qos
            )
        stop = threading.Event()
        thread = executor = None
        if own_executor:
            executor = SingleThreadedExecutor(context=ros.context)
            executor.add_node(subscriber)

            def spin() -> None:
                while not stop.is_set():
                    executor.spin_once(timeout_sec=0.01)

            thread = threading.Thread(target=spin, daemon=True)
            thread.start()
        else:
            ros.executor.add_node(subscriber)
        player = ros.add_node(
            BagPlayerNode,
            use_sim_time=False,
            parameters={"player": {"bag": str(folder), "rate": 0.0, "duration_s": duration_s}},
        )
        began = time.monotonic()
        finished = ros.spin_until(lambda: player.done, settings.replay_timeout_s)
        played_s = time.monotonic() - began
        player.done = True  # past the time limit: publish no more
        # Let the subscriber take what is still queued.
        quiet_since, before = time.monotonic(), received[0]
        while time.monotonic() - quiet_since < 0.5 and time.monotonic() - began < (
            settings.replay_timeout_s + 10.0
        ):
            ros.spin_once(0.02)
            if received[0] != before:
                quiet_since, before = time.monotonic(), received[0]
        published = player.published
        if thread is not None:
            stop.set()
            thread.join()
            executor.remove_node(subscriber)
            executor.shutdown()
        else:
            ros.executor.remove_node(subscriber)
        subscriber.destroy_node()
    delivered_s = (last[0] - began) if received[0] else float("nan")
    return {
        "subscriber_history": history,
        "own_executor": own_executor,
        "finished": finished,
        "bag_seconds": duration_s,
        "published": published,
        "received": received[0],
        "lost": published - received[0],
        "played_s": played_s,
        "wall_s": delivered_s,
        "published_per_s": published / played_s if played_s > 0 else None,
        "messages_per_s": received[0] / delivered_s if received[0] else None,
        "limit_messages": settings.replay_messages,
        "limit_s": settings.replay_timeout_s,
    }


def print_bags(section: dict[str, Any], settings: BenchSettings, log: Log) -> None:
    write, read, replays = section["write"], section["read"], section["replay"]
    log.out("## bags: record and replay throughput")
    log.out()
    log.out(
        f"{write['sim_days']:g} sim days of {write['topics']} topics: the 1-min topics (3 room "
        "temperatures, heat meter, valve states, weather, valve command) and the 30-min topics "
        "(room states, forecast, room energy, duty cycles); CDR from rclpy templates with the "
        "stamps and values patched per message; zstd chunks of 1 MiB."
    )
    log.out()
    rows = [
        [
            "write (BagWriter)",
            write["messages"],
            write["wall_s"],
            write["messages_per_s"],
            write["payload_mb_per_s"],
            f"file {write['file_mb']:.1f} MB ({write['file_mb_per_s']:.2f} MB/s)",
        ],
        [
            "read (BagReader.messages)",
            read["messages"],
            read["wall_s"],
            read["messages_per_s"],
            read["payload_mb_per_s"],
            "",
        ],
    ]
    for replay in replays:
        rows.append(
            [
                f"replay -> {replay['subscriber_history']} subscriber, "
                + ("own executor thread" if replay["own_executor"] else "player's executor"),
                replay["received"],
                replay["wall_s"],
                replay["messages_per_s"],
                None,
                f"published {replay['published']:,} in {replay['played_s']:.1f} s "
                f"({_cell(replay['published_per_s'])}/s), not received {replay['lost']:,}"
                + ("" if replay["finished"] else ", stopped by the time limit"),
            ]
        )
    log.out(format_table(["", "messages", "wall s", "messages/s", "CDR MB/s", "notes"], rows))
    log.out()
    log.out(
        f"Making one message (copy and patch the template) costs {write['make_message_us']:.1f} "
        "µs of the write figure. Writer memory (resident set): "
        f"{_cell(write['rss_before_mb'])} MB before, {_cell(write['rss_first_sample_mb'])} MB at "
        f"5 %, {_cell(write['rss_max_mb'])} MB at most, {_cell(write['rss_after_mb'])} MB after "
        "closing. Replay: the first "
        f"{replays[0]['bag_seconds'] / 3600:.1f} h of the bag (~{replays[0]['limit_messages']:,} "
        f"messages; time limit {replays[0]['limit_s']:g} s) played by the bag_player node at rate "
        "0 into a subscriber node in the same process (deserializing every message; reliable, "
        "keep all or the nodes' keep last 50), spun in an executor thread of its own or in the "
        "player's executor. At rate 0 the player waits for every message to be acknowledged, "
        "which DDS does when the message reaches the subscriber's queue, not its callback: a "
        "keep-last subscriber that falls behind loses messages."
    )
    log.out()


# ---------------------------------------------------------------------------------------------
# Command


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="benchmarks: MPC solvers, QP scaling, closed-loop speed, bag throughput",
        description="Run the benchmarks and print their figures beside references measured in "
        "the same run (the paper's solvers CVXOPT and COBYLA, the core simulation).",
    )
    parser.add_argument(
        "--only",
        default=",".join(SECTIONS),
        help=f"comma-separated sections to run, of {','.join(SECTIONS)} (default: all)",
    )
    parser.add_argument(
        "--repeat", type=int, default=1, help="passes over every timed measurement (default 1)"
    )
    parser.add_argument("--quick", action="store_true", help="tiny versions (a smoke test)")
    parser.add_argument("--json", type=Path, help="also write all figures as JSON to this file")
    parser.add_argument(
        "--work-dir",
        type=Path,
        default=DEFAULT_WORK_DIR,
        help=f"intermediate files: data sets, models, the bag (default {DEFAULT_WORK_DIR})",
    )
    parser.add_argument(
        "--fresh", action="store_true", help="simulate and fit again instead of reusing files"
    )
    parser.add_argument("--keep", action="store_true", help="keep the benchmark bag")
    parser.add_argument("--no-progress", action="store_true", help="no progress output")
    parser.set_defaults(handler=handle)


def command_line(args: argparse.Namespace) -> str:
    """The options of this run as a ``buildmpc bench`` command."""
    parts = ["buildmpc", "bench"]
    if args.only != ",".join(SECTIONS):
        parts += ["--only", args.only]
    if args.repeat != 1:
        parts += ["--repeat", str(args.repeat)]
    if args.quick:
        parts.append("--quick")
    if args.json:
        parts += ["--json", str(args.json)]
    if Path(args.work_dir) != DEFAULT_WORK_DIR:
        parts += ["--work-dir", str(args.work_dir)]
    parts += [flag for flag, on in (("--fresh", args.fresh), ("--keep", args.keep)) if on]
    if args.no_progress:
        parts.append("--no-progress")
    return " ".join(parts)


def parse_sections(text: str) -> list[str]:
    wanted = [s.strip() for s in text.split(",") if s.strip()]
    unknown = [s for s in wanted if s not in SECTIONS]
    if unknown or not wanted:
        raise ValueError(f"--only takes sections of {','.join(SECTIONS)}, got {text!r}")
    return [s for s in SECTIONS if s in wanted]


def handle(args: argparse.Namespace) -> int:
    sections = parse_sections(args.only)
    if args.repeat < 1:
        raise ValueError(f"--repeat must be >= 1, got {args.repeat}")
    settings = (
        BenchSettings.quick_preset(args.repeat) if args.quick else BenchSettings.full(args.repeat)
    )
    log = Log(progress=not args.no_progress)
    work = Path(args.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    # A graph of its own: never talk to another run's nodes on this machine.
    if "ROS_DOMAIN_ID" not in os.environ and ("loop" in sections or "bags" in sections):
        from buildmpc_ros.testing import isolated_domain_id

        os.environ["ROS_DOMAIN_ID"] = str(isolated_domain_id())
    command = command_line(args)
    report: dict[str, Any] = {
        "machine": machine_info(),
        "command": command,
        "settings": settings.to_dict(),
        "sections": {},
    }
    began = time.monotonic()
    prepared = None
    if "solvers" in sections or "loop" in sections:
        families = settings.families if "solvers" in sections else ("armax",)
        prepared = prepare(settings, work, families, args.fresh, log)
    report["prepare_s"] = time.monotonic() - began
    log.out(
        f"# buildmpc bench{' --quick' if settings.quick else ''}: "
        f"{report['machine']['date']}, {report['machine']['nproc']} x "
        f"{report['machine']['cpu']}, load {report['machine']['load_average_start']}"
    )
    log.out()
    printers = {
        "solvers": print_solvers,
        "scaling": print_scaling,
        "loop": print_loop,
        "bags": print_bags,
    }
    for name in sections:
        section_began = time.monotonic()
        if name == "solvers":
            section = run_solvers(settings, work, prepared, log)
        elif name == "scaling":
            section = run_scaling(settings, log)
        elif name == "loop":
            section = run_loop_section(settings, prepared, log, not args.no_progress)
        else:
            section = run_bags(settings, work, args.keep, log)
        section["wall_s"] = time.monotonic() - section_began
        report["sections"][name] = section
        printers[name](section, settings, log)
        log.out(f"({name}: {section['wall_s']:.0f} s of wall time)")
        log.out()
    report["wall_s"] = time.monotonic() - began
    report["machine"]["load_average_end"] = [round(v, 2) for v in os.getloadavg()]
    log.out(
        f"Total {report['wall_s']:.0f} s, of which {report['prepare_s']:.0f} s preparing data "
        f"sets and models; load average at the end {report['machine']['load_average_end']}."
    )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1, default=_json_default))
    return 0


def _json_default(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


__all__ = [
    "BenchSettings",
    "add_parser",
    "control_rows",
    "format_table",
    "impulse_gains",
    "machine_info",
    "random_building",
    "relative_difference",
    "solver_worker",
]

if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--worker":
        sys.exit(_worker_main(sys.argv[2:]))
    print("usage: buildmpc bench (this module is run directly only as a worker)", file=sys.stderr)
    sys.exit(2)
