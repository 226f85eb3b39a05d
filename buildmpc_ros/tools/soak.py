"""``buildmpc soak``: a long run of the full loop with MPC, one process per node, as deployed.

Protocol:

1. A params file is written next to the report: the building file (``--config``) plus the
   run's overrides (start, duration, seed, model, bag folder, ``use_sim_time``); paths stay
   as given, relative to the folder the soak runs in, where the node processes run too.
2. Every node is started as its own process from the install space, the way ``ros2 run``
   starts it (``<prefix>/lib/buildmpc_ros/<exe>``): plant_simulator, sensor_node,
   forecast_node, energy_estimator, valve_driver, mpc_node, bag_recorder. The plant waits
   until every topic it publishes has a subscriber (``plant.startup_wait_s``), runs in lock
   step on sim time and exits when the run is over.
3. While it runs, the resident memory (``VmRSS``) of every process is sampled every
   ``--sample-every-days`` of sim time (read from ``/clock``).
4. After the plant has exited, the other nodes get SIGINT; each must exit 0.
5. Checks: memory of each process flat (RSS at the end within ``--rss-tolerance-mb`` of the
   RSS after the first sim day, when imports and warm-up are over; a quarter of a
   shorter run); no message lost in the
   bag (every raw-step topic holds one message per raw step, every control topic one per
   control step); no lost valve command; the year's KPIs (from the bag) equal the sum of the
   monthly KPIs (each month's rows of the bag, KPIs computed on their own).

Outputs in ``--output``: ``report.md`` (with the command), ``rss.png``, ``soak.json`` and the
nodes' logs (``logs/``). The bag goes to ``--bag``. Exit 1 if a check fails.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig, format_time, parse_time
from buildmpc_ros.core.faults import Check
from buildmpc_ros.core.metrics import RunKpis
from buildmpc_ros.core.types import Dataset
from buildmpc_ros.core.units import DAY_S, MINUTE_S
from buildmpc_ros.tools.weather_option import add_weather_argument, read_weather

#: The nodes of the soak, in start order (the plant last: it starts the clock).
NODES = (
    "sensor_node",
    "forecast_node",
    "energy_estimator",
    "valve_driver",
    "mpc_node",
    "bag_recorder",
    "plant_simulator",
)
DEFAULT_MODEL = Path("bags/models/armax_apartment_year.npz")
#: Sim days after which imports, first solves and buffers have settled: the RSS reference.
WARMUP_DAYS = 1.0


@dataclass
class SoakOptions:
    """What to run: the options of ``buildmpc soak``."""

    start: str = "2025-01-01"
    days: float = 365.0
    model: Path = DEFAULT_MODEL
    config: Path | None = None
    output: Path = Path("results/soak")
    bag: Path | None = None
    seed: int = 0
    sample_every_days: float = 7.0
    rss_tolerance_mb: float = 25.0
    overwrite: bool = False
    progress: bool = True
    command: str = ""
    weather: Path | None = None

    def __post_init__(self) -> None:
        from buildmpc_ros.tools.loop import default_config_file

        self.start_s = parse_time(self.start)
        if not self.days > 0:
            raise ValueError(f"--days must be > 0, got {self.days}")
        if not self.sample_every_days > 0:
            raise ValueError(f"--sample-every-days must be > 0, got {self.sample_every_days}")
        if not self.rss_tolerance_mb > 0:
            raise ValueError(f"--rss-tolerance-mb must be > 0, got {self.rss_tolerance_mb}")
        self.config = Path(self.config) if self.config else default_config_file()
        if not self.config.is_file():
            raise ValueError(f"config file not found: {self.config}")
        self.weather_choice = read_weather(self.weather)
        self.model = Path(self.model)
        if not self.model.is_file():
            raise ValueError(f"model file not found: {self.model}")
        days = f"{self.days:g}".replace(".", "p")
        self.bag = Path(self.bag) if self.bag else Path("bags") / f"soak_{self.start[:10]}_{days}d"
        if self.bag.exists() and any(self.bag.iterdir()) and not self.overwrite:
            raise ValueError(f"{self.bag} exists; choose another --bag or pass --overwrite")

    @property
    def end_s(self) -> float:
        return self.start_s + self.days * DAY_S


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "soak",
        help="long run of the full loop with MPC, one process per node: memory, loss, KPIs",
        description="Run the closed loop with the MPC for a long time (default a year of sim "
        "time), every node in its own process as ros2 run starts it; report each process's "
        "memory at start and end, check the bag lost nothing and the KPIs equal the sum of "
        "the monthly ones. Exit 1 if a check fails.",
    )
    parser.add_argument("--start", default="2025-01-01", help="start date/time, ISO 8601 UTC")
    parser.add_argument("--days", type=float, default=365.0, help="sim-time duration in days")
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="MPC model file")
    parser.add_argument("--config", type=Path, help="ROS 2 params file of the building")
    parser.add_argument("--output", type=Path, default=Path("results/soak"), help="report folder")
    parser.add_argument("--bag", type=Path, help="bag folder (default bags/soak_<start>_<d>d)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    parser.add_argument("--seed", type=int, default=0, help="seed of sensor and meter noise")
    add_weather_argument(parser)
    parser.add_argument(
        "--sample-every-days",
        type=float,
        default=7.0,
        help="RSS sampling interval, sim days (at most an eighth of the run)",
    )
    parser.add_argument(
        "--rss-tolerance-mb",
        type=float,
        default=25.0,
        help="largest RSS growth of a process from day 1 to the end, MB",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    options = SoakOptions(
        start=args.start,
        days=args.days,
        model=args.model,
        config=args.config,
        output=args.output,
        bag=args.bag,
        seed=args.seed,
        sample_every_days=args.sample_every_days,
        rss_tolerance_mb=args.rss_tolerance_mb,
        overwrite=args.overwrite,
        progress=not args.no_progress,
        weather=args.weather,
        command="buildmpc soak " + shlex.join(sys.argv[2:]),
    )
    return run(options)


# ------------------------------------------------------------------------------ processes
def rss_mb(pid: int) -> float:
    """Resident set size of process ``pid``, MB (NaN once it has exited)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def executable(name: str) -> Path:
    """Where ``ros2 run buildmpc_ros <name>`` finds the node."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix("buildmpc_ros"))
    except (PackageNotFoundError, ValueError) as error:
        raise ValueError(
            f"buildmpc_ros is not in the ament index ({error}); run make setup"
        ) from None
    path = prefix / "lib" / "buildmpc_ros" / name
    if not path.is_file():
        raise ValueError(f"{path} not found; run make setup")
    return path


def write_params(options: SoakOptions, path: Path) -> None:
    """The building file's sections with the soak's overrides, as one ROS 2 params file."""
    import yaml

    document = yaml.safe_load(Path(options.config).read_text()) or {}
    overrides: dict[str, dict[str, Any]] = {
        "plant_simulator": {
            "use_sim_time": False,
            "plant": {
                "start_time": options.start,
                "duration_days": float(options.days),
                "seed": int(options.seed),
                "time_mode": "sim",
                "exit_when_finished": True,
                "startup_wait_s": 60.0,
            },
        },
        "mpc_node": {"mpc": {"model_file": str(options.model)}},
        "bag_recorder": {"recorder": {"output": str(options.bag)}},
    }
    shared = document.setdefault("/**", {}).setdefault("ros__parameters", {})
    shared.setdefault("building", {}).update(options.weather_choice.building_overrides())
    for name in NODES:
        section = document.setdefault(name, {}).setdefault("ros__parameters", {})
        section.setdefault("use_sim_time", True)
        for key, value in overrides.get(name, {}).items():
            if isinstance(value, dict):
                section.setdefault(key, {}).update(value)
            else:
                section[key] = value
    path.write_text(yaml.safe_dump(document, sort_keys=False))


class NodeProcesses:
    """The node processes, started and stopped together."""

    def __init__(self, params: Path, logs: Path) -> None:
        self.params = params
        self.logs = logs
        self.processes: dict[str, subprocess.Popen] = {}
        self._files: list[Any] = []

    def start(self, name: str, log_name: str | None = None) -> None:
        """Start node ``name`` (again, after a kill: its new process replaces the old)."""
        log = open(self.logs / f"{log_name or name}.log", "w")  # noqa: SIM115 - see stop()
        self._files.append(log)
        self.processes[name] = subprocess.Popen(
            [str(executable(name)), "--ros-args", "--params-file", str(self.params)],
            stdout=log,
            stderr=subprocess.STDOUT,
        )

    def kill(self, name: str) -> int:
        """SIGKILL node ``name`` (no clean-up, as a crash); its exit code."""
        process = self.processes.pop(name)
        process.kill()
        return process.wait()

    def dead(self) -> list[str]:
        return [name for name, p in self.processes.items() if p.poll() is not None]

    def stop(self, timeout_s: float = 30.0) -> dict[str, int | None]:
        """SIGINT every process still running; SIGKILL what has not exited in ``timeout_s``."""
        for process in self.processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        codes: dict[str, int | None] = {}
        for name, process in self.processes.items():
            try:
                codes[name] = process.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
                codes[name] = None
        for file in self._files:
            file.close()
        return codes


class ClockWatch:
    """A small rclpy node of the soak itself: the sim time, from ``/clock``."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.qos import qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock

        from buildmpc_ros.nodes.base import stamp_to_s

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("soak_monitor", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.time_s = float("nan")

        def on_clock(message: Clock) -> None:
            self.time_s = stamp_to_s(message.clock)

        self.node.create_subscription(Clock, topics.CLOCK, on_clock, qos_profile_sensor_data)

    def spin(self, seconds: float) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@dataclass
class RssTrace:
    sim_day: list[float] = field(default_factory=list)
    rss_mb: dict[str, list[float]] = field(default_factory=dict)

    def sample(self, day: float, pids: dict[str, int]) -> None:
        self.sim_day.append(day)
        for name, pid in pids.items():
            self.rss_mb.setdefault(name, []).append(rss_mb(pid))


def run_graph(options: SoakOptions, params: Path, logs: Path) -> tuple[RssTrace, dict, float]:
    """Run the node processes until the plant exits; RSS trace, exit codes, wall time."""
    from buildmpc_ros.tools.progress import SimProgress

    graph = NodeProcesses(params, logs)
    watch = ClockWatch()
    trace = RssTrace()
    began = time.monotonic()
    total_s = options.end_s - options.start_s
    try:
        for name in NODES:
            graph.start(name)
        pids = {name: process.pid for name, process in graph.processes.items()}
        next_day = 0.0
        warmup = min(WARMUP_DAYS, options.days / 4.0)
        every_days = min(options.sample_every_days, options.days / 8.0)
        with SimProgress(enabled=options.progress, desc="soak") as progress:
            while graph.processes["plant_simulator"].poll() is None:
                dead = graph.dead()
                if dead:
                    raise RuntimeError(f"{dead[0]} exited during the soak; see {logs}")
                watch.spin(0.5)
                if not np.isfinite(watch.time_s):
                    continue
                day = (watch.time_s - options.start_s) / DAY_S
                progress.update(day * DAY_S, total_s)
                if day >= next_day:
                    trace.sample(day, pids)
                    next_day = warmup if next_day == 0.0 else next_day + every_days
            time.sleep(3.0)  # the last answers reach the recorder
            trace.sample(options.days, {n: p for n, p in pids.items() if n != "plant_simulator"})
    finally:
        codes = graph.stop()
        watch.close()
    return trace, codes, time.monotonic() - began


# --------------------------------------------------------------------------------- checks
RAW_TOPICS = (
    topics.CLOCK,
    topics.HEAT_METER,
    topics.VALVE_STATES,
    topics.WEATHER_OBSERVATION,
    topics.VALVE_COMMAND,
)
CONTROL_TOPICS = (topics.ROOM_STATES, topics.DUTY_CYCLES, topics.MPC_PLAN, topics.WEATHER_FORECAST)


def expected_counts(config: LoopConfig, start_s: float, end_s: float) -> dict[str, int]:
    """Messages per topic a loss-free run of ``[start_s, end_s)`` records."""
    raw = int(round((end_s - start_s) / config.raw_step_s))
    control = sum(
        1 for k in range(raw) if config.is_control_instant(start_s + k * config.raw_step_s)
    )
    counts = dict.fromkeys(RAW_TOPICS, raw)
    counts.update({topics.room_temperature_topic(room): raw for room in config.room_names})
    counts.update(dict.fromkeys(CONTROL_TOPICS, control))
    counts[topics.ROOM_ENERGY] = control - 1  # the first instant has no past step
    return counts


def month_starts(start_s: float, end_s: float) -> list[float]:
    """UNIX s of the calendar-month boundaries (UTC) in ``(start_s, end_s)``, with both ends."""
    import datetime as dt

    day = dt.datetime.fromtimestamp(start_s, dt.UTC)
    edges = [start_s]
    month = dt.datetime(day.year, day.month, 1, tzinfo=dt.UTC)
    while True:
        month = (month + dt.timedelta(days=32)).replace(day=1)
        if month.timestamp() >= end_s - 1e-6:
            break
        edges.append(month.timestamp())
    return [*edges, end_s]


def monthly_kpis(data: Dataset, comfort: Any, edges: list[float]) -> list[tuple[str, RunKpis]]:
    """KPIs of each month's rows, computed on their own."""
    from buildmpc_ros.tools.report import run_kpis

    months = []
    for begin, end in zip(edges[:-1], edges[1:], strict=True):
        rows = (data.time_s >= begin - 1e-6) & (data.time_s < end - 1e-6)
        if rows.any():
            months.append((format_time(begin)[:7], run_kpis(data.select(rows), comfort)))
    return months


def kpi_sum_checks(year: RunKpis, months: list[tuple[str, RunKpis]]) -> list[Check]:
    """The year's KPIs against the sums (energy, violation), maxima and weighted means."""
    kpis = [k for _, k in months]
    duration = sum(k.duration_s for k in kpis)
    summed = {
        "heating_energy_kwh": sum(k.heating_energy_kwh for k in kpis),
        "cooling_energy_kwh": sum(k.cooling_energy_kwh for k in kpis),
        "comfort_violation_kh": sum(k.comfort_violation_kh for k in kpis),
        "max_violation_k": np.max([k.max_violation_k for k in kpis], axis=0),
        "share_in_bounds": sum(k.share_in_bounds * k.duration_s for k in kpis) / duration,
    }
    checks = [
        Check(
            "duration = sum of months",
            abs(duration - year.duration_s) < 1e-6,
            f"{year.duration_s:.0f} s vs {duration:.0f} s",
        )
    ]
    for name, value in summed.items():
        mine = getattr(year, name)
        error = float(np.max(np.abs(mine - value)))
        scale = float(np.max(np.abs(mine))) or 1.0
        checks.append(
            Check(
                f"{name}: year = months",
                error <= 1e-9 * scale + 1e-12,
                f"year {np.round(mine, 4).tolist()} vs months {np.round(value, 4).tolist()}",
            )
        )
    return checks


def loss_checks(bag: Path, expected: dict[str, int]) -> tuple[list[Check], dict[str, int]]:
    from buildmpc_ros.bags.reader import BagReader

    with BagReader(bag) as reader:
        counts = {info.name: info.count for info in reader.topics()}
    checks = []
    for topic, count in expected.items():
        got = counts.get(topic, 0)
        checks.append(Check(f"no loss on {topic}", got == count, f"{got} of {count}"))
    return checks, counts


def plan_summary(bag: Path) -> dict[str, Any]:
    """What the MPC did: fallbacks and their reasons, statuses, solve times."""
    from buildmpc_ros.bags.reader import BagReader

    reasons: Counter[str] = Counter()
    statuses: Counter[int] = Counter()
    solve_s = []
    with BagReader(bag) as reader:
        for _, _, msg in reader.decoded(topics.MPC_PLAN):
            statuses[int(msg.status)] += 1
            if msg.fallback:
                reasons[str(msg.fallback_reason).split(":")[0]] += 1
            solve_s.append(float(msg.solve_time_s))
    solve = np.array(solve_s) if solve_s else np.array([np.nan])
    return {
        "plans": len(solve_s),
        "fallbacks": sum(reasons.values()),
        "fallback_reasons": dict(reasons.most_common()),
        "statuses": {str(k): v for k, v in sorted(statuses.items())},
        "solve_time_median_ms": float(np.median(solve) * 1e3),
        "solve_time_max_ms": float(np.max(solve) * 1e3),
    }


def lost_commands(plant_log: Path) -> int | None:
    """The plant's own count of lost valve commands, from its final log line."""
    import re

    found = re.findall(r"(\d+) valve commands lost", plant_log.read_text(errors="replace"))
    return int(found[-1]) if found else None


# --------------------------------------------------------------------------------- report
def rss_checks(trace: RssTrace, tolerance_mb: float) -> tuple[list[Check], dict[str, tuple]]:
    """RSS after the warm-up (the second sample) against the RSS at the end, per process."""
    checks, table = [], {}
    for name, values in trace.rss_mb.items():
        series = [v for v in values[1:] if np.isfinite(v)]  # from day 1 on
        if len(series) < 2:
            checks.append(Check(f"memory flat: {name}", False, "fewer than two samples"))
            continue
        first, last = series[0], series[-1]
        table[name] = (values[0], first, last, max(series))
        checks.append(
            Check(
                f"memory flat: {name}",
                last - first <= tolerance_mb,
                f"{first:.1f} → {last:.1f} MB (peak {max(series):.1f})",
            )
        )
    return checks, table


def plot_rss(trace: RssTrace, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(8, 4.5))
    for name, values in trace.rss_mb.items():
        days = trace.sim_day[: len(values)]
        axis.plot(days, values, marker=".", label=name)
    axis.set_xlabel("sim time, days")
    axis.set_ylabel("resident memory (RSS), MB")
    axis.set_title("memory of each node process during the soak")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8, ncol=2)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def code_version() -> str:
    """The git commit the run used (``+dirty`` with local changes), or "unknown"."""
    root = Path(__file__).resolve().parents[2]

    def git(*args: str) -> str:
        command = ["git", "-C", str(root), *args]
        return subprocess.run(command, capture_output=True, text=True, check=True).stdout.strip()

    try:
        commit = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


