"""``buildmpc faults``: faults and hostile input in the closed loop, and how the loop copes.

Protocol:

1. Model: an ARMAX (the paper's configuration: δ = 3, τ = 9, energy input, NNLS) identified
   on ``--training-days`` of the hysteresis baseline just before ``--start`` (core
   simulation, same seed). ``--controller hysteresis`` runs the baseline instead.
2. The fault-free reference and one run per fault (the standard set of
   :func:`standard_scenario`, or each fault of ``--scenario FILE.yaml``), all from
   ``--start`` for ``--days`` with the same seed and weather, through
   :func:`~buildmpc_ros.core.simulation.simulate` with the fault injected
   (:mod:`buildmpc_ros.core.faults`). With ``--quality-gate both`` the sensor faults run a
   second time with the controller handed NaN for flagged room states.
3. Per fault, against the reference: comfort violation (K·h, true temperatures) and energy
   (kWh, true hydronic energy), the time to recover, the fallback steps and reasons, what an
   operator sees, and the checks every run must pass (:func:`~buildmpc_ros.core.faults.
   run_checks`). A failed check makes the command exit with 1.

Outputs in ``--output``: ``report.md`` (with the command), ``faults.png`` (violation and energy
deltas per fault) and ``faults.json`` (every number).
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig, format_time, parse_time
from buildmpc_ros.core.faults import (
    NODE_BEHAVIOUR,
    Check,
    Fault,
    FaultEffect,
    FaultScenario,
    fault_effect,
    run_checks,
    truth_kpis,
)
from buildmpc_ros.core.sensing import QUALITY_OK
from buildmpc_ros.core.types import MODE_OFF

CONTROLLERS = ("armax", "hysteresis")
GATE_CHOICES = ("off", "on", "both")
ARMAX_PARAMETERS = {"delta": 3, "tau": 9, "actuator": "energy", "fit_method": "nnls"}
#: Faults whose effect depends on what the controller does with flagged room states.
GATED_KINDS = ("sensor_freeze", "sensor_nan", "sensor_silent", "clock_jump_back")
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
    middle = 24.0 * math.floor(days / 2.0)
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
            Fault("clock_jump_back", night, 6.0, params={"seconds": 3600.0}),
        ]
    return FaultScenario(tuple(faults))


# ---------------------------------------------------------------------------- options
@dataclass
class FaultOptions:
    controller: str = "armax"
    start: str = "2025-01-13"
    days: float = 14.0
    scenario: Path | None = None
    output: Path = Path("results/faults")
    quick: bool = False
    training_days: float = 28.0
    seed: int = 0
    jobs: int = 1
    gate: str = "both"
    config: Path | None = None
    progress: bool = True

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
        parse_time(self.start)

    @property
    def start_s(self) -> float:
        return parse_time(self.start)

    @property
    def end_s(self) -> float:
        return self.start_s + self.days * 86400.0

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
        if self.quick:
            parts.append("--quick")
        parts += ["--jobs", str(self.jobs), "--output", str(self.output)]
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
    parser.add_argument("--days", type=float, help="sim days per run (default 14; --quick 2)")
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
        "(default 28; --quick 5)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of sensor and meter noise")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument(
        "--quality-gate",
        choices=GATE_CHOICES,
        help="hand the controller NaN for flagged room states: off (as the nodes do now), "
        "on, or both (sensor faults run twice; default both, --quick off)",
    )
    parser.add_argument("--config", type=Path, help="ROS 2 params file of the building")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=handle)


def options_from_args(args: argparse.Namespace) -> FaultOptions:
    quick = bool(args.quick)
    return FaultOptions(
        controller=args.controller,
        start=args.start,
        days=args.days if args.days is not None else (QUICK_DAYS if quick else 14.0),
        scenario=args.scenario,
        output=args.output,
        quick=quick,
        training_days=(
            args.training_days
            if args.training_days is not None
            else (QUICK_TRAINING_DAYS if quick else 28.0)
        ),
        seed=args.seed,
        jobs=args.jobs,
        gate=args.quality_gate or ("off" if quick else "both"),
        config=args.config,
        progress=not args.no_progress,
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


# ---------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class RunTask:
    """One closed-loop run (picklable: the model travels as a model file)."""

    name: str
    controller: str
    model_path: str | None
    config: dict[str, Any]
    mpc: dict[str, Any]
    start_s: float
    days: float
    seed: int
    scenario: dict[str, Any]


def run_task(task: RunTask) -> tuple[str, Any, float]:
    """Run one task; returns (name, SimulationResult, wall seconds)."""
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.simulation import simulate

    started = time.perf_counter()
    config = LoopConfig.from_dict(task.config)
    if task.controller == "hysteresis":
        controller = BaselineController(config)
    else:
        from buildmpc_ros.core.models.files import load_model
        from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings

        model = load_model(task.model_path, room_names=config.room_names, step_s=config.step_s)
        controller = MpcPolicy(config, model, MpcSettings.from_dict(task.mpc))
    scenario = FaultScenario.from_dict(task.scenario)
    result = simulate(config, controller, task.start_s, task.days, task.seed, faults=scenario)
    return task.name, result, time.perf_counter() - started


def run_all(tasks: Sequence[RunTask], jobs: int, progress: bool) -> dict[str, tuple[Any, float]]:
    """Run the tasks (in ``jobs`` processes); results by name."""
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), unit="run", desc="faults")
    results: dict[str, tuple[Any, float]] = {}
    try:
        if jobs == 1:
            for task in tasks:
                name, result, wall = run_task(task)
                results[name] = (result, wall)
                if bar is not None:
                    bar.update()
        else:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                for name, result, wall in pool.map(run_task, tasks):
                    results[name] = (result, wall)
                    if bar is not None:
                        bar.update()
    finally:
        if bar is not None:
            bar.close()
    return results


def train_armax(
    config: LoopConfig, options: FaultOptions, log: Callable[[str], None]
) -> tuple[Any, dict[str, Any]]:
    """Identify the ARMAX on the hysteresis baseline before the start."""
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.models.evaluation import make_model
    from buildmpc_ros.core.simulation import simulate

    begin = options.start_s - options.training_days * 86400.0
    log(
        f"training     {options.training_days:g} days of hysteresis baseline from "
        f"{format_time(begin)}"
    )
    started = time.perf_counter()
    baseline = simulate(
        config, BaselineController(config), begin, options.training_days, options.seed
    )
    model = make_model("armax", config.room_names, config.step_s, **ARMAX_PARAMETERS)
    fit = model.fit(baseline.dataset)
    info = {
        "training_start": format_time(begin),
        "training_days": options.training_days,
        "rows": len(baseline.dataset),
        "train_rmse_1step_c": {k: float(v) for k, v in fit.train_rmse_c.items()},
        "wall_s": time.perf_counter() - started,
    }
    return model, info


# ---------------------------------------------------------------------------- analysis
@dataclass
class FaultRow:
    """One run of one fault, analysed."""

    name: str
    fault: Fault
    gated: bool
    effect: FaultEffect
    checks: list[Check]
    mode_off_steps: int
    wall_s: float

    @property
    def passed(self) -> bool:
        return all(check.passed for check in self.checks)

    @property
    def operator_signal(self) -> str:
        """What an operator saw during this run (from its record)."""
        bits = []
        if self.effect.episodes:
            bits.append(f"{self.effect.episodes} fallback onset(s)")
        if self.effect.qualities:
            bits.append(
                "quality " + ", ".join(f"{k}×{v}" for k, v in sorted(self.effect.qualities.items()))
            )
        nodes = sorted(
            {line.split("[", 1)[1].split("]", 1)[0] for line in self.effect.log if "[" in line}
            - {"mpc_node"}
        )
        if nodes:
            bits.append("warnings: " + ", ".join(nodes))
        return "; ".join(bits) if bits else "nothing"


def mode_off_steps(result: Any, begin: float, end: float, step_s: float) -> int:
    """Control instants in the fault's window (+ one step) at which the MPC decided in mode
    off although the plant was heating or cooling (no RoomEnergy told it the mode)."""
    record = result.faults
    times = record.decision_time_s
    rows = (times >= begin - 1e-6) & (times <= end + step_s + 1e-6)
    off = (record.energy_mode == MODE_OFF) & (record.truth.mode != MODE_OFF)
    return int(np.sum(rows & off & record.controller_up))


def analyse(
    name: str,
    fault: Fault,
    gated: bool,
    result: Any,
    reference: Any,
    config: LoopConfig,
    options: FaultOptions,
    wall_s: float,
) -> FaultRow:
    effect = fault_effect(0, result, reference, config)
    checks = run_checks(result, config, options.end_s)
    begin, end = result.faults.windows_s[0]
    # Only the MPC takes its mode from RoomEnergy; the hysteresis keeps the metered one.
    off = mode_off_steps(result, begin, end, config.step_s) if options.controller == "armax" else 0
    return FaultRow(
        name=name,
        fault=fault,
        gated=gated,
        effect=effect,
        checks=checks,
        mode_off_steps=off,
        wall_s=wall_s,
    )


# ---------------------------------------------------------------------------- outputs
def plot_deltas(rows: Sequence[FaultRow], path: Path, title: str) -> Path:
    """Horizontal bars: comfort violation and energy against the fault-free run, per fault."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    labels = [row.effect.label + (" [gate]" if row.gated else "") for row in rows]
    colours = ["tab:purple" if row.gated else "tab:blue" for row in rows]
    y = np.arange(len(rows))
    height = 0.4 + 0.35 * len(rows)
    figure, axes = plt.subplots(1, 2, figsize=(12, max(3.0, height)), sharey=True)
    panels = (
        ([row.effect.violation_delta_kh for row in rows], "Δ comfort violation [K·h]"),
        ([row.effect.energy_delta_kwh for row in rows], "Δ energy [kWh]"),
    )
    for axis, (values, xlabel) in zip(axes, panels, strict=True):
        axis.barh(y, values, color=colours)
        if max(abs(v) for v in values) > 20.0:
            # One fault can be a hundred times another: a symmetric log keeps both visible.
            axis.set_xscale("symlog", linthresh=1.0)
            axis.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
            xlabel += " (symmetric log scale)"
        axis.margins(x=0.25)
        axis.set_xlabel(xlabel)
        axis.axvline(0.0, color="k", lw=0.8)
        axis.grid(axis="x", alpha=0.3)
        for yi, value in zip(y, values, strict=True):
            axis.annotate(
                f"{value:+.2f}",
                (value, yi),
                xytext=(3 if value >= 0 else -3, 0),
                textcoords="offset points",
                ha="left" if value >= 0 else "right",
                va="center",
                fontsize=8,
            )
    axes[0].set_yticks(y, labels, fontsize=8)
    axes[0].invert_yaxis()
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _recovery(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f}"


