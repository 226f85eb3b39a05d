"""Solver section: the paper's computation table, one worker process per (model, solver)."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from buildmpc_ros.tools.bench.datasets import Prepared
from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.records import (
    ObjectiveDifference,
    SolverCase,
    SolverSection,
    WorkerMemory,
)
from buildmpc_ros.tools.bench.settings import (
    AFFINE_FAMILIES,
    AFFINE_HORIZON,
    SOLVER_PAIRS,
    BenchSettings,
    relative_difference,
)
from buildmpc_ros.tools.bench.timing import median, percentile, time_calls

#: Message builds timed per family (the two messages of one step).
MESSAGE_SAMPLES = 300

#: Lines of a failed worker's stderr quoted in the error.
_STDERR_TAIL = 15


def run_worker(spec: dict[str, Any], work: Path) -> dict[str, Any]:
    """Run :func:`~buildmpc_ros.tools.bench.worker.solver_worker` in a fresh interpreter."""
    with tempfile.TemporaryDirectory(dir=work) as folder:
        spec_file = Path(folder) / "spec.json"
        out_file = Path(folder) / "result.json"
        spec_file.write_text(json.dumps(spec))
        completed = subprocess.run(
            [
                sys.executable,
                "-m",
                "buildmpc_ros.tools.bench.worker",
                str(spec_file),
                str(out_file),
            ],
            capture_output=True,
            text=True,
        )
        if completed.returncode != 0 or not out_file.is_file():
            tail = "\n".join(completed.stderr.strip().splitlines()[-_STDERR_TAIL:])
            raise RuntimeError(
                f"benchmark worker {spec['family']}/{spec['solver']} failed "
                f"(exit {completed.returncode}):\n{tail}"
            )
        return json.loads(out_file.read_text())


def summarise_case(result: dict[str, Any], input_weight: float) -> SolverCase:
    """The table row of one R from a worker's per-instant records."""
    records = [r for r in result["records"] if r["input_weight"] == input_weight]
    totals = [r["total_s"] for r in records]
    solves = [r["solve_s"] for r in records]
    fallen = [r for r in records if r["fallback"]]
    return SolverCase(
        family=result["family"],
        solver=result["solver"],
        input_weight=input_weight,
        horizon=result["horizon"],
        solves=len(records),
        usable=sum(r["usable"] for r in records),
        statuses=sorted({r["status"] for r in records}),
        median_s=median(totals),
        p99_s=percentile(totals, 99),
        max_s=max(totals) if totals else None,
        first_solve_s=result["first_solve_s"].get(str(input_weight)),
        model_median_s=median([r["model_s"] for r in records]),
        model_share=median([r["model_s"] / r["total_s"] for r in records if r["total_s"] > 0]),
        iterations_median=median([float(r["iterations"]) for r in records]),
        instants=[
            {k: r[k] for k in ("row", "pass_", "total_s", "solve_s", "objective", "status")}
            for r in records
        ],
        solve_median_s=median(solves),
        solve_p99_s=percentile(solves, 99),
        fallbacks=len(fallen),
        fallback_reasons=dict(Counter(r["fallback_reason"] or r["status"] for r in fallen)),
        solvers_used=dict(Counter(r["solver_used"] for r in records)),
    )


def message_build_s(family: str, horizon: int, rooms: list[str]) -> float | None:
    """Median time, s, of building one step's two messages as the ``mpc_node`` does
    (``duty_msg`` and ``MpcNode.plan_message``) from a plan of (N, R).

    Timed here, not in the worker: importing the ROS messages would add rclpy to the
    worker's memory figure, and the build depends only on the sizes.
    """
    from buildmpc_ros.core.config import LoopConfig
    from buildmpc_ros.core.mpc.controller import ControlDecision
    from buildmpc_ros.core.mpc.problem import MpcProblem, MpcSolution
    from buildmpc_ros.core.types import MODE_HEATING
    from buildmpc_ros.nodes.convert import duty_msg
    from buildmpc_ros.nodes.mpc_node import MpcNode

    shape = (horizon, len(rooms))
    plan = np.full(shape, 0.5)
    solution = MpcSolution(
        plan, plan + 20.0, np.zeros(shape), 1.0, "optimal", "daqp: optimal", 5, 1e-3, "daqp"
    )
    decision = ControlDecision(plan[0], solution, False, "", False, False, MODE_HEATING)
    problem = MpcProblem(lower_c=np.full(shape, 21.0), upper_c=np.full(shape, 24.0))
    config = LoopConfig(horizon_steps=horizon)
    policy = SimpleNamespace(
        last_problem=problem, model=SimpleNamespace(family=family), name=f"mpc_{family}"
    )
    node = SimpleNamespace(config=config, rooms=list(rooms), policy=policy)
    time_s = 1.7e9

    def build(_: int) -> None:
        duty_msg(time_s, node.rooms, decision.duty, config.step_s, policy.name)
        MpcNode.plan_message(node, time_s, decision)

    return time_calls(build, MESSAGE_SAMPLES).median_s


