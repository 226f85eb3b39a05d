"""``buildmpc train``: identify a dynamics model from bags or a data set and save it.

The last ``--holdout`` fraction of the rows (in time) is held out: the model is fitted on the
rows before it, the *saved* model is that fit (it is not refitted on all rows), and the
errors printed are those of open-loop predictions on the held-out rows, driven by the inputs
recorded there (one step, and two steps = one hour at Δt = 30 min, the paper's measure).
``--holdout 0`` fits on everything and reports no validation error.
"""

from __future__ import annotations

import argparse
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.models.base import FAMILIES, DynamicsModel
from buildmpc_ros.core.types import Dataset
from buildmpc_ros.core.units import HOUR_S, MINUTE_S
from buildmpc_ros.tools.common import is_tty, jsonable, write_json

#: Options that only some families take: option dest -> (flag, families).
FAMILY_OPTIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "delta": ("--delta", ("armax",)),
    "tau": ("--tau", ("armax",)),
    "fit_method": ("--fit-method", ("armax",)),
    "alpha": ("--alpha", ("armax",)),
    "stable": ("--stable", ("armax",)),
    "trees": ("--trees", ("rf",)),
    "min_samples_leaf": ("--min-samples-leaf", ("rf",)),
    "horizon_max": ("--horizon-max", ("rf",)),
    "hidden": ("--hidden", ("picnn", "ficnn")),
    "epochs": ("--epochs", ("picnn", "ficnn")),
    "seed": ("--seed", ("rf", "picnn", "ficnn")),
}

#: Option dest -> keyword argument of the model class.
HYPERPARAMETER_NAMES = {
    "actuator": "actuator",
    "delta": "delta",
    "tau": "tau",
    "fit_method": "fit_method",
    "alpha": "alpha",
    "stable": "stable",
    "trees": "n_trees",
    "min_samples_leaf": "min_samples_leaf",
    "horizon_max": "horizon_max",
    "hidden": "hidden",
    "epochs": "epochs",
    "seed": "seed",
}

#: One hour of prediction in steps of 30 min.
HOUR_STEPS = 2

INPUT_MEANINGS = {
    "temperature_c": "own room temperature, °C per °C",
    "neighbour_c": "mean neighbour temperature, °C per °C",
    "ambient_c": "ambient temperature, °C per °C",
    "energy_kwh": "actuator energy (heating +, cooling -), °C per kWh",
    "valve_signed": "valve duty (heating +, cooling -), °C per unit duty",
    "valve_supply_k": "duty x (supply - room temperature), °C per K",
}


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train",
        help="identify a dynamics model (ARMAX, RF, PICNN, FICNN) and save it",
        description="Fit a dynamics model on bags or a dataset CSV, validate it on the last "
        "part of the data (open-loop predictions of one step and of one hour), print a report "
        "and save the model fitted on the training part as a .npz model file.",
    )
    parser.add_argument(
        "inputs",
        nargs="*",
        type=Path,
        metavar="INPUT",
        help="bag folders (concatenated in time) or one dataset CSV (buildmpc bag dataset)",
    )
    parser.add_argument("--family", choices=FAMILIES, help="model family")
    parser.add_argument("--output", "-o", type=Path, help="model file to write (.npz)")
    parser.add_argument(
        "--actuator",
        choices=("energy", "valve", "valve_supply"),
        help="actuator input of the model (default energy)",
    )
    armax = parser.add_argument_group("ARMAX (--family armax)")
    armax.add_argument("--delta", type=int, help="highest lag δ (default 3)")
    armax.add_argument("--tau", type=int, help="one-hot solar periods τ (default 9)")
    armax.add_argument(
        "--fit-method",
        choices=("nnls", "lstsq", "lasso"),
        help="nnls: positive coefficients (default); lstsq: unconstrained; lasso: positive "
        "with an L1 penalty",
    )
    armax.add_argument("--alpha", type=float, help="lasso penalty on unit-RMS columns")
    armax.add_argument(
        "--stable",
        action="store_true",
        default=None,
        help="constrain the autoregressive coefficients for a stable recursion",
    )
    forest = parser.add_argument_group("random forest (--family rf)")
    forest.add_argument("--trees", type=int, help="trees per forest (default 200)")
    forest.add_argument(
        "--min-samples-leaf", type=int, help="minimum samples per leaf (default 200)"
    )
    forest.add_argument(
        "--horizon-max", type=int, help="longest horizon, one forest per step (default 14)"
    )
    network = parser.add_argument_group("ICNN (--family picnn, ficnn)")
    network.add_argument(
        "--hidden", type=_widths, help="hidden layer widths, comma separated (default 12,12)"
    )
    network.add_argument("--epochs", type=int, help="largest number of epochs (default 300)")
    parser.add_argument("--seed", type=int, help="random seed (rf, picnn, ficnn; default 0)")
    parser.add_argument(
        "--holdout",
        type=float,
        default=0.2,
        help="last fraction of the rows (in time) held out for validation (default 0.2)",
    )
    parser.add_argument("--report", type=Path, help="also write the report as JSON here")
    parser.add_argument("--no-progress", action="store_true", help="no progress indication")
    parser.set_defaults(handler=handle)


