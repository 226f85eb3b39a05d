"""``buildmpc faults`` run end to end: the scenario, the runs, their analysis and the files."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.faults import Fault, FaultScenario
from buildmpc_ros.tools.common import write_json
from buildmpc_ros.tools.fault_report.analysis import ReferenceRun, analyse
from buildmpc_ros.tools.fault_report.options import (
    FaultOptions,
    options_from_args,
    read_config,
    standard_scenario,
)
from buildmpc_ros.tools.fault_report.report import (
    FaultReport,
    plot_deltas,
    report_markdown,
    table_text,
)
from buildmpc_ros.tools.fault_report.runs import RunTask, run_all, train_armax

#: Faults whose effect depends on what the controller does with flagged room states.
GATED_KINDS = ("sensor_freeze", "sensor_nan", "sensor_silent", "clock_jump_back")


def handle(args: argparse.Namespace) -> int:
    return run(options_from_args(args))


def checked_scenario(options: FaultOptions, config: LoopConfig) -> FaultScenario:
    """The scenario of ``options`` (``--scenario`` or the standard one), each fault checked
    on its own; ``ValueError`` naming the fault that is invalid or outside the run."""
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
    return scenario


def plan_runs(
    options: FaultOptions, scenario: FaultScenario, base: dict[str, Any]
) -> tuple[list[RunTask], list[tuple[str, Fault, bool]]]:
    """The runs (the references first) and, per fault run, its (name, fault, gated)."""
    gate = scenario.unusable_quality
    tasks = [RunTask("reference", scenario=FaultScenario((), gate).to_dict(), **base)]
    plan: list[tuple[str, Fault, bool]] = []
    for index, fault in enumerate(scenario.faults):
        variants = []
        if options.gate in ("off", "both"):
            variants.append(False)
        if options.gate in ("on", "both") and (fault.kind in GATED_KINDS or options.gate == "on"):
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
    return tasks, plan


def run(options: FaultOptions, log: Callable[[str], None] = print) -> int:
    """Run the study of ``options``; 0 if every check passed, 1 otherwise."""
    began = time.perf_counter()
    config, mpc = read_config(options.config)
    config = options.weather_choice.apply(config)
    scenario = checked_scenario(options, config)
    options.output.mkdir(parents=True, exist_ok=True)
    training = None
    model_file = None
    if options.controller == "armax":
        from buildmpc_ros.core.models.files import save_model

        model, training = train_armax(config, options, log)
        with tempfile.TemporaryDirectory(prefix="buildmpc-faults-") as folder:
            path = Path(folder) / "armax.npz"
            save_model(model, path)
            model_file = path.read_bytes()
    base = {
        "controller": options.controller,
        "config": config.to_dict(),
        "mpc": mpc,
        "start_s": options.start_s,
        "days": options.days,
        "seed": options.seed,
    }
    tasks, plan = plan_runs(options, scenario, base)
    log(f"runs         {len(tasks)} of {options.days:g} days on {options.engine.describe()}")
    results = run_all(tasks, options.engine, model_file)
    reference_result, reference_wall_s = results["reference"]
    reference = ReferenceRun.of(reference_result, config, options.end_s, reference_wall_s)
    rows = []
    for name, fault, gated in plan:
        result, wall = results[name]
        against = results["reference+gate"][0] if gated else reference_result
        rows.append(analyse(name, fault, gated, result, against, config, options, wall))
    wall_s = time.perf_counter() - began
    figure = plot_deltas(
        rows,
        options.output / "faults.png",
        f"Faults against the fault-free run ({options.controller}, {options.days:g} days "
        f"from {options.start[:10]})",
    )
    report = options.output / "report.md"
    report.write_text(report_markdown(options, config, rows, reference, training, figure, wall_s))
    numbers = write_json(
        options.output / "faults.json",
        FaultReport(options, training, reference, rows, wall_s),
        indent=2,
    )
    log(table_text(rows))
    log(f"wrote        {report}")
    log(f"wrote        {figure}")
    log(f"wrote        {numbers}")
    passed = reference.passed and all(row.passed for row in rows)
    if not passed:
        failed = [row.effect.label for row in rows if not row.passed]
        print(f"buildmpc: checks failed: {', '.join(failed) or 'reference'}", file=sys.stderr)
    return 0 if passed else 1
