"""Loop section: sim-time speed-up of the closed loop through ROS beside the core simulation."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import parse_time
from buildmpc_ros.core.models.files import load_model_for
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


def _peak_rss_mb(pid: int) -> float | None:
    """Peak resident set size (``VmHWM``) of a running process, MB; None once it exited."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


@contextlib.contextmanager
def _own_domain() -> Iterator[None]:
    """Node processes and the clock watch in a ROS domain of their own (unless the caller
    chose one in ``ROS_DOMAIN_ID``), on this machine only."""
    from buildmpc_ros.nodes.graph import free_domain_id

    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ.setdefault("ROS_DOMAIN_ID", str(free_domain_id()))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def processes_pass(days: float, start: str, model_file: Path, work: Path, log: Log) -> tuple:
    """MPC-ARMAX with every node as its own process, as ``buildmpc soak`` starts them.

    Timed from the plant's first step (the first ``/clock`` message: the processes' imports
    and the plant's wait for subscribers are start-up, not the loop's speed) to its exit.

    Returns
    -------
    wall_s : float
    sim_days : float
        Sim days from that first step to the end.
    lost : int or None
        Valve commands the plant counted as lost.
    peak_rss_mb : dict node -> MB
        Each node process's peak resident set size before it was stopped (the plant has
        exited by then: not measured).
    """
    from buildmpc_ros.tools.soak import (
        NODES,
        ClockWatch,
        NodeProcesses,
        SoakOptions,
        lost_commands,
        write_params,
    )

    folder = (work / "processes").resolve()
    shutil.rmtree(folder, ignore_errors=True)
    (folder / "logs").mkdir(parents=True)
    options = SoakOptions(
        start=start,
        days=days,
        model=Path(model_file).resolve(),
        output=folder,
        bag=folder / "bag",
        progress=False,
    )
    params = folder / "params.yaml"
    write_params(options, params)
    log.info(f"loop: MPC-ARMAX, one process per node, {days:g} days ...")
    with _own_domain():
        graph = NodeProcesses(params, folder / "logs")
        watch = ClockWatch()
        try:
            for name in NODES:
                graph.start(name)
            first_s = began = math.nan
            while graph.processes["plant_simulator"].poll() is None:
                dead = graph.dead()
                if dead:
                    raise RuntimeError(f"{dead[0]} exited early; see {folder / 'logs'}")
                watch.spin(0.05)
                if math.isnan(first_s) and math.isfinite(watch.time_s):
                    first_s, began = watch.time_s, time.monotonic()
            wall = time.monotonic() - began
            peaks = {n: _peak_rss_mb(p.pid) for n, p in graph.processes.items()}
        finally:
            codes = graph.stop()
            watch.close()
    if math.isnan(first_s):
        raise RuntimeError(f"the plant exited before its first step; see {folder / 'logs'}")
    bad = {name: code for name, code in codes.items() if code != 0}
    if bad:
        raise RuntimeError(f"node processes did not exit 0: {bad}; see {folder / 'logs'}")
    lost = lost_commands(folder / "logs" / "plant_simulator.log")
    log.info(f"  {wall:.1f} s from the first step")
    peaks = {name: value for name, value in peaks.items() if value is not None}
    return wall, (options.end_s - first_s) / DAY_S, lost, peaks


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
    settings: BenchSettings, prepared: Prepared | None, log: Log, progress: bool, work: Path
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
    wall, sim_days, lost, peaks = processes_pass(
        settings.process_days, options.start, model_file, work, log
    )
    section.runs.append(
        loop_run(
            "MPC-ARMAX",
            "ROS graph, one process per node",
            sim_days,
            [wall],
            lost_commands=lost,
            peak_rss_mb=peaks,
        )
    )

    def policy(_: int) -> MpcPolicy:
        model = load_model_for(model_file, config)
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


__all__ = ["loop_run", "processes_pass", "run_loop_section"]
