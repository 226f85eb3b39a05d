"""Scaling section: the controller's QP solve time per step against N·R, with its slope.

Problems: :func:`~buildmpc_ros.core.mpc.recursion.random_recursion_problem` with ``group=3``
(a building of repeated 3-room apartments: ARMAX-like recursions coupled within each
apartment), solved by :class:`~buildmpc_ros.core.mpc.solvers.MpcQpSolver` as the controller
does (condensed DAQP up to ``DENSE_MAX_DUTIES`` duties, sparse PIQP above), and by CVXOPT
(tight tolerances, dense) where it is affordable.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from buildmpc_ros.core.mpc.problem import MpcWeights
from buildmpc_ros.core.mpc.recursion import random_recursion_problem
from buildmpc_ros.core.mpc.reference import solve_with_cvxopt
from buildmpc_ros.core.mpc.solvers import MpcQpSolver
from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.records import ScalingPoint, ScalingSection
from buildmpc_ros.tools.bench.settings import BenchSettings, relative_difference
from buildmpc_ros.tools.bench.timing import median, time_calls

#: R of the scaling problems (``random_recursion_problem``'s default weight).
INPUT_WEIGHT = 1.0
#: Rooms per apartment of the scaling buildings.
APARTMENT_ROOMS = 3


def _problems(rooms: int, horizon: int, count: int) -> list[tuple]:
    """``count`` random problems of one size, from a seed of the size (deterministic)."""
    rng = np.random.default_rng(1000 * rooms + horizon)
    return [
        random_recursion_problem(
            rng, horizon, rooms, group=APARTMENT_ROOMS, input_weight=INPUT_WEIGHT
        )
        for _ in range(count)
    ]


def scaling_case(rooms: int, horizon: int, settings: BenchSettings) -> ScalingPoint:
    """The controller's solver and (within its cap) CVXOPT on random problems of one size."""
    point = ScalingPoint(rooms, horizon)
    weights = MpcWeights(INPUT_WEIGHT, settings.slack_weight)
    problems = _problems(rooms, horizon, settings.scaling_solves)
    solver = MpcQpSolver(horizon, rooms, weights)
    point.form = "condensed" if horizon * rooms <= solver.dense_max_duties else "sparse"
    # The problems are independent: each solve starts cold (no warm start carries over).
    timing = time_calls(
        lambda i: solver.solve(*problems[i], warm_start=False),
        len(problems),
        deadline=time.perf_counter() + settings.scaling_budget_s,
        min_calls=2,
    )
    solutions = timing.results
    point.solver = ",".join(sorted({s.solver for s in solutions}))
    point.mpc.solves = timing.calls
    point.mpc.first_s = timing.samples_s[0]
    point.mpc.median_s = timing.median_s
    point.mpc.iterations_median = median([float(s.iterations) for s in solutions])
    if point.duties > settings.cvxopt_max_variables:
        point.cvxopt.skipped = (
            f"{point.duties} duties > cap {settings.cvxopt_max_variables} (dense interior point)"
        )
        return point
    affine = [(p.to_affine(), q) for p, q in problems[: settings.cvxopt_solves]]
    reference = time_calls(
        lambda i: solve_with_cvxopt(*affine[i], weights),
        len(affine),
        deadline=time.perf_counter() + settings.scaling_budget_s,
        min_calls=1,
    )
    diffs = [
        relative_difference(solutions[i].objective, ref.objective)
        for i, ref in enumerate(reference.results)
        if ref.usable and solutions[i].usable and math.isfinite(solutions[i].objective)
    ]
    point.cvxopt.solves = reference.calls
    point.cvxopt.first_s = reference.samples_s[0]
    point.cvxopt.median_s = reference.median_s
    point.cvxopt.iterations_median = median([float(s.iterations) for s in reference.results])
    point.objective_max_abs_rel_diff = max(abs(d) for d in diffs) if diffs else None
    return point


def fitted_slope(points: list[ScalingPoint]) -> float | None:
    """Slope of log(median time) against log(N·R) by least squares (None below 2 sizes)."""
    pairs = [(p.duties, p.mpc.median_s) for p in points if p.mpc.median_s]
    if len({d for d, _ in pairs}) < 2:
        return None
    x, y = np.log([d for d, _ in pairs]), np.log([t for _, t in pairs])
    return float(np.polyfit(x, y, 1)[0])


def plot_scaling(section: ScalingSection, path: Path) -> Path:
    """Log-log figure of the median solve time against N·R, with the fitted line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for horizon in sorted({p.horizon for p in section.cases}):
        cases = [p for p in section.cases if p.horizon == horizon and p.mpc.median_s]
        ax.loglog(
            [p.duties for p in cases], [p.mpc.median_s for p in cases], "o", label=f"N = {horizon}"
        )
    cvx = [p for p in section.cases if p.cvxopt.median_s]
    if cvx:
        ax.loglog(
            [p.duties for p in cvx],
            [p.cvxopt.median_s for p in cvx],
            "x",
            color="grey",
            label="CVXOPT (dense)",
        )
    measured = [p for p in section.cases if p.mpc.median_s]
    if section.slope is not None and measured:
        duties = np.array([p.duties for p in measured], float)
        x, y = np.log(duties), np.log([p.mpc.median_s for p in measured])
        intercept = float(np.mean(y - section.slope * x))
        line = np.geomspace(duties.min(), duties.max(), 50)
        label = f"fit: slope {section.slope:.2f}"
        ax.loglog(line, np.exp(intercept) * line**section.slope, "k--", label=label)
    ax.set_xlabel("duties N·R")
    ax.set_ylabel("median solve time per step, s")
    ax.set_title(f"MpcQpSolver on {APARTMENT_ROOMS}-room apartments (R = {section.input_weight:g})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run_scaling(settings: BenchSettings, log: Log) -> ScalingSection:
    cases = []
    for rooms, horizon in settings.scaling_cases:
        log.info(f"scaling: {rooms} rooms, N = {horizon} ...")
        began = time.perf_counter()
        cases.append(scaling_case(rooms, horizon, settings))
        log.info(f"  done in {time.perf_counter() - began:.1f} s")
    section = ScalingSection(INPUT_WEIGHT, settings.slack_weight, cases)
    section.slope = fitted_slope(cases)
    section.sparse_slope = fitted_slope([p for p in cases if p.form == "sparse"])
    return section


__all__ = ["fitted_slope", "plot_scaling", "run_scaling", "scaling_case"]