def _reasons(effect: FaultEffect, limit: int = 2) -> str:
    if not effect.reasons:
        return "—"
    text = "; ".join(f"{reason} ×{count}" for reason, count in effect.reasons[:limit])
    more = len(effect.reasons) - limit
    return (text + f"; +{more} more") if more > 0 else text


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def report_markdown(
    options: FaultOptions,
    config: LoopConfig,
    rows: Sequence[FaultRow],
    reference: dict[str, Any],
    training: dict[str, Any] | None,
    figure: Path,
    wall_s: float,
) -> str:
    lines = [
        "# Faults and hostile input in the closed loop",
        "",
        "Generated by:",
        "",
        "```",
        options.command,
        "```",
        "",
        f"Controller: **{'MPC with ARMAX' if options.controller == 'armax' else 'hysteresis'}**"
        f"; runs of {options.days:g} days from {format_time(options.start_s)}, seed "
        f"{options.seed}, the default weather year; control step {config.step_s:g} s, horizon "
        f"{config.horizon_steps} steps. Every fault runs on its own against the fault-free "
        "reference (same seed, weather, model). Numbers are from the core closed loop "
        "(`core.simulation.simulate`, which test/tools/test_loop.py shows equal to the node "
        "graph), with each fault injected where it happens in the graph (`core.faults`).",
        "",
    ]
    if training is not None:
        rmse = ", ".join(f"{k} {v:.3f}" for k, v in training["train_rmse_1step_c"].items())
        lines += [
            f"Model: ARMAX {ARMAX_PARAMETERS}, identified on {training['training_days']:g} days "
            f"of the hysteresis baseline from {training['training_start']} "
            f"({training['rows']} rows; one-step training RMSE °C: {rmse}).",
            "",
        ]
    lines += [
        f"Fault-free reference: comfort violation {reference['violation_kh']:.2f} K·h (all "
        f"rooms; {reference['below_kh']:.2f} below the lower bound, "
        f"{reference['above_kh']:.2f} above the upper), energy "
        f"{reference['energy_kwh']:.2f} kWh, {reference['fallback_steps']} fallback steps "
        f"({'; '.join(_cell(r) for r in reference['fallback_reasons']) or 'none'}), checks "
        f"{'pass' if reference['passed'] else 'FAIL'}.",
        "",
        "Comfort violation and energy are computed from the *true* room temperatures and the "
        "true hydronic energy (a faulty sensor or meter must not hide its own effect), summed "
        "over the rooms, for the whole run, minus the reference. *Recovery*: hours from the "
        "fault's end to the first control instant at which the controller is out of fallback "
        "and every room is within the bounds (or no more than 0.1 K further out than in the "
        "reference); n/a: not within the run. *Fallback steps*: control instants in fallback "
        "from the fault's start on at which the reference was not; *reasons* are theirs, "
        "numbers replaced by N. *Checks*: duty cycles "
        "finite and in [0, 1]; a decision at every control instant; one data row per "
        "instant; every raw step's valve state is the PWM of the commanded duty (or the held "
        "state while the valve link is lost).",
        "",
        "## Results",
        "",
        "| fault | window (UTC) | Δ violation [K·h] (below / above) | Δ energy [kWh] | "
        "recovery [h] | fallback steps | reasons | operator sees | checks |",
        "|---|---|---:|---:|---:|---:|---|---|---|",
    ]
    for row in rows:
        effect = row.effect
        failed = [c.name for c in row.checks if not c.passed]
        lines.append(
            "| "
            + " | ".join(
                [
                    _cell(effect.label + (" [gate]" if row.gated else "")),
                    f"{effect.window[0][5:16]} → {effect.window[1][5:16]}",
                    f"{effect.violation_delta_kh:+.2f} ({effect.below_delta_kh:+.2f} / "
                    f"{effect.above_delta_kh:+.2f})",
                    f"{effect.energy_delta_kwh:+.2f}",
                    _recovery(effect.recovery_h),
                    str(effect.fallback_steps),
                    _cell(_reasons(effect)),
                    _cell(row.operator_signal),
                    "pass" if not failed else _cell("FAIL: " + "; ".join(failed)),
                ]
            )
            + " |"
        )
    lines += ["", f"![violation and energy deltas per fault]({figure.name})", ""]
    gated = [row for row in rows if row.gated]
    if gated:
        lines += [
            "Rows marked *[gate]* run the same fault with the controller handed NaN for every "
            "room state whose quality is not ok (`FaultScenario.unusable_quality`). The nodes "
            "do not gate: `nodes/convert.py::room_states_from_msg` passes on any finite value, "
            "so the held or frozen reading reaches the controller; the gated rows show what "
            "gating would change.",
            "",
        ]
    lines += notes(rows)
    lines += [
        "## What each part of the loop does, per fault",
        "",
        "| kind | the nodes | the operator sees |",
        "|---|---|---|",
    ]
    for kind, (nodes, operator) in NODE_BEHAVIOUR.items():
        lines.append(f"| {kind} | {_cell(nodes)} | {_cell(operator)} |")
    lines += [
        "",
        'The MPC logs one line at the onset of a fallback ("fallback to hysteresis: '
        '<reason>") and one at recovery ("MPC recovered from fallback"); DutyCycles.fallback '
        "and MpcPlan.fallback_reason carry it on every step. The other nodes throttle their "
        "warnings in wall time; the report lists them once per episode.",
        "",
        "## Log lines per fault",
        "",
    ]
    for row in rows:
        lines.append(f"**{_cell(row.effect.label)}{' [gate]' if row.gated else ''}**")
        lines.append("")
        shown = row.effect.log[:8]
        lines += [f"    {line}" for line in shown] or ["    (none)"]
        if len(row.effect.log) > len(shown):
            lines.append(f"    ... {len(row.effect.log) - len(shown)} more")
        lines.append("")
    lines += [
        "## Not covered",
        "",
        "- The numbers come from the core closed loop. The nodes play the same faults "
        "themselves (`buildmpc run --faults FILE`, parameter `faults.scenario_file`), and "
        "test/tools/test_faults_graph.py shows the node graph under a scenario giving the "
        "core loop's run bit for bit; the mpc_node process killed and restarted is tested "
        "with real processes in test/nodes/test_mpc_restart.py. Hostile messages: "
        "test/nodes/test_bad_input.py and test/nodes/test_hostile_input.py.",
        "- One fault per run; combinations can be given with --scenario (still one run per fault).",
        "",
        f"Wall time: {wall_s:.0f} s on {options.jobs} process(es).",
        "",
    ]
    return "\n".join(lines)