def _widths(text: str) -> tuple[int, ...]:
    try:
        widths = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not widths or any(w < 1 for w in widths):
        raise argparse.ArgumentTypeError(f"widths must be positive integers, got {text!r}")
    return widths


# ---------------------------------------------------------------------- inputs
def load_inputs(paths: Sequence[Path]) -> Dataset:
    """The training set of ``paths``: one dataset CSV, or one or more bag folders.

    Raises
    ------
    ValueError
        No input, a missing path, a mix of files and folders, or a folder that is not a bag.
    """
    from buildmpc_ros.bags.dataset import dataset_from_bag, load_dataset_csv

    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("no input: give one or more bag folders or one dataset CSV")
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        raise ValueError(f"input not found: {', '.join(missing)}")
    files = [p for p in paths if not p.is_dir()]
    if files and len(paths) > 1:
        if all(p.suffix == ".mcap" for p in files):
            return dataset_from_bag(paths)
        raise ValueError(
            "give either one dataset CSV or one or more bag folders, "
            f"not {len(paths)} inputs with files among them"
        )
    if files and files[0].suffix != ".mcap":
        return load_dataset_csv(files[0])
    return dataset_from_bag(paths)


def split_holdout(data: Dataset, fraction: float) -> tuple[Dataset, Dataset | None]:
    """Split off the last ``fraction`` of the rows (the data are in time order).

    Returns the training part and the held-out part (None for ``fraction == 0``).
    """
    if not (math.isfinite(fraction) and 0 <= fraction < 1):
        raise ValueError(f"--holdout must be in [0, 1), got {fraction}")
    order = np.argsort(data.time_s, kind="stable")
    if np.any(order != np.arange(len(data))):
        data = data.select(order)
    if fraction == 0:
        return data, None
    cut = int(round(len(data) * (1.0 - fraction)))
    if cut < 1 or cut >= len(data):
        raise ValueError(
            f"too little data: {len(data)} rows cannot be split with --holdout {fraction}"
        )
    return data.select(slice(0, cut)), data.select(slice(cut, None))


# ---------------------------------------------------------------------- errors
def open_loop_errors(model: DynamicsModel, data: Dataset, steps: int) -> np.ndarray:
    """Errors of ``steps``-step open-loop predictions from every row that can start one.

    The windows and inputs are those of
    :func:`~buildmpc_ros.core.models.evaluation.open_loop_mse` (inputs recorded in the data,
    measured disturbances); the mean of the finite squared errors is that function's value.

    Returns
    -------
    (S, N, R) array
        Predicted minus measured temperature of each window, step and room, °C (NaN where an
        input or the measurement is missing).

    Raises
    ------
    ValueError
        When no row can start a prediction.
    """
    starts = model.valid_starts(data, steps)
    if starts.size == 0:
        raise ValueError(
            f"need at least {model.lags_required + steps} consecutive rows to evaluate a "
            f"{steps}-step prediction, found none"
        )
    predicted = model.predict_windows(data, starts, steps)
    measured = data.temperature_c[starts[:, None] + np.arange(1, steps + 1)[None]]
    return predicted - measured


def mean_square(error: np.ndarray) -> float:
    """Mean of the finite squared entries of ``error`` (NaN when there is none)."""
    error = np.asarray(error, dtype=float)
    finite = error[np.isfinite(error)]
    return float(np.mean(finite**2)) if finite.size else math.nan


