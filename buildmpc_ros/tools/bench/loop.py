"""Loop section: sim-time speed-up of the closed loop through ROS beside the core simulation."""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import parse_time
from buildmpc_ros.core.models.files import load_model
from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.core.units import DAY_S, YEAR_S
from buildmpc_ros.tools.bench.datasets import Prepared
from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.records import LoopRun, LoopSection
from buildmpc_ros.tools.bench.settings import YEAR_TARGET_S, BenchSettings
from buildmpc_ros.tools.bench.timing import Timing, time_calls
from buildmpc_ros.tools.loop import LoopOptions, read_loop_config, run_loop
from buildmpc_ros.tools.progress import SimProgress


def loop_run(name: str, via: str, days: float, walls: list[float], **extra: Any) -> LoopRun:
    """A run's figures from the wall times of its passes, s."""
    wall = statistics.median(walls)
    sim_s = days * DAY_S
    year = wall * YEAR_S / sim_s
    return LoopRun(
        name=name,
        via=via,
        days=days,
        wall_s=wall,
        walls_s=walls,
        speedup=sim_s / wall,
        year_wall_s=year,
        meets_year_target=year < YEAR_TARGET_S,
        **extra,
    )


def _ros_passes(
    options: LoopOptions, repeat: int, what: str, desc: str, log: Log, progress: bool
) -> tuple[list[float], int]:
    """``repeat`` runs of ``run_loop``: their wall times from the first step on, s (the
    plant's start-up wait for subscribers is not the loop's speed), and the lost commands."""
    walls, lost = [], 0
    for _ in range(repeat):
        log.info(f"loop: {what} through ROS, {options.days:g} days ...")
        with SimProgress(enabled=progress, desc=desc) as bar:
            result = run_loop(options, progress=bar.update)
        walls.append(result.wall_s - result.startup_s)
        lost += result.lost_commands
        log.info(f"  {result.wall_s:.1f} s, of which {result.startup_s:.1f} s start-up")
    return walls, lost


def _core_passes(
    run: Callable[[Any], Any],
    repeat: int,
    what: str,
    days: float,
    log: Log,
    prepare: Callable[[int], Any] | None = None,
) -> Timing:
    """``repeat`` timed runs of the core simulation (``prepare`` untimed before each)."""

    def timed(argument: Any) -> Any:
        log.info(f"loop: {what} in the core, {days:g} days ...")
        return run(argument)

    timing = time_calls(timed, repeat, prepare=prepare)
    for wall in timing.samples_s:
        log.info(f"  {wall:.1f} s")
    return timing


def run_loop_section(
    settings: BenchSettings, prepared: Prepared | None, log: Log, progress: bool
) -> LoopSection:
    options = LoopOptions(days=settings.loop_days)
    config = read_loop_config(options)
    start_s = parse_time(options.start)
    section = LoopSection(options.start, YEAR_TARGET_S, [])
    # Both rclpy executors in the same run: the classic one is the reference.
    for executor, via in (("events", "ROS graph"), ("single", "ROS graph, SingleThreadedExecutor")):
        walls, lost = _ros_passes(
            replace(options, executor=executor),
            settings.repeat,
            f"hysteresis ({executor} executor)",
            f"ros hysteresis {executor}",
            log,
            progress,
        )
        section.runs.append(
            loop_run("hysteresis", via, settings.loop_days, walls, lost_commands=lost)
        )

    def core_hysteresis(_: Any) -> Any:
        with SimProgress(enabled=progress, desc="core hysteresis") as bar:
            simulate(
                config, BaselineController(config), start_s, settings.loop_days, progress=bar.update
            )

    timing = _core_passes(core_hysteresis, settings.repeat, "hysteresis", settings.loop_days, log)
    section.runs.append(
        loop_run("hysteresis", "core simulate", settings.loop_days, list(timing.samples_s))
    )
    if prepared is None or "armax" not in prepared.model_files:
        return section

    model_file = prepared.model_files["armax"]
    mpc_options = LoopOptions(days=settings.mpc_days, controller="mpc", model=model_file)
    walls, lost = _ros_passes(mpc_options, settings.repeat, "MPC-ARMAX", "ros mpc", log, progress)
    section.runs.append(
        loop_run("MPC-ARMAX", "ROS graph", settings.mpc_days, walls, lost_commands=lost)
    )

    def policy(_: int) -> MpcPolicy:
        model = load_model(model_file, room_names=config.room_names, step_s=config.step_s)
        return MpcPolicy(config, model, MpcSettings())

    def core_mpc(mpc: MpcPolicy) -> Any:
        with SimProgress(enabled=progress, desc="core mpc") as bar:
            return simulate(config, mpc, start_s, settings.mpc_days, progress=bar.update)

    timing = _core_passes(core_mpc, settings.repeat, "MPC-ARMAX", settings.mpc_days, log, policy)
    decisions = [d for result in timing.results for d in result.decisions]
    solve_times = [d.get("solve_time_s", math.nan) for d in decisions]
    section.runs.append(
        loop_run(
            "MPC-ARMAX",
            "core simulate",
            settings.mpc_days,
            list(timing.samples_s),
            fallbacks=sum(bool(d.get("fallback")) for d in decisions),
            solve_median_s=float(np.nanmedian(solve_times)) if solve_times else None,
        )
    )
    return section


__all__ = ["loop_run", "run_loop_section"]
