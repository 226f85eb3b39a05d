"""What ``buildmpc bench`` prints: progress lines, the machine, and each section's tables.

Text that states a threshold quotes the constant the code uses (``YEAR_TARGET_S``,
``OBJECTIVE_FLOOR``, ``RELIABLE_QOS.depth``, the writer's chunk size).
"""

from __future__ import annotations

import datetime as dt
import os
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.mpc.solvers import DENSE_MAX_DUTIES
from buildmpc_ros.core.units import HOUR_S, MINUTE_S
from buildmpc_ros.nodes.base import RELIABLE_QOS
from buildmpc_ros.tools.bench.bags import CHUNK_BYTES, RSS_SAMPLES
from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.records import (
    BagSection,
    LoopSection,
    ScalingSection,
    SolverSection,
)
from buildmpc_ros.tools.bench.scaling import APARTMENT_ROOMS
from buildmpc_ros.tools.bench.settings import (
    AFFINE_HORIZON,
    MSE_STEPS,
    OBJECTIVE_FLOOR,
    PAPER_FIGURES,
    YEAR_TARGET_S,
    BenchSettings,
)
from buildmpc_ros.tools.common import format_cell, format_number, markdown_table

#: Solvers that are the paper's (their rows carry the paper's figures).
PAPER_SOLVERS = ("cvxopt", "cobyla")
#: Distributions whose versions go with the figures (import name -> distribution).
VERSIONED = {
    "numpy": "numpy",
    "scipy": "scipy",
    "daqp": "daqp",
    "piqp": "piqp",
    "clarabel": "clarabel",
    "cvxopt": "cvxopt",
    "torch": "torch",
    "sklearn": "scikit-learn",
    "mcap": "mcap",
    "rosbags": "rosbags",
}


def ms(seconds: float | None) -> float | None:
    return None if seconds is None else 1e3 * seconds


def _proc_line(path: str, key: str) -> str | None:
    """The value after ``key`` in a ``/proc`` file, None where unavailable."""
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key):
                return line.split(":", 1)[1].strip()
    except OSError:
        return None
    return None


def machine_info() -> dict[str, Any]:
    """nproc, CPU model, memory, load, versions: what the figures were measured on."""
    cpu = _proc_line("/proc/cpuinfo", "model name") or platform.processor() or platform.machine()
    memory = _proc_line("/proc/meminfo", "MemTotal")
    versions = {"python": platform.python_version()}
    for name, dist in VERSIONED.items():
        try:
            versions[name] = version(dist)
        except PackageNotFoundError:  # a missing distribution only leaves the version out
            versions[name] = "?"
    return {
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "memory_gb": None if memory is None else round(int(memory.split()[0]) / 1024**2, 1),
        "load_average_start": [round(v, 2) for v in os.getloadavg()],
        "platform": platform.platform(),
        "versions": versions,
    }


# ---------------------------------------------------------------------------------------------
# Solvers


def _solver_rows(section: SolverSection) -> list[list[Any]]:
    rows = []
    for case in section.cases:
        paper = PAPER_FIGURES.get(case.family)
        reference = case.solver in PAPER_SOLVERS
        paper_s = f"{paper[0]:g}" if paper and case.input_weight == 0 and reference else None
        share = None if case.model_share is None else f"{100 * case.model_share:.0f} %"
        rows.append(
            [
                case.family,
                f"{case.input_weight:g}",
                case.solver + (" (paper's)" if reference else ""),
                case.solves,
                case.usable,
                ms(case.solve_median_s),
                ms(case.median_s),
                ms(case.p99_s),
                ms(case.max_s),
                case.fallbacks,
                ms(case.first_solve_s),
                ms(case.model_median_s),
                share,
                case.iterations_median,
                paper_s,
            ]
        )
    return rows


_SOLVER_HEADERS = [
    "model",
    "R",
    "solver",
    "solves",
    "usable",
    "solve ms",
    "step ms",
    "step p99 ms",
    "step max ms",
    "fallbacks",
    "warm-up ms",
    "model ms",
    "model share",
    "iters",
    "paper s",
]


