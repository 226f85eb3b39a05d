"""``buildmpc compare``: the comparison from start to end, and its command line."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.models.features import SITE_TOLERANCE_DEG
from buildmpc_ros.core.types import Dataset
from buildmpc_ros.tools.cluster import add_engine_arguments
from buildmpc_ros.tools.common import write_json
from buildmpc_ros.tools.compare.analysis import DailySamples, daily_samples, degree_day_analysis
from buildmpc_ros.tools.compare.cache import RunOutput, TrainingSet, training_dataset
from buildmpc_ros.tools.compare.figures import (
    Figures,
    plot_period,
    plot_summary,
    remove_stale,
    representative_window,
)
from buildmpc_ros.tools.compare.holdout import held_out_text
from buildmpc_ros.tools.compare.options import (
    BASELINE_YEAR,
    CONTROLLERS,
    DEFAULTS,
    DEGREE_DAY_BASE_C,
    HOLDOUT_MARGIN_DAYS,
    INPUT_WEIGHT,
    PERIOD_MODES,
    PERIODS,
    QUICK_CONTROLLERS,
    QUICK_DAYS,
    QUICK_TRAIN_DAYS,
    REGRESSION_SCOPES,
    SLACK_WEIGHT,
    CompareOptions,
)
from buildmpc_ros.tools.compare.report import (
    Analyses,
    ReportInputs,
    WallTimes,
    command_line,
    write_report,
)
from buildmpc_ros.tools.compare.runs import ModelFit, closed_loop_runs, train_models
from buildmpc_ros.tools.compare.summary import Summaries, add_comparisons, run_summary
from buildmpc_ros.tools.compare.tables import write_csv
from buildmpc_ros.tools.weather_option import (
    WeatherChoice,
    add_weather_argument,
    check_same_site,
    read_weather,
)


@dataclass
class CompareResult:
    summaries: Summaries
    analyses: Analyses
    models: dict[str, ModelFit]
    report: Path
    wall: WallTimes


@dataclass
class _Analysis:
    """What the analysis phase gives: the summaries, regressions, daily samples, figures."""

    summaries: Summaries
    analyses: Analyses
    daily: dict[str, dict[str, dict]]
    figures: Figures


def compare(
    options: CompareOptions, command: str = "buildmpc compare", log: Callable[[str], None] = print
) -> CompareResult:
    """Train, run, analyse and report (see the package documentation)."""
    started = time.perf_counter()
    weather, train_weather = compare_weather(options)
    config = weather.apply(LoopConfig())
    options.output.mkdir(parents=True, exist_ok=True)
    remove_stale(options.output / "figures")
    wall = WallTimes()

    phase = time.perf_counter()
    train_config = train_weather.apply(LoopConfig())
    train_data, training = training_dataset(train_config, options, log, train_weather)
    wall.training_set_s = time.perf_counter() - phase

    phase = time.perf_counter()
    models, model_paths = train_models(config, options, training.path, log)
    wall.models_s = time.perf_counter() - phase

    phase = time.perf_counter()
    outputs, wall.runs_reused = closed_loop_runs(config, options, model_paths, log, weather)
    wall.runs_s = time.perf_counter() - phase

    phase = time.perf_counter()
    analysis = analyse(config, options, train_data, outputs)
    wall.analysis_s = time.perf_counter() - phase
    wall.total_s = time.perf_counter() - started

    payload = results_payload(options, config, command, wall, training, models, analysis)
    write_json(options.output / "results.json", payload)
    write_csv(options.output / "summary.csv", analysis.summaries, options.controllers)
    inputs = ReportInputs(
        options,
        config,
        command,
        wall,
        training,
        models,
        analysis.summaries,
        analysis.analyses,
        analysis.figures,
    )
    report = write_report(options.output / "report.md", inputs)
    log(f"report        {report} ({wall.total_s:.0f} s)")
    return CompareResult(analysis.summaries, analysis.analyses, models, report, wall)


def compare_weather(options: CompareOptions) -> tuple[WeatherChoice, WeatherChoice]:
    """The evaluation's and the training's weather (read and checked: one-line errors); a
    ``--train-weather`` file must be of the evaluation weather's site."""
    weather = read_weather(options.weather or None)
    if not options.train_weather:
        return weather, weather
    train_weather = read_weather(options.train_weather, "--train-weather")
    check_same_site(weather, train_weather, "--train-weather")
    if train_weather.sha256 == weather.sha256:
        raise ValueError(
            "--train-weather is the evaluation's weather file; leave it out to hold the "
            "evaluation periods out of the training year instead"
        )
    return weather, train_weather