def write_report(
    options: SoakOptions,
    result: dict[str, Any],
    checks: list[Check],
    rss_table: dict[str, tuple],
    year: RunKpis,
    months: list[tuple[str, RunKpis]],
) -> Path:
    lines = [
        "# Soak: the full loop with MPC, one process per node",
        "",
        f"Command: `{options.command}` (code {result['code']})",
        "",
        f"Run: {format_time(options.start_s)} → {format_time(options.end_s)} "
        f"({options.days:g} sim days), MPC with `{options.model.as_posix()}`, seed "
        f"{options.seed}; {len(NODES)} processes, lock step on sim time. Wall time "
        f"{result['wall_s'] / MINUTE_S:.1f} min (sim-time speed-up {result['speedup']:,.0f}×).",
        "",
        "## Checks",
        "",
        "| check | result | detail |",
        "|---|---|---|",
        *(f"| {c.name} | {'pass' if c.passed else 'FAIL'} | {c.detail} |" for c in checks),
        "",
        "## Memory (VmRSS, MB)",
        "",
        "| process | at start | after warm-up | at the end | peak |",
        "|---|---:|---:|---:|---:|",
        *(
            f"| {name} | {a:.1f} | {b:.1f} | {c:.1f} | {d:.1f} |"
            for name, (a, b, c, d) in rss_table.items()
        ),
        "",
        "The plant process exits at the end of the run: its last sample is the one before.",
        "",
        "![RSS](rss.png)",
        "",
        "## MPC",
        "",
        f"{result['plan']['plans']} plans, {result['plan']['fallbacks']} from the fallback "
        f"law (reasons: {result['plan']['fallback_reasons'] or 'none'}); solve time median "
        f"{result['plan']['solve_time_median_ms']:.1f} ms, max "
        f"{result['plan']['solve_time_max_ms']:.1f} ms.",
        "",
        "## KPIs (from the bag)",
        "",
        "```",
        year.table(),
        "```",
        "",
        "| month | heating kWh | cooling kWh | violation K·h | max violation K |",
        "|---|---:|---:|---:|---:|",
        *(
            f"| {label} | {k.heating_energy_kwh.sum():.1f} | {k.cooling_energy_kwh.sum():.1f} "
            f"| {k.comfort_violation_kh.sum():.2f} | {k.max_violation_k.max():.2f} |"
            for label, k in months
        ),
        "",
    ]
    path = options.output / "report.md"
    path.write_text("\n".join(lines))
    return path


