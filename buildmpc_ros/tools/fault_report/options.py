"""The options of ``buildmpc faults``: the parser, the effective options, the standard
scenario and the building of a params file."""

from __future__ import annotations

import argparse
import math
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import Fault, FaultScenario
from buildmpc_ros.core.units import DAY_S, HOUR_S
from buildmpc_ros.tools.cluster import Engine, add_engine_arguments
from buildmpc_ros.tools.weather_option import add_weather_argument, read_weather

CONTROLLERS = ("armax", "hysteresis")
GATE_CHOICES = ("off", "on", "both")
DEFAULT_DAYS = 14.0
DEFAULT_TRAINING_DAYS = 28.0
QUICK_DAYS = 2.0
QUICK_TRAINING_DAYS = 5.0


# ---------------------------------------------------------------------------- scenarios
def standard_scenario(days: float, quick: bool = False) -> FaultScenario:
    """One fault of each kind, each in its own run, in the middle of a run of ``days``.

    The night faults start at 18:00 UTC of the day before the middle day (heating demand
    is highest in the night, when the bounds are tight), the blinds at 08:00 UTC of the
    middle day (sun). ``quick``: valve link, sensor NaN and solver time limit, shorter.
    """
    if days < 2.0:
        raise ValueError(f"the standard scenario needs --days >= 2, got {days:g}; give --scenario")
    middle = DAY_S / HOUR_S * math.floor(days / 2.0)
    night, day = middle - 6.0, middle + 8.0
    if quick:
        faults = [
            Fault("valve_link_lost", night, 6.0),
            Fault("sensor_nan", night, 6.0, "living"),
            Fault("solver_time_limit", night, 3.0),
        ]
    else:
        faults = [
            Fault("valve_link_lost", night, 12.0),
            Fault("sensor_freeze", night, 12.0, "bedroom_1"),
            Fault("sensor_drift", night, 12.0, "bedroom_1", {"rate_k_per_h": 0.25}),
            Fault("sensor_nan", night, 6.0, "living"),
            Fault("sensor_silent", night, 6.0, "bedroom_2"),
            Fault("meter_stopped", night, 6.0),
            Fault("forecast_stopped", night, 6.0),
            Fault("forecast_jump", night, 24.0, params={"offset_k": 5.0}),
            Fault("blinds_opened", day, 6.0, params={"factor": 2.0}),
            Fault("solver_time_limit", night, 6.0),
            Fault("controller_restart", night, 1.0),
            Fault("clock_jump_back", night, 6.0, params={"seconds": HOUR_S}),
        ]
    return FaultScenario(tuple(faults))