def analyse(
    config: LoopConfig, options: CompareOptions, train_data: Dataset, outputs: list[RunOutput]
) -> _Analysis:
    """KPIs and comparisons of the runs, the HDSD/CDSD regressions of each period with the
    training year's days beside the runs', and the figures."""
    runs = {(o.controller, o.period): o for o in outputs}
    order = [(c, p) for p in PERIODS for c in options.controllers if (c, p) in runs]
    summaries = add_comparisons({key: run_summary(runs[key], config) for key in order})
    timezone = config.comfort.timezone or "UTC"
    figures_dir = options.output / "figures"
    result = _Analysis(summaries, {}, {}, Figures())
    for period in PERIODS:
        present = {c: runs[(c, period)].dataset for c in options.controllers if (c, period) in runs}
        mode = PERIOD_MODES[period]
        samples: dict[str, DailySamples] = {
            BASELINE_YEAR: daily_samples(train_data, mode, timezone)
        }
        samples |= {c: daily_samples(data, mode, timezone) for c, data in present.items()}
        result.daily[period] = {c: s.to_dict() for c, s in samples.items()}
        result.analyses[period] = {
            scope: degree_day_analysis(samples, period, scope) for scope in REGRESSION_SCOPES
        }
        window = representative_window(options.period_start_s(period), options.days)
        plot_period(
            result.figures,
            period,
            present,
            samples,
            result.analyses[period],
            config,
            window,
            figures_dir,
        )
    result.figures.summary = plot_summary(
        summaries, options.controllers, figures_dir / "summary.png"
    )
    return result


def results_payload(
    options: CompareOptions,
    config: LoopConfig,
    command: str,
    wall: WallTimes,
    training: TrainingSet,
    models: dict[str, ModelFit],
    analysis: _Analysis,
) -> dict[str, Any]:
    """Everything of ``results.json`` (typed parts write themselves with ``to_json()``)."""
    return {
        "command": command,
        "options": {
            "train_start": options.train_start,
            "train_days": options.train_days,
            "seed": options.seed,
            "eval_seed": options.eval_seed,
            "heating_start": options.heating_start,
            "cooling_start": options.cooling_start,
            "days": options.days,
            "controllers": list(options.controllers),
            "quick": options.quick,
            "jobs": options.jobs,
            "training_chunks": [
                {"start": format_time(s), "days": d} for s, d in options.training_chunks()
            ],
            "held_out": held_out_text(options),
            "weather": options.weather,
            "train_weather": options.train_weather,
            "mpc": {
                "input_weight": INPUT_WEIGHT,
                "slack_weight": SLACK_WEIGHT,
                "horizon_steps": config.horizon_steps,
            },
            "degree_day_base_c": DEGREE_DAY_BASE_C,
        },
        "wall_s": wall,
        "training_set": training,
        "models": models,
        "runs": list(analysis.summaries.values()),
        "degree_solar_days": analysis.analyses,
        "daily": analysis.daily,
    }