def _print_solver_times(section: SolverSection, settings: BenchSettings, log: Log) -> None:
    log.out(
        f"Horizon {AFFINE_HORIZON} steps of {settings_step_min()} min (ICNN: "
        f"{settings.convex_horizon}), λ = {settings.slack_weight:g}; models fitted on "
        f"{settings.train_days:g} days of the hysteresis baseline from {settings.train_start}; "
        f"instants: consecutive heating steps from {settings.eval_start} (another simulated "
        "period, perfect forecasts). One untimed warm-up solve at the instant before the first "
        "(a controller that has been running). Our solvers run through the controller as "
        "the mpc_node calls it (MpcPolicy.step: features, prediction, comfort bounds, QP "
        "build, solve, checks; mpc: DAQP on the condensed QP for small N·R, PIQP on the sparse "
        "one for large, with the retry chain; ccp: the convex-concave procedure) and "
        "warm-start over consecutive instants; CVXOPT (the tight tolerances of "
        "core/mpc/reference.py) and COBYLA solve the same problems from the same prediction "
        "and start cold as in the paper."
    )
    log.out()
    log.out(markdown_table(_SOLVER_HEADERS, _solver_rows(section)))
    log.out()
    log.out(
        "solve ms: the solver's own time (MpcSolution.solve_time_s: QP or NLP build and "
        "solve); step ms: the whole controller step (references: prediction + solve), without "
        "the messages (below); fallbacks: steps whose command was the fallback (references: "
        "unusable plans). warm-up ms: the untimed first step (for ccp also the choice of the "
        "Jacobian method). model ms: the prediction (features and the model's affine map, "
        "recursion or ICNN plan model); model share: its median fraction of the step; iters: "
        "solver iterations (DAQP/PIQP, CVXOPT interior-point, SLSQP summed over the ccp "
        "linearisations, COBYLA model evaluations). paper s: the paper's solve time "
        "(i7-7500U, R = 0) beside the run of its solver."
    )
    log.out()
    messages = ", ".join(
        f"{family} {format_cell(ms(value))} ms"
        for family, value in section.message_median_s.items()
    )
    log.out(
        "Building the step's two messages (duty_msg and MpcNode.plan_message), timed in the "
        f"parent process (ROS messages would weigh on the worker's memory): {messages}."
    )
    log.out()
    for case in section.cases:
        if case.fallback_reasons:
            reasons = "; ".join(f"{n} x {why}" for why, n in case.fallback_reasons.items())
            log.out(f"- {case.family} {case.solver} R = {case.input_weight:g}: {reasons}")


def settings_step_min() -> str:
    """The step of the solver cases (the loop configuration's default), minutes."""
    return format_number(LoopConfig().step_s / MINUTE_S)


def _print_objectives(section: SolverSection, log: Log) -> None:
    rows = [
        [
            d.family,
            f"{d.input_weight:g}",
            f"{d.solver} vs {d.reference}",
            d.pairs,
            d.reference_objective_median,
            d.median_abs,
            d.largest,
            d.smallest,
        ]
        for d in section.objective_differences
    ]
    headers = ["model", "R", "objective", "pairs", "ref objective", "median |rel diff|"]
    log.out(markdown_table([*headers, "max", "min"], rows))
    log.out()
    log.out(
        "ref objective: median cost of the reference's plans (λ · K-steps of violation + R "
        f"duty²); rel diff = (ours - reference) / max(|reference|, {OBJECTIVE_FLOOR:g}) per "
        "instant solved by both; negative: our plan is cheaper."
    )
    log.out()