# ---------------------------------------------------------------------------- options
@dataclass
class FaultOptions:
    """Effective options of a fault study (after ``--quick`` defaults), checked."""

    controller: str = "armax"
    start: str = "2025-01-13"
    days: float = DEFAULT_DAYS
    scenario: Path | None = None
    output: Path = Path("results/faults")
    quick: bool = False
    training_days: float = DEFAULT_TRAINING_DAYS
    seed: int = 0
    jobs: int = 1
    gate: str = "both"
    config: Path | None = None
    progress: bool = True
    weather: Path | None = None
    scheduler: str | None = None
    worker_threads: int = 1

    @property
    def engine(self) -> Engine:
        """Where the runs go: ``jobs`` local workers or the cluster of ``scheduler``."""
        return Engine(
            jobs=self.jobs,
            scheduler=self.scheduler,
            progress=self.progress,
            worker_threads=self.worker_threads,
        )

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"--controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.gate not in GATE_CHOICES:
            raise ValueError(f"--quality-gate must be one of {GATE_CHOICES}, got {self.gate!r}")
        if not (math.isfinite(self.days) and self.days > 0):
            raise ValueError(f"--days must be > 0, got {self.days}")
        if not (math.isfinite(self.training_days) and self.training_days >= 1):
            raise ValueError(f"--training-days must be >= 1, got {self.training_days}")
        if self.jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {self.jobs}")
        if self.worker_threads < 1:
            raise ValueError(f"--worker-threads must be >= 1, got {self.worker_threads}")
        parse_time(self.start)
        self.weather_choice = read_weather(self.weather)

    @property
    def start_s(self) -> float:
        return parse_time(self.start)

    @property
    def end_s(self) -> float:
        return self.start_s + self.days * DAY_S

    @property
    def command(self) -> str:
        """The command line that reproduces this study."""
        parts = ["buildmpc", "faults", "--controller", self.controller, "--start", self.start]
        parts += ["--days", f"{self.days:g}", "--training-days", f"{self.training_days:g}"]
        if self.scenario is not None:
            parts += ["--scenario", str(self.scenario)]
        parts += ["--quality-gate", self.gate, "--seed", str(self.seed)]
        if self.config is not None:
            parts += ["--config", str(self.config)]
        if self.weather is not None:
            parts += ["--weather", str(self.weather)]
        if self.quick:
            parts.append("--quick")
        parts += ["--jobs", str(self.jobs)]
        if self.scheduler is not None:
            parts += ["--scheduler", self.scheduler]
        parts += ["--output", str(self.output)]
        return " ".join(shlex.quote(part) for part in parts)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "faults",
        help="inject faults (lost valve link, sensors, meter, forecast, solver, restarts) "
        "into the closed loop and report how it copes",
        description="Run the fault-free closed loop and one run per fault (the standard set, "
        "or each fault of --scenario), and report per fault the comfort violation and energy "
        "against the fault-free run, the time to recover, the fallback steps and reasons, "
        "and the checks every run must pass (exit code 1 if one fails).",
    )
    parser.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="armax",
        help="MPC with an ARMAX identified on the baseline (default), or the hysteresis",
    )
    parser.add_argument("--start", default="2025-01-13", help="start date/time, ISO 8601 UTC")
    parser.add_argument(
        "--days",
        type=float,
        help=f"sim days per run (default {DEFAULT_DAYS:g}; --quick {QUICK_DAYS:g})",
    )
    parser.add_argument(
        "--scenario",
        type=Path,
        help="YAML file with a list of faults (kind, start, duration_h, room, parameters); "
        "each fault is run on its own",
    )
    parser.add_argument(
        "--output",
        type=Path,
        default=Path("results/faults"),
        help="folder for report.md, faults.png and faults.json (default results/faults)",
    )
    parser.add_argument(
        "--quick", action="store_true", help="3 faults, 2 days, 5 training days (for tests)"
    )
    parser.add_argument(
        "--training-days",
        type=float,
        help="days of hysteresis baseline before --start to identify the ARMAX on "
        f"(default {DEFAULT_TRAINING_DAYS:g}; --quick {QUICK_TRAINING_DAYS:g})",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of sensor and meter noise")
    parser.add_argument(
        "--jobs", type=int, default=1, help="local worker processes (default 1: none)"
    )
    add_engine_arguments(parser, None)
    parser.add_argument(
        "--quality-gate",
        choices=GATE_CHOICES,
        help="hand the controller NaN for flagged room states: off (as the nodes do now), "
        "on, or both (sensor faults run twice; default both, --quick off)",
    )
    parser.add_argument("--config", type=Path, help="ROS 2 params file of the building")
    add_weather_argument(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    from buildmpc_ros.tools.fault_report.command import handle

    parser.set_defaults(handler=handle)


def options_from_args(args: argparse.Namespace) -> FaultOptions:
    quick = bool(args.quick)
    return FaultOptions(
        controller=args.controller,
        start=args.start,
        days=args.days if args.days is not None else (QUICK_DAYS if quick else DEFAULT_DAYS),
        scenario=args.scenario,
        output=args.output,
        quick=quick,
        training_days=(
            args.training_days
            if args.training_days is not None
            else (QUICK_TRAINING_DAYS if quick else DEFAULT_TRAINING_DAYS)
        ),
        seed=args.seed,
        jobs=args.jobs,
        gate=args.quality_gate or ("off" if quick else "both"),
        config=args.config,
        progress=not args.no_progress,
        weather=args.weather,
        scheduler=args.scheduler,
        worker_threads=args.worker_threads,
    )


def read_config(path: Path | None) -> tuple[LoopConfig, dict[str, Any]]:
    """The building (``/**`` section) and the ``mpc_node`` MPC parameters of a params file."""
    if path is None:
        return LoopConfig(), {}
    import yaml

    if not path.is_file():
        raise ValueError(f"config file not found: {path}")
    document = yaml.safe_load(path.read_text()) or {}
    shared = (document.get("/**") or {}).get("ros__parameters", {})
    mpc = ((document.get("mpc_node") or {}).get("ros__parameters") or {}).get("mpc", {})
    return LoopConfig.from_dict(shared), dict(mpc)