def run(options: SoakOptions, log: Any = print) -> int:
    """Run the soak of ``options``; 0 if every check passed, 1 otherwise."""
    import yaml

    from buildmpc_ros.bags.dataset import dataset_from_bag
    from buildmpc_ros.tools.report import run_kpis
    from buildmpc_ros.tools.run import _remove_bag

    document = yaml.safe_load(Path(options.config).read_text()) or {}
    config = LoopConfig.from_dict((document.get("/**") or {}).get("ros__parameters", {}))
    config = options.weather_choice.apply(config)
    if options.bag.exists():
        _remove_bag(options.bag)
        options.bag.rmdir()
    logs = options.output / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    params = options.output / "soak_params.yaml"
    write_params(options, params)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    trace, codes, wall_s = run_graph(options, params, logs)
    checks = [
        Check(f"{name} exits 0", code == 0, f"exit code {code}") for name, code in codes.items()
    ]
    rss, rss_table = rss_checks(trace, options.rss_tolerance_mb)
    expected = expected_counts(config, options.start_s, options.end_s)
    loss, counts = loss_checks(options.bag, expected)
    lost = lost_commands(logs / "plant_simulator.log")
    loss.append(Check("no lost valve command", lost == 0, f"plant counted {lost}"))
    data = dataset_from_bag(options.bag)
    year = run_kpis(data, config.comfort)
    months = monthly_kpis(data, config.comfort, month_starts(options.start_s, options.end_s))
    checks += rss + loss + kpi_sum_checks(year, months)
    result = {
        "code": code_version(),
        "wall_s": wall_s,
        "speedup": (options.end_s - options.start_s) / wall_s,
        "exit_codes": codes,
        "rss_sim_day": trace.sim_day,
        "rss_mb": trace.rss_mb,
        "message_counts": counts,
        "expected_counts": expected,
        "plan": plan_summary(options.bag),
        "kpis": year.to_dict(),
        "monthly_kpis": {label: k.to_dict() for label, k in months},
        "checks": [{"name": c.name, "passed": c.passed, "detail": c.detail} for c in checks],
    }
    (options.output / "soak.json").write_text(json.dumps(result, indent=2))
    plot_rss(trace, options.output / "rss.png")
    report = write_report(options, result, checks, rss_table, year, months)
    for check in checks:
        log(f"{'pass' if check.passed else 'FAIL'}  {check.name}: {check.detail}")
    log(f"wall time {wall_s / MINUTE_S:.1f} min; report {report}")
    return 0 if all(check.passed for check in checks) else 1