def _print_memory(section: SolverSection, settings: BenchSettings, log: Log) -> None:
    rows = [
        [
            m.family,
            m.solver,
            m.baseline_rss,
            m.after_imports_rss,
            m.after_loading_rss,
            m.peak_rss,
            m.peak_rss - m.baseline_rss,
            m.solve_traced_peak,
            PAPER_FIGURES[m.family][1]
            if m.family in PAPER_FIGURES and m.solver in PAPER_SOLVERS
            else None,
        ]
        for m in section.memory_mb
    ]
    headers = ["model", "solver", "start MB", "+imports MB", "+model MB", "peak MB"]
    headers += ["peak - start MB", "solve traced MB", "paper MB"]
    log.out(markdown_table(headers, rows))
    log.out()
    log.out(
        "Peak resident set size (the process's own high-water mark VmHWM; ru_maxrss would "
        "carry the parent's peak across fork and exec) of a fresh process per (model, solver): "
        "at start (interpreter + the worker module), after importing the model's and the "
        "solver's libraries, after loading the model and the instants, and after all solves. "
        "solve traced: tracemalloc peak of one instant's model evaluation and solve (NumPy and "
        "Python objects only; torch, DAQP, PIQP and CVXOPT allocate in C outside it; COBYLA "
        f"with {settings.traced_cobyla_iter} evaluations, as tracing slows it down many "
        "times). Heavy libraries loaded by each worker (of torch, pandas, pvlib, rclpy, "
        "sklearn): "
        + "; ".join(
            f"{m.family}/{m.solver} {', '.join(m.heavy_modules) or 'none'}"
            for m in section.memory_mb
        )
        + "."
    )


def print_solvers(section: SolverSection, settings: BenchSettings, log: Log) -> None:
    log.out("## solvers: one MPC step, model evaluation + solve")
    log.out()
    _print_solver_times(section, settings, log)
    _print_objectives(section, log)
    _print_memory(section, settings, log)
    log.out()
    rows = [
        [family, m.dof, m.train_rows, m.fit_time_s, m.mse_12_steps_c2]
        for family, m in section.models.items()
    ]
    headers = ["model", "parameters", "training rows", "fit s", f"MSE {MSE_STEPS} steps K²"]
    log.out(markdown_table(headers, rows))
    log.out()


# ---------------------------------------------------------------------------------------------
# Scaling


def print_scaling(section: ScalingSection, settings: BenchSettings, log: Log) -> None:
    log.out("## scaling: the controller's QP solve time per step against N·R")
    log.out()
    log.out(
        f"Random ARMAX-like recursions of buildings of {APARTMENT_ROOMS}-room apartments "
        "(random_recursion_problem, group = 3), R = "
        f"{section.input_weight:g}, λ = {settings.slack_weight:g}; independent problems, "
        "each solved cold by MpcQpSolver as the controller does (condensed DAQP up to "
        f"{DENSE_MAX_DUTIES} duties, sparse PIQP above; time: QP build + solve), and the "
        "first of them by CVXOPT (tight tolerances, dense) within its size cap."
    )
    log.out()
    rows, notes = [], []
    for case in section.cases:
        ours, cvx = case.mpc, case.cvxopt
        ratio = cvx.median_s / ours.median_s if ours.median_s and cvx.median_s else None
        rows.append(
            [
                case.rooms,
                case.horizon,
                case.duties,
                f"{case.form} ({case.solver})",
                ours.solves,
                ms(ours.median_s),
                ours.iterations_median,
                cvx.solves,
                ms(cvx.median_s),
                ratio,
                case.objective_max_abs_rel_diff if cvx.solves is not None else None,
            ]
        )
        if cvx.skipped:
            notes.append(f"{case.rooms} rooms, N = {case.horizon}: CVXOPT skipped, {cvx.skipped}")
    headers = ["rooms", "N", "N·R", "form (solver)", "solves", "median ms", "iters"]
    headers += ["CVXOPT solves", "CVXOPT median ms", "CVXOPT/ours", "max |rel diff|"]
    log.out(markdown_table(headers, rows))
    log.out()
    log.out(
        f"Fitted slope of log(time) against log(N·R): {format_cell(section.slope)} over all "
        f"sizes, {format_cell(section.sparse_slope)} over the sparse ones (1 = linear)."
        + (f" Figure: {section.figure}." if section.figure else "")
    )
    if notes:
        log.out()
        for note in notes:
            log.out(f"- {note}")
    log.out()


# ---------------------------------------------------------------------------------------------
# Loop