def notes(rows: Sequence[FaultRow]) -> list[str]:
    """Observations drawn from the runs."""
    out = ["## Observations", ""]
    silent = [
        row.effect.label
        for row in rows
        if not row.gated
        and row.operator_signal == "nothing"
        and row.effect.violation_delta_kh > 0.5
    ]
    if silent:
        out.append(
            "- Faults that cost comfort and that nothing in the loop reports: "
            + ", ".join(silent)
            + "."
        )
    for row in rows:
        if row.mode_off_steps:
            out.append(
                f"- {row.effect.label}: at {row.mode_off_steps} control instants the MPC "
                "decided in mode off (no RoomEnergy told it the mode): every valve "
                "closed, no fallback flag, while the plant was heating or cooling."
            )
        effect = row.effect
        if effect.above_delta_kh > 0.5 and effect.above_delta_kh > 2 * abs(effect.below_delta_kh):
            out.append(
                f"- {effect.label}: {effect.above_delta_kh:+.2f} K·h above the upper bound: "
                "with heating only in this season, not heating is all a controller can do."
            )
        if not row.gated and effect.fallback_steps and effect.violation_delta_kh < -0.5:
            out.append(
                f"- {effect.label}: {effect.fallback_steps} steps of hysteresis fallback gave "
                f"{effect.violation_delta_kh:+.2f} K·h against the MPC over the same hours "
                f"({effect.below_delta_kh:+.2f} below / {effect.above_delta_kh:+.2f} above "
                "the bounds): the reference MPC is not better than its fallback everywhere."
            )
    by_kind: dict[str, dict[bool, FaultRow]] = {}
    for row in rows:
        by_kind.setdefault(row.name.split("+")[0], {})[row.gated] = row
    for pair in by_kind.values():
        if True in pair and False in pair:
            plain, gated = pair[False], pair[True]
            out.append(
                f"- {plain.effect.label}: without the gate Δ violation "
                f"{plain.effect.violation_delta_kh:+.2f} K·h, {plain.effect.episodes} fallback "
                f"onset(s); with it {gated.effect.violation_delta_kh:+.2f} K·h, "
                f"{gated.effect.episodes} onset(s), recovery "
                f"{_recovery(gated.effect.recovery_h)} h."
                + (
                    " The gate costs comfort here: the fallback gives a room without a "
                    "measurement duty 0 (no heat on a guess), where the held value was close."
                    if gated.effect.violation_delta_kh > plain.effect.violation_delta_kh + 0.5
                    else ""
                )
            )
    failed = [row.effect.label for row in rows if not row.passed]
    out.append(
        "- Every check passed in every run."
        if not failed
        else "- Checks FAILED in: " + ", ".join(failed) + "."
    )
    out.append("")
    return out


