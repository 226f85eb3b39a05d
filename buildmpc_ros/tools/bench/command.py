"""``buildmpc bench``: options, and the run of the chosen sections."""

from __future__ import annotations

import argparse
import contextlib
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from buildmpc_ros.nodes.graph import default_domain, free_domain_id
from buildmpc_ros.tools.bench.bags import run_bags
from buildmpc_ros.tools.bench.block import print_block, run_block
from buildmpc_ros.tools.bench.datasets import prepare
from buildmpc_ros.tools.bench.figures import make_figures
from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.loop import run_loop_section
from buildmpc_ros.tools.bench.records import BenchReport, Section
from buildmpc_ros.tools.bench.report import (
    machine_info,
    print_bags,
    print_loop,
    print_scaling,
    print_solvers,
)
from buildmpc_ros.tools.bench.scaling import plot_scaling, run_scaling
from buildmpc_ros.tools.bench.settings import (
    DEFAULT_WORK_DIR,
    OPTIONAL_SECTIONS,
    SECTIONS,
    BenchSettings,
)
from buildmpc_ros.tools.bench.solvers import run_solvers
from buildmpc_ros.tools.common import write_json

#: File name of the scaling figure in ``--output``.
SCALING_FIGURE = "scaling.png"
#: Printer of each section.
PRINTERS: dict[str, Callable[[Any, BenchSettings, Log], None]] = {
    "solvers": print_solvers,
    "scaling": print_scaling,
    "loop": print_loop,
    "bags": print_bags,
    "block": print_block,
}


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
        help=f"comma-separated sections to run, of {','.join(SECTIONS + OPTIONAL_SECTIONS)} "
        f"(default: {','.join(SECTIONS)}; block: MPC on a 96-room block through ROS, ~15 min)",
    )
    parser.add_argument(
        "--repeat", type=int, default=1, help="passes over every timed measurement (default 1)"
    )
    parser.add_argument("--quick", action="store_true", help="tiny versions (a smoke test)")
    parser.add_argument("--json", type=Path, help="also write all figures as JSON to this file")
    parser.add_argument(
        "--output",
        type=Path,
        help="folder for the run's headline figures (figures.json), the printed report "
        "(report.md) and the scaling figure (scaling.png)",
    )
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
    if args.output:
        parts += ["--output", str(args.output)]
    if Path(args.work_dir) != DEFAULT_WORK_DIR:
        parts += ["--work-dir", str(args.work_dir)]
    parts += [flag for flag, on in (("--fresh", args.fresh), ("--keep", args.keep)) if on]
    if args.no_progress:
        parts.append("--no-progress")
    return " ".join(parts)


def parse_sections(text: str) -> list[str]:
    wanted = [s.strip() for s in text.split(",") if s.strip()]
    known = SECTIONS + OPTIONAL_SECTIONS
    unknown = [s for s in wanted if s not in known]
    if unknown or not wanted:
        raise ValueError(f"--only takes sections of {','.join(known)}, got {text!r}")
    return [s for s in known if s in wanted]


def _graph_domain(sections: list[str]) -> contextlib.AbstractContextManager:
    """A graph of its own for the ROS sections: never talk to another run's nodes on this
    machine (unless ``ROS_DOMAIN_ID`` names the domain to use)."""
    if "ROS_DOMAIN_ID" in os.environ or not {"loop", "bags", "block"} & set(sections):
        return contextlib.nullcontext()
    return default_domain(free_domain_id())


def _header(report: BenchReport, settings: BenchSettings, log: Log) -> None:
    machine = report.machine
    log.out(
        f"# buildmpc bench{' --quick' if settings.quick else ''}: {machine['date']}, "
        f"{machine['nproc']} x {machine['cpu']}, load {machine['load_average_start']}"
    )
    log.out()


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
    report = BenchReport(machine_info(), command_line(args), settings.to_json())
    began = time.monotonic()
    prepared = None
    if "solvers" in sections or "loop" in sections:
        families = settings.families if "solvers" in sections else ("armax",)
        prepared = prepare(settings, work, families, args.fresh, log)
    report.prepare_s = time.monotonic() - began
    _header(report, settings, log)
    with _graph_domain(sections):
        for name in sections:
            section_began = time.monotonic()
            section: Section
            if name == "solvers":
                section = run_solvers(settings, work, prepared, log)
            elif name == "scaling":
                section = run_scaling(settings, log)
                if args.output:
                    plot_scaling(section, Path(args.output) / SCALING_FIGURE)
                    section.figure = SCALING_FIGURE
            elif name == "loop":
                section = run_loop_section(settings, prepared, log, not args.no_progress, work)
            elif name == "block":
                section = run_block(settings, work, args.fresh, log)
            else:
                section = run_bags(settings, work, args.keep, log)
            section.wall_s = time.monotonic() - section_began
            report.sections[name] = section
            PRINTERS[name](section, settings, log)
            log.out(f"({name}: {section.wall_s:.0f} s of wall time)")
            log.out()
    report.wall_s = time.monotonic() - began
    report.machine["load_average_end"] = [round(v, 2) for v in os.getloadavg()]
    log.out(
        f"Total {report.wall_s:.0f} s, of which {report.prepare_s:.0f} s preparing data "
        f"sets and models; load average at the end {report.machine['load_average_end']}."
    )
    if args.json:
        write_json(args.json, report)
    if args.output:
        _write_output(Path(args.output), report, log)
    return 0


def _write_output(folder: Path, report: BenchReport, log: Log) -> None:
    """figures.json and report.md (the printed report) in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    figures = make_figures(report).to_json()
    figures["load_average_end"] = report.machine["load_average_end"]
    write_json(folder / "figures.json", figures)
    text = "\n".join(log.lines).rstrip() + "\n"
    (folder / "report.md").write_text(f"Command: `{report.command}`\n\n{text}")


__all__ = ["add_parser", "command_line", "handle", "parse_sections"]