def compare(
    ours: dict[str, Any], reference: dict[str, Any], input_weight: float
) -> ObjectiveDifference:
    """Objective of our solver against the reference's on the instants both solved."""
    ref = {
        r["row"]: r["objective"]
        for r in reference["records"]
        if r["input_weight"] == input_weight and r["pass_"] == 0 and r["usable"]
    }
    pairs = [
        (r["objective"], ref[r["row"]])
        for r in ours["records"]
        if r["input_weight"] == input_weight and r["pass_"] == 0 and r["usable"] and r["row"] in ref
    ]
    diffs = [relative_difference(mine, theirs) for mine, theirs in pairs]
    return ObjectiveDifference(
        family=ours["family"],
        solver=ours["solver"],
        reference=reference["solver"],
        input_weight=input_weight,
        pairs=len(diffs),
        reference_objective_median=median([theirs for _, theirs in pairs]),
        median_abs=median([abs(d) for d in diffs]),
        largest=max(diffs) if diffs else None,
        smallest=min(diffs) if diffs else None,
    )


def worker_spec(
    settings: BenchSettings, work: Path, prepared: Prepared, family: str, solver: str
) -> dict[str, Any]:
    """What one worker runs: its instants, weights R and horizon, and the budgets."""
    if family in AFFINE_FAMILIES:
        rows, weights, horizon = prepared.rows, settings.input_weights, AFFINE_HORIZON
        if solver == "cvxopt":
            rows = rows[: settings.reference_instants]
    elif solver == "ccp":
        rows = prepared.rows[: settings.convex_instants]
        weights, horizon = settings.input_weights, settings.convex_horizon
    else:
        rows = prepared.rows[: settings.cobyla_instants]
        weights, horizon = settings.cobyla_input_weights, settings.convex_horizon
    return {
        "family": family,
        "solver": solver,
        "model_file": str(prepared.model_files[family]),
        "eval_file": str(prepared.eval_file),
        "rows": rows,
        "warmup_row": prepared.warmup_row,
        "input_weights": list(weights),
        "slack_weight": settings.slack_weight,
        "horizon": horizon,
        "repeat": settings.repeat,
        "cobyla_max_iter": settings.cobyla_max_iter,
        "traced_cobyla_iter": settings.traced_cobyla_iter,
    }


def run_solvers(settings: BenchSettings, work: Path, prepared: Prepared, log: Log) -> SolverSection:
    section = SolverSection(
        models=prepared.models,
        warmup_row=prepared.warmup_row,
        rows=prepared.rows,
        cases=[],
        objective_differences=[],
        memory_mb=[],
    )
    for family in settings.families:
        kind = "affine" if family in AFFINE_FAMILIES else "convex"
        results = {}
        for solver in SOLVER_PAIRS[kind]:
            spec = worker_spec(settings, work, prepared, family, solver)
            log.info(
                f"solvers: {family} / {solver}: {len(spec['rows'])} instants x R in "
                f"{spec['input_weights']} x {settings.repeat} pass(es), N = {spec['horizon']} ..."
            )
            began = time.perf_counter()
            result = run_worker(spec, work)
            log.info(f"  done in {time.perf_counter() - began:.1f} s")
            results[solver] = result
            memory = WorkerMemory(family, solver, **result["memory_mb"])
            memory.heavy_modules = list(result["heavy_modules"])
            section.memory_mb.append(memory)
            for input_weight in spec["input_weights"]:
                section.cases.append(summarise_case(result, float(input_weight)))
        ours, reference = SOLVER_PAIRS[kind]
        reference_weights = (
            settings.cobyla_input_weights if reference == "cobyla" else settings.input_weights
        )
        for input_weight in reference_weights:
            section.objective_differences.append(
                compare(results[ours], results[reference], float(input_weight))
            )
        horizon = results[ours]["horizon"]
        section.message_median_s[family] = message_build_s(family, horizon, _room_names())
    return section


def _room_names() -> list[str]:
    from buildmpc_ros.core.config import LoopConfig

    return list(LoopConfig().room_names)


__all__ = [
    "compare",
    "message_build_s",
    "run_solvers",
    "run_worker",
    "summarise_case",
    "worker_spec",
]