def payload(
    options: FaultOptions,
    rows: Sequence[FaultRow],
    reference: dict[str, Any],
    training: dict[str, Any] | None,
    wall_s: float,
) -> dict[str, Any]:
    return {
        "command": options.command,
        "controller": options.controller,
        "start": format_time(options.start_s),
        "days": options.days,
        "seed": options.seed,
        "training": training,
        "reference": reference,
        "faults": [
            {
                "name": row.name,
                "fault": row.fault.to_dict(),
                "gated": row.gated,
                "window": list(row.effect.window),
                "violation_kh": row.effect.kpis.violation_kh,
                "below_delta_kh": row.effect.below_delta_kh,
                "above_delta_kh": row.effect.above_delta_kh,
                "violation_delta_kh": row.effect.violation_delta_kh,
                "energy_kwh": row.effect.kpis.energy_kwh,
                "energy_delta_kwh": row.effect.energy_delta_kwh,
                "recovery_h": row.effect.recovery_h,
                "fallback_steps": row.effect.fallback_steps,
                "reasons": [list(r) for r in row.effect.reasons],
                "fallback_onsets": row.effect.episodes,
                "recoveries": row.effect.recoveries,
                "qualities": row.effect.qualities,
                "lost_commands": row.effect.lost_commands,
                "dropped_readings": row.effect.dropped_readings,
                "mode_off_steps": row.mode_off_steps,
                "operator_sees": row.operator_signal,
                "log": row.effect.log,
                "checks": [
                    {"name": c.name, "passed": c.passed, "detail": c.detail} for c in row.checks
                ],
                "wall_s": row.wall_s,
            }
            for row in rows
        ],
        "wall_s": wall_s,
    }