# -------------------------------------------------------------------------------------- CLI
def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compare",
        help="closed-loop comparison of the controllers (energy, comfort, HDSD/CDSD)",
        description="Train the paper's models on a year of baseline operation, run every "
        "controller in closed loop for a heating and a cooling period, and write a report "
        "(tables, HDSD/CDSD regressions, figures) to the output folder.",
    )
    parser.add_argument(
        "--train-start", help=f"training run start (default {DEFAULTS['train_start']})"
    )
    parser.add_argument(
        "--train-days",
        type=float,
        help=f"training days (default {DEFAULTS['train_days']:g}; "
        f"{QUICK_TRAIN_DAYS:g} per period with --quick)",
    )
    parser.add_argument("--seed", type=int, help="training noise seed; evaluation uses seed + 1")
    parser.add_argument(
        "--heating-start",
        help=f"start of the heating period, ISO date (default {DEFAULTS['heating_start']})",
    )
    parser.add_argument(
        "--cooling-start",
        help=f"start of the cooling period, ISO date (default {DEFAULTS['cooling_start']})",
    )
    parser.add_argument(
        "--days",
        type=float,
        help=f"days per evaluation period (default {DEFAULTS['days']:g}; "
        f"{QUICK_DAYS:g} with --quick)",
    )
    parser.add_argument(
        "--controllers",
        help=f"comma-separated subset of {','.join(CONTROLLERS)} (default all; with --quick "
        f"{','.join(QUICK_CONTROLLERS)})",
    )
    parser.add_argument("--output", type=Path, help=f"report folder (default {DEFAULTS['output']})")
    parser.add_argument(
        "--cache",
        type=Path,
        help=f"folder of the cached training set and models (default {DEFAULTS['cache']})",
    )
    parser.add_argument(
        "--quick", action="store_true", help="short training and periods, small models (tests)"
    )
    parser.add_argument(
        "--jobs", type=int, help=f"local worker processes (default {DEFAULTS['jobs']})"
    )
    add_engine_arguments(
        parser,
        "take closed-loop runs from the records of identical earlier runs in the cache (the "
        "records do not know the code version that made them)",
    )
    # The option's earlier name: --resume is now the default.
    parser.add_argument("--reuse-runs", action="store_true", help=argparse.SUPPRESS)
    add_weather_argument(parser)
    parser.add_argument(
        "--train-weather",
        type=Path,
        metavar="FILE",
        help="train on a year of this weather file (another year of the same site, within "
        f"{SITE_TOLERANCE_DEG:g}°) instead of the evaluation's weather with the evaluation "
        f"periods and {HOLDOUT_MARGIN_DAYS:g} days either side cut out (the default)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.set_defaults(handler=handle)


_FLAGS = (
    "train_start",
    "train_days",
    "seed",
    "heating_start",
    "cooling_start",
    "days",
    "controllers",
    "output",
    "cache",
    "jobs",
    "weather",
    "train_weather",
)


def options_from_args(args: argparse.Namespace) -> tuple[CompareOptions, list[str]]:
    """The options, and the command-line words that set them (for the report)."""
    quick = bool(args.quick)
    values: dict[str, Any] = {}
    explicit: list[str] = ["--quick"] if quick else []
    for name in _FLAGS:
        value = getattr(args, name)
        if value is None:
            continue
        text = f"{value:g}" if isinstance(value, float) else str(value)
        explicit += [f"--{name.replace('_', '-')}", text]
        values[name] = value
    for name in ("weather", "train_weather"):
        if name in values:
            values[name] = str(values[name])
    if "controllers" in values:
        values["controllers"] = tuple(
            c.strip() for c in values["controllers"].split(",") if c.strip()
        )
    elif quick:
        values["controllers"] = QUICK_CONTROLLERS
    if quick:
        values.setdefault("train_days", QUICK_TRAIN_DAYS)
        values.setdefault("days", QUICK_DAYS)
    options = CompareOptions(
        quick=quick,
        progress=not args.no_progress,
        reuse_runs=bool(args.resume or args.reuse_runs),
        scheduler=args.scheduler,
        worker_threads=args.worker_threads,
        **values,
    )
    return options, explicit


def handle(args: argparse.Namespace) -> int:
    options, explicit = options_from_args(args)
    compare(options, command=command_line(explicit))
    return 0