def print_loop(section: LoopSection, settings: BenchSettings, log: Log) -> None:
    target_min = format_number(YEAR_TARGET_S / MINUTE_S)
    log.out("## loop: closed-loop sim-time speed-up")
    log.out()
    log.out(
        f"From {section.start}, default apartment; ROS graph: every node in one process "
        "through real topics in lock step on sim time (run_loop, no recording); core: "
        "simulate() with the same core objects. year: wall time extrapolated to 365 days, "
        f"target {target_min} min."
    )
    log.out()
    rows = []
    for run in section.runs:
        extra = []
        if run.lost_commands is not None:
            extra.append(f"lost commands {run.lost_commands}")
        if run.fallbacks is not None:
            extra.append(f"fallbacks {run.fallbacks}")
        if run.solve_median_s is not None:
            extra.append(f"median solve {1e3 * run.solve_median_s:.1f} ms")
        rows.append(
            [
                run.name,
                run.via,
                run.days,
                run.wall_s,
                f"{run.speedup:,.0f}x",
                f"{run.year_wall_s / MINUTE_S:.1f} min",
                "yes" if run.meets_year_target else "no",
                ", ".join(extra),
            ]
        )
    headers = ["controller", "via", "sim days", "wall s", "speed-up", "year"]
    log.out(markdown_table([*headers, f"< {target_min} min", "notes"], rows))
    log.out()


# ---------------------------------------------------------------------------------------------
# Bags


def _bag_rows(section: BagSection) -> list[list[Any]]:
    write, read = section.write, section.read
    rows = [
        [
            "write (BagWriter)",
            write.messages,
            write.wall_s,
            write.messages_per_s,
            write.payload_mb_per_s,
            f"file {write.file_mb:.1f} MB ({write.file_mb_per_s:.2f} MB/s)",
        ],
        [
            "read (BagReader.messages)",
            read.messages,
            read.wall_s,
            read.messages_per_s,
            read.payload_mb_per_s,
            "",
        ],
    ]
    for replay in section.replay:
        rows.append(
            [
                f"replay -> {replay.subscriber_history} subscriber, "
                + ("own executor thread" if replay.own_executor else "player's executor"),
                replay.received,
                replay.wall_s,
                replay.messages_per_s,
                None,
                f"published {replay.published:,} in {replay.played_s:.1f} s "
                f"({format_cell(replay.published_per_s)}/s), not received {replay.lost:,}"
                + ("" if replay.finished else ", stopped by the time limit"),
            ]
        )
    return rows


def print_bags(section: BagSection, settings: BenchSettings, log: Log) -> None:
    write, first = section.write, section.replay[0]
    chunk = format_number(CHUNK_BYTES / 2**20)
    log.out("## bags: record and replay throughput")
    log.out()
    log.out(
        f"{write.sim_days:g} sim days of {write.topics} topics: the 1-min topics (3 room "
        "temperatures, heat meter, valve states, weather, valve command) and the 30-min topics "
        "(room states, forecast, room energy, duty cycles); CDR from rclpy templates with the "
        f"stamps and values patched per message; zstd chunks of {chunk} MiB."
    )
    log.out()
    headers = ["", "messages", "wall s", "messages/s", "CDR MB/s", "notes"]
    log.out(markdown_table(headers, _bag_rows(section)))
    log.out()
    log.out(
        f"Making one message (copy and patch the template) costs {write.make_message_us:.1f} "
        "µs of the write figure. Writer memory (resident set): "
        f"{format_cell(write.rss_before_mb)} MB before, "
        f"{format_cell(write.rss_first_sample_mb)} MB at {100 / RSS_SAMPLES:g} %, "
        f"{format_cell(write.rss_max_mb)} MB at most, {format_cell(write.rss_after_mb)} MB "
        f"after closing. Replay: the first {first.bag_seconds / HOUR_S:.1f} h of the bag "
        f"(~{first.limit_messages:,} messages; time limit {first.limit_s:g} s) played by the "
        "bag_player node at rate 0 into a subscriber node in the same process (deserializing "
        f"every message; reliable, keep all or the nodes' keep last {RELIABLE_QOS.depth}), "
        "spun in an executor thread of its own or in the player's executor. At rate 0 the "
        "player waits for every message to be acknowledged, which DDS does when the message "
        "reaches the subscriber's queue, not its callback: a keep-last subscriber that falls "
        "behind loses messages."
    )
    log.out()


__all__ = [
    "machine_info",
    "ms",
    "print_bags",
    "print_loop",
    "print_scaling",
    "print_solvers",
]