# ---------------------------------------------------------------------------- command
def handle(args: argparse.Namespace) -> int:
    return run(options_from_args(args))


def run(options: FaultOptions, log: Callable[[str], None] = print) -> int:
    """Run the study of ``options``; 0 if every check passed, 1 otherwise."""
    began = time.perf_counter()
    config, mpc = read_config(options.config)
    if options.scenario is not None:
        scenario = FaultScenario.from_yaml(options.scenario)
        if not scenario.faults:
            raise ValueError(f"{options.scenario}: the scenario has no faults")
    else:
        scenario = standard_scenario(options.days, options.quick)
    for index, fault in enumerate(scenario.faults):
        try:  # each fault runs on its own: overlaps between them do not matter
            FaultScenario((fault,)).check(config.room_names, options.start_s)
        except ValueError as error:
            raise ValueError(str(error).replace("faults[0]", f"faults[{index}]")) from None
        begin, _ = fault.window_s(options.start_s)
        if not options.start_s <= begin < options.end_s:
            raise ValueError(
                f"faults[{index}] ({fault.label}) starts at {format_time(begin)}, outside the "
                f"run {format_time(options.start_s)} → {format_time(options.end_s)}"
            )
    options.output.mkdir(parents=True, exist_ok=True)
    training = None
    with tempfile.TemporaryDirectory(prefix="buildmpc-faults-") as folder:
        model_path = None
        if options.controller == "armax":
            from buildmpc_ros.core.models.files import save_model

            model, training = train_armax(config, options, log)
            model_path = str(Path(folder) / "armax.npz")
            save_model(model, model_path)
        base = {
            "controller": options.controller,
            "model_path": model_path,
            "config": config.to_dict(),
            "mpc": mpc,
            "start_s": options.start_s,
            "days": options.days,
            "seed": options.seed,
        }
        gate = scenario.unusable_quality
        tasks = [RunTask("reference", scenario=FaultScenario((), gate).to_dict(), **base)]
        plan: list[tuple[str, Fault, bool]] = []
        for index, fault in enumerate(scenario.faults):
            variants = []
            if options.gate in ("off", "both"):
                variants.append(False)
            if options.gate in ("on", "both") and (
                fault.kind in GATED_KINDS or options.gate == "on"
            ):
                variants.append(True)
            for gated in variants:
                name = f"{index}:{fault.kind}" + ("+gate" if gated else "")
                single = FaultScenario((fault,), gate)
                if gated:
                    single = single.with_gate()
                tasks.append(RunTask(name, scenario=single.to_dict(), **base))
                plan.append((name, fault, gated))
        if options.gate in ("on", "both"):
            tasks.append(
                RunTask("reference+gate", scenario=FaultScenario().with_gate().to_dict(), **base)
            )
        log(f"runs         {len(tasks)} of {options.days:g} days ({options.jobs} process(es))")
        results = run_all(tasks, options.jobs, options.progress)
    reference, ref_wall = results["reference"]
    ref_checks = run_checks(reference, config, options.end_s)
    ref_kpis = truth_kpis(reference.faults, config)
    ref_fallback = [d for d in reference.decisions if d.get("fallback")]
    ref_info = {
        "violation_kh": ref_kpis.violation_kh,
        "below_kh": ref_kpis.below_kh,
        "above_kh": ref_kpis.above_kh,
        "energy_kwh": ref_kpis.energy_kwh,
        "fallback_steps": len(ref_fallback),
        "fallback_reasons": sorted({str(d.get("fallback_reason", "")) for d in ref_fallback}),
        "passed": all(c.passed for c in ref_checks),
        "checks": [{"name": c.name, "passed": c.passed, "detail": c.detail} for c in ref_checks],
        "flagged_room_steps": int(np.sum(reference.faults.quality != QUALITY_OK)),
        "wall_s": ref_wall,
    }
    rows = []
    for name, fault, gated in plan:
        result, wall = results[name]
        against = results["reference+gate"][0] if gated else reference
        rows.append(analyse(name, fault, gated, result, against, config, options, wall))
    wall_s = time.perf_counter() - began
    figure = plot_deltas(
        rows,
        options.output / "faults.png",
        f"Faults against the fault-free run ({options.controller}, {options.days:g} days "
        f"from {options.start[:10]})",
    )
    report = options.output / "report.md"
    report.write_text(report_markdown(options, config, rows, ref_info, training, figure, wall_s))
    numbers = options.output / "faults.json"
    numbers.write_text(json.dumps(payload(options, rows, ref_info, training, wall_s), indent=2))
    log(table_text(rows))
    log(f"wrote        {report}")
    log(f"wrote        {figure}")
    log(f"wrote        {numbers}")
    passed = ref_info["passed"] and all(row.passed for row in rows)
    if not passed:
        failed = [row.effect.label for row in rows if not row.passed]
        print(f"buildmpc: checks failed: {', '.join(failed) or 'reference'}", file=sys.stderr)
    return 0 if passed else 1


def table_text(rows: Sequence[FaultRow]) -> str:
    head = f"{'fault':44s} {'ΔK·h':>8s} {'ΔkWh':>8s} {'rec h':>6s} {'fb':>4s}  checks"
    lines = [head]
    for row in rows:
        label = row.effect.label + (" [gate]" if row.gated else "")
        lines.append(
            f"{label[:44]:44s} {row.effect.violation_delta_kh:+8.2f} "
            f"{row.effect.energy_delta_kwh:+8.2f} {_recovery(row.effect.recovery_h):>6s} "
            f"{row.effect.fallback_steps:4d}  {'pass' if row.passed else 'FAIL'}"
        )
    return "\n".join(lines)
