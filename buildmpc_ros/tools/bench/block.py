"""Block section: the whole loop on a block of apartments, and its real MPC step times.

The apartment repeated over floors and units (:mod:`buildmpc_ros.core.block`, 4 x 8 units of
3 rooms = 96 rooms in the full preset): the params file ``buildmpc config --block`` writes,
a baseline data set from the core loop with the hysteresis law, ARMAX fitted on it, then
``buildmpc run --controller mpc`` through the ROS graph. The step times are the mpc_node's own,
from the plans it published (``/mpc/plan``: ``solve_time_s``, building and solving the QP of
each control step), read back from the run's bag. The data set and the model are kept in the
work folder and reused unless ``--fresh``.
"""

from __future__ import annotations

import math
import shutil
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.settings import BenchSettings
from buildmpc_ros.tools.bench.timing import median, percentile


@dataclass
class BlockSection:
    """Figures of the block run (``figures.json``'s ``block``).

    ``step_median_s``, ``step_p95_s``, ``step_max_s``: build-and-solve time of the mpc_node's
    control steps that solved (the plans' ``solve_time_s``), s; ``plans``: plans published;
    ``fallbacks`` and their reasons; ``solvers``: plans per solver name; ``run_wall_s``: the
    graph run's wall time from its start, s.
    """

    floors: int
    units: int
    rooms: int
    horizon: int
    train_days: float
    mpc_days: float
    plans: int
    solved: int
    fallbacks: int
    fallback_reasons: dict[str, int]
    solvers: dict[str, int]
    step_median_s: float | None
    step_p95_s: float | None
    step_max_s: float | None
    lost_commands: int
    run_wall_s: float
    baseline_wall_s: float | None
    fit_wall_s: float | None
    wall_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    def figures(self) -> dict[str, Any]:
        """The headline entry of ``figures.json``."""
        keys = ("rooms", "horizon", "step_median_s", "step_p95_s", "step_max_s", "plans")
        out = {key: getattr(self, key) for key in keys}
        out |= {"floors": self.floors, "units": self.units, "fallbacks": self.fallbacks}
        return out


def plan_times(bag: Path) -> dict[str, Any]:
    """Solve times, fallbacks and solvers of the ``/mpc/plan`` messages of a bag."""
    from buildmpc_ros.bags import topics
    from buildmpc_ros.bags.reader import BagReader

    times: list[float] = []
    reasons: Counter[str] = Counter()
    solvers: Counter[str] = Counter()
    plans = 0
    with BagReader(bag) as reader:
        for _, _, message in reader.decoded(topics.MPC_PLAN):
            plans += 1
            if message.fallback:
                reasons[str(message.fallback_reason).split(":")[0]] += 1
            if message.solver:
                solvers[str(message.solver)] += 1
                if math.isfinite(message.solve_time_s) and message.solve_time_s > 0.0:
                    times.append(float(message.solve_time_s))
    return {"plans": plans, "times": times, "reasons": reasons, "solvers": solvers}


def _baseline(config, settings: BenchSettings, path: Path, log: Log) -> float:
    from buildmpc_ros.bags.dataset import save_dataset_csv
    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.config import parse_time
    from buildmpc_ros.core.simulation import simulate

    log.info(
        f"block: baseline data, {settings.block_train_days:g} days of the core loop on "
        f"{len(config.room_names)} rooms ..."
    )
    began = time.monotonic()
    result = simulate(
        config,
        BaselineController(config),
        parse_time(settings.block_train_start),
        settings.block_train_days,
    )
    save_dataset_csv(result.dataset, path)
    return time.monotonic() - began


def _fit(data_path: Path, model_path: Path, log: Log) -> float:
    from buildmpc_ros.bags.dataset import load_dataset_csv
    from buildmpc_ros.core.models.files import save_model
    from buildmpc_ros.tools.train import train

    log.info("block: fitting ARMAX ...")
    began = time.monotonic()
    result = train(load_dataset_csv(data_path), "armax", {}, holdout=0.2)
    save_model(result.model, model_path)
    return time.monotonic() - began


def run_block(settings: BenchSettings, work: Path, fresh: bool, log: Log) -> BlockSection:
    """Write the block, fit ARMAX on its baseline, run the MPC through ROS, read the plans."""
    from buildmpc_ros.tools.config_cmd import write_block
    from buildmpc_ros.tools.loop import LoopOptions, read_loop_config, run_loop

    floors, units = settings.block_floors, settings.block_units
    folder = work / f"block_{floors}x{units}"
    _, params = write_block(f"{floors}x{units}", folder)
    options = LoopOptions(
        start=settings.block_mpc_start,
        days=settings.block_mpc_days,
        controller="mpc",
        config=params,
        output=folder / "mpc_bag",
        model=folder / "armax.npz",
    )
    config = read_loop_config(options)
    data = folder / f"baseline_{settings.block_train_days:g}d.csv"
    baseline_s = fit_s = None
    if fresh or not data.exists():
        baseline_s = _baseline(config, settings, data, log)
    if fresh or baseline_s is not None or not options.model.exists():
        fit_s = _fit(data, options.model, log)
    if options.output.exists():
        shutil.rmtree(options.output)
    rooms = len(config.room_names)
    log.info(f"block: MPC-ARMAX through ROS, {options.days:g} days on {rooms} rooms ...")
    result = run_loop(options)
    found = plan_times(options.output)
    times = found["times"]
    return BlockSection(
        floors=floors,
        units=units,
        rooms=len(config.room_names),
        horizon=config.horizon_steps,
        train_days=settings.block_train_days,
        mpc_days=settings.block_mpc_days,
        plans=found["plans"],
        solved=len(times),
        fallbacks=sum(found["reasons"].values()),
        fallback_reasons=dict(found["reasons"].most_common()),
        solvers=dict(found["solvers"].most_common()),
        step_median_s=median(times),
        step_p95_s=percentile(times, 95.0),
        step_max_s=max(times) if times else None,
        lost_commands=result.lost_commands,
        run_wall_s=result.wall_s,
        baseline_wall_s=baseline_s,
        fit_wall_s=fit_s,
    )


def print_block(section: BlockSection, settings: BenchSettings, log: Log) -> None:
    def ms(value: float | None) -> str:
        return "-" if value is None else f"{value * 1e3:.1f}"

    log.out(
        f"## block: MPC-ARMAX on {section.floors} x {section.units} units, "
        f"{section.rooms} rooms, N = {section.horizon}, through the ROS graph"
    )
    log.out()
    log.out("| plans | solved | fallbacks | step median ms | step p95 ms | step max ms | solvers |")
    log.out("|---|---|---|---|---|---|---|")
    solvers = ", ".join(f"{k} {v}" for k, v in section.solvers.items()) or "-"
    log.out(
        f"| {section.plans} | {section.solved} | {section.fallbacks} | "
        f"{ms(section.step_median_s)} | {ms(section.step_p95_s)} | {ms(section.step_max_s)} | "
        f"{solvers} |"
    )
    log.out()
    log.out(
        f"Step: the mpc_node's build-and-solve time per control step (`/mpc/plan` solve_time_s) "
        f"over {section.mpc_days:g} sim days from {settings.block_mpc_start}; ARMAX fitted on "
        f"{section.train_days:g} days of the hysteresis baseline (core loop). Run wall time "
        f"{section.run_wall_s:.0f} s, lost valve commands {section.lost_commands}"
        + (
            f"; fallbacks: {section.fallback_reasons}."
            if section.fallback_reasons
            else "; no fallbacks."
        )
    )


__all__ = ["BlockSection", "plan_times", "print_block", "run_block"]