def holdout_metrics(model: DynamicsModel, data: Dataset) -> dict[str, Any]:
    """One-step and one-hour open-loop errors on ``data``, overall and per room."""
    result: dict[str, Any] = {"rows": len(data)}
    per_room: dict[str, dict[str, float]] = {r: {} for r in model.room_names}
    for label, steps in (("1step", 1), ("1h", HOUR_STEPS)):
        try:
            error = open_loop_errors(model, data, steps)
        except ValueError as failure:
            raise ValueError(
                f"held-out part ({len(data)} rows) too short: {failure}; "
                "use more data or a larger --holdout"
            ) from None
        mse = mean_square(error)
        if not math.isfinite(mse):
            raise ValueError("no held-out window with finite inputs and measurements")
        result[f"windows_{label}"] = int(error.shape[0])
        result[f"mse_{label}_c2"] = mse
        result[f"rmse_{label}_c"] = math.sqrt(mse)
        for i, room in enumerate(model.room_names):
            room_mse = mean_square(error[..., i])
            per_room[room][f"mse_{label}_c2"] = room_mse
            per_room[room][f"rmse_{label}_c"] = math.sqrt(room_mse)
    result["per_room"] = per_room
    return result


# ---------------------------------------------------------------------- options
def hyperparameters(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword arguments of the model class from the options given; ``ValueError`` for an
    option that the family does not take."""
    family = args.family
    for dest, (flag, families) in FAMILY_OPTIONS.items():
        if getattr(args, dest, None) is not None and family not in families:
            raise ValueError(f"{flag} applies to --family {'/'.join(families)}, not {family}")
    if args.alpha is not None and args.fit_method != "lasso":
        raise ValueError("--alpha applies to --fit-method lasso only")
    values = {
        HYPERPARAMETER_NAMES[dest]: getattr(args, dest)
        for dest in HYPERPARAMETER_NAMES
        if getattr(args, dest, None) is not None
    }
    if family == "rf":
        values.setdefault("n_jobs", 1)
    return values


class FitProgress:
    """An elapsed-time indication (tqdm on stderr) while a fit runs; silent off a TTY.

    The fits are single calls into the core, so there is no fraction done to show: the bar
    counts seconds.
    """

    def __init__(self, enabled: bool, desc: str) -> None:
        self.enabled = enabled and is_tty()
        self.desc = desc
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> FitProgress:
        if self.enabled:
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()
        return self

    def _run(self) -> None:
        from tqdm import tqdm

        with tqdm(desc=self.desc, unit="s", bar_format="{desc}: {elapsed}") as bar:
            while not self._stop.wait(0.5):
                bar.refresh()

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()


@dataclass
class TrainResult:
    model: DynamicsModel
    report: dict[str, Any]


def train(
    data: Dataset,
    family: str,
    parameters: dict[str, Any],
    holdout: float,
    progress: bool = False,
) -> TrainResult:
    """Fit ``family`` on all but the last ``holdout`` of ``data``; validate on the rest.

    Returns the fitted model and the report (JSON-able dict).
    """
    from buildmpc_ros.core.models.evaluation import make_model

    training, held_out = split_holdout(data, holdout)
    model = make_model(family, data.room_names, data.step_s, **parameters)
    with FitProgress(progress, f"fitting {family} on {len(training)} rows"):
        try:
            fit = model.fit(training)
        except ValueError as error:
            raise ValueError(f"too little data to fit ({len(training)} rows): {error}") from None
    report: dict[str, Any] = {
        "family": family,
        "hyperparameters": {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in parameters.items()
        },
        "actuator": model.actuator,
        "rooms": list(model.room_names),
        "step_s": model.step_s,
        "rows": {
            "total": len(data),
            "training": len(training),
            "holdout": len(held_out) if held_out is not None else 0,
        },
        "holdout_fraction": holdout,
        "training_period": _period(training),
        "rows_used": fit.rows_used,
        "fit_time_s": fit.fit_time_s,
        "dof": fit.dof,
        "train_rmse_1step_c": fit.train_rmse_c,
        "details": fit.details,
    }
    if held_out is not None:
        report["holdout_period"] = _period(held_out)
        report["holdout"] = holdout_metrics(model, held_out)
    if family == "armax":
        report["coefficients"] = [
            {"room": room, "input": name, "lag": lag, "value": value}
            for room, name, lag, value in model.coefficient_table()
        ]
    return TrainResult(model, jsonable(report))


def _period(data: Dataset) -> list[str]:
    from buildmpc_ros.core.config import format_time

    return [format_time(float(data.time_s[0])), format_time(float(data.time_s[-1]))]


# ---------------------------------------------------------------------- text report
def format_report(report: dict[str, Any]) -> str:
    """The report as text for the terminal."""
    rows = report["rows"]
    lines = [
        f"family        {report['family']} (actuator {report['actuator']})",
        f"rows          {rows['total']} total: {rows['training']} training "
        f"({report['training_period'][0]} .. {report['training_period'][1]}), "
        f"{rows['holdout']} held out",
        "rows used     " + ", ".join(f"{r} {n}" for r, n in report["rows_used"].items()),
        f"fit time      {report['fit_time_s']:.2f} s",
        f"parameters    {report['dof']} (degrees of freedom, all rooms)",
    ]
    holdout = report.get("holdout")
    if holdout is None:
        lines.append("validation    none (--holdout 0)")
    else:
        period = report["holdout_period"]
        lines.append(f"validation    held-out rows {period[0]} .. {period[1]}")
        lines.append(
            f"  {'room':<14}{'MSE 1 step':>12}{'RMSE 1 step':>13}{'MSE 1 h':>11}{'RMSE 1 h':>11}"
        )
        entries = [*holdout["per_room"].items(), ("all rooms", holdout)]
        for room, values in entries:
            lines.append(
                f"  {room:<14}{_decimals(values['mse_1step_c2']):>12}"
                f"{_decimals(values['rmse_1step_c']):>13}"
                f"{_decimals(values['mse_1h_c2']):>11}{_decimals(values['rmse_1h_c']):>11}"
            )
        step_min = HOUR_S / HOUR_STEPS / MINUTE_S
        lines.append(
            f"  (MSE in °C², RMSE in °C; 1 h = {HOUR_STEPS} open-loop steps of {step_min:g} min)"
        )
    if "coefficients" in report:
        lines.append(format_coefficients(report["coefficients"]))
    return "\n".join(lines)


def _decimals(value: float | None) -> str:
    """An MSE or RMSE of the report with four decimals ("n/a" for None: not finite)."""
    return "n/a" if value is None else f"{value:.4f}"


def format_coefficients(coefficients: list[dict[str, Any]]) -> str:
    """ARMAX coefficients as one line per room and input, lags in columns."""
    lags = sorted({c["lag"] for c in coefficients})
    table: dict[tuple[str, str], dict[int, float]] = {}
    for c in coefficients:
        table.setdefault((c["room"], c["input"]), {})[c["lag"]] = c["value"]
    header = f"  {'input':<18}" + "".join(f"{'lag ' + str(lag):>11}" for lag in lags)
    lines = ["ARMAX coefficients (lag 0 = the step being predicted from)"]
    room = None
    for (name_room, name), values in table.items():
        if name_room != room:
            room = name_room
            lines += [f" room {room}", header + "  meaning"]
        cells = "".join(f"{values.get(lag, math.nan):>11.4g}" for lag in lags)
        lines.append(f"  {name:<18}{cells}  {_meaning(name)}")
    return "\n".join(lines)


def _meaning(name: str) -> str:
    if name in INPUT_MEANINGS:
        return INPUT_MEANINGS[name]
    if name.startswith("solar_"):
        period = name.split("_")[1]
        return f"vertical irradiance in solar period {period}, °C per kW/m²"
    return ""


# ---------------------------------------------------------------------- command
def handle(args: argparse.Namespace) -> int:
    from buildmpc_ros.core.models.files import save_model

    if args.family is None:
        raise ValueError(f"--family is required (one of {', '.join(FAMILIES)})")
    if args.output is None:
        raise ValueError("--output MODEL.npz is required")
    if args.output.is_dir():
        raise ValueError(f"--output {args.output} is a folder; give a file name")
    if not args.output.parent.is_dir():
        raise ValueError(f"folder of --output does not exist: {args.output.parent}")
    parameters = hyperparameters(args)
    data = load_inputs(args.inputs)
    start = time.perf_counter()
    result = train(data, args.family, parameters, args.holdout, progress=not args.no_progress)
    save_model(result.model, args.output)
    result.report["model_file"] = str(args.output)
    result.report["wall_time_s"] = time.perf_counter() - start
    print(format_report(result.report))
    print(f"model file    {args.output}")
    if args.report:
        write_json(args.report, result.report, indent=2)
        print(f"report        {args.report}")
    return 0
