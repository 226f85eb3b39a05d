"""Scaling section: QP solve time per step against the number of rooms and the horizon."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from buildmpc_ros.core.mpc.problem import MpcProblem, MpcWeights
from buildmpc_ros.core.mpc.qp import AffineMpcSolver
from buildmpc_ros.core.mpc.reference import solve_with_cvxopt
from buildmpc_ros.core.types import AffinePrediction
from buildmpc_ros.core.units import DAY_S, HOUR_S
from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.records import ScalingPoint, ScalingSection
from buildmpc_ros.tools.bench.settings import (
    CVXOPT_DEFAULT_TOLERANCES,
    BenchSettings,
    relative_difference,
)
from buildmpc_ros.tools.bench.timing import median, time_calls

#: R of the scaling problems.
INPUT_WEIGHT = 1.0
#: Comfort band of the scaling problems, °C: lower bound by day (07-22 h) and by night, upper.
DAY_LOWER_C, NIGHT_LOWER_C, UPPER_C = 21.0, 20.0, 24.0
STEP_S = 1800.0


def random_building(
    rng: np.random.Generator, rooms: int, step_s: float = STEP_S
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random stable thermal model of ``rooms`` rooms on a ring, one state per room.

    ``x[k+1] = A x[k] + b * u[k] + c_amb * ambient[k]``: each room loses heat to the ambient
    (time constant chosen so that holding 21 °C at 2 °C takes a duty of 0.2-0.6) and exchanges
    heat with its two ring neighbours (10-30 h); a unit duty raises the room by 0.05-0.5 K per
    step. Rows of ``A`` are positive and sum to less than one, so the model is stable.

    Returns
    -------
    a : (R, R) array
    b : (R,) array, K per unit duty and step
    c_amb : (R,) array, weight of the ambient temperature
    """
    dt_h = step_s / HOUR_S
    b = rng.uniform(0.05, 0.5, rooms)
    tau_amb = dt_h * 19.0 / (b * rng.uniform(0.2, 0.6, rooms))
    tau_nb = rng.uniform(10.0, 30.0, rooms)
    a = np.diag(1.0 - dt_h / tau_amb)
    if rooms > 1:
        for i in range(rooms):
            for j in {(i - 1) % rooms, (i + 1) % rooms} - {i}:
                a[i, i] -= dt_h / tau_nb[i] / 2.0
                a[i, j] += dt_h / tau_nb[i] / 2.0
    return a, b, dt_h / tau_amb


def impulse_gains(a: np.ndarray, b: np.ndarray, horizon: int) -> np.ndarray:
    """Gains (N, R, N, R) of the duty of step j on the temperature at the end of step k >= j."""
    rooms = a.shape[0]
    gain = np.zeros((horizon, rooms, horizon, rooms))
    power = np.diag(b)
    for lag in range(horizon):
        for j in range(horizon - lag):
            gain[j + lag, :, j, :] = power
        power = a @ power
    return gain


class _ClosedLoop:
    """Consecutive MPC problems along the closed loop of a random building.

    :meth:`problem` first applies the previous plan's first duty (so the state carries over
    passes), then builds the next problem; only the solve between them is timed.
    """

    def __init__(self, rng: np.random.Generator, rooms: int, horizon: int) -> None:
        self.a, self.b, self.c_amb = random_building(rng, rooms)
        self.gain = impulse_gains(self.a, self.b, horizon)
        self.rooms, self.horizon = rooms, horizon
        self.state = rng.uniform(20.0, 22.0, rooms)
        self.ambient: np.ndarray | None = None
        self.last: Any = None

    def problem(self, step: int) -> tuple[AffinePrediction, MpcProblem]:
        if self.last is not None:
            duty = self.last.duty[0] if self.last.usable else np.zeros(self.rooms)
            self.state = self.a @ self.state + self.c_amb * self.ambient[0] + self.b * duty
        step_h = STEP_S / HOUR_S
        day_h = DAY_S / HOUR_S
        hours = (step + np.arange(self.horizon)) * step_h
        self.ambient = 2.0 + 5.0 * np.sin(2 * np.pi * (hours - 9.0) / day_h)
        offset = np.zeros((self.horizon, self.rooms))
        free = self.state.copy()
        for k in range(self.horizon):
            free = self.a @ free + self.c_amb * self.ambient[k]
            offset[k] = free
        ends = (hours + step_h) % day_h
        lower = np.where((ends >= 7.0) & (ends < 22.0), DAY_LOWER_C, NIGHT_LOWER_C)
        problem = MpcProblem(
            lower_c=np.repeat(lower[:, None], self.rooms, 1),
            upper_c=np.full((self.horizon, self.rooms), UPPER_C),
        )
        return AffinePrediction(offset, self.gain), problem


def _skips(point: ScalingPoint, settings: BenchSettings) -> None:
    if point.gain_entries > settings.osqp_max_entries:
        point.osqp.skipped = (
            f"{point.gain_entries:,} structural gain entries > cap {settings.osqp_max_entries:,}"
        )
    if point.duties > settings.cvxopt_max_variables:
        point.cvxopt.skipped = (
            f"{point.duties} duties > cap {settings.cvxopt_max_variables} (dense interior point)"
        )


def _run_osqp(point: ScalingPoint, settings: BenchSettings, weights: MpcWeights) -> tuple:
    """OSQP along the closed loop; the problems and objectives of the first pass."""
    rng = np.random.default_rng(1000 * point.rooms + point.horizon)
    loop = _ClosedLoop(rng, point.rooms, point.horizon)
    solver = AffineMpcSolver(point.horizon, point.rooms, weights)
    problems: list[tuple[Any, Any]] = []

    def solve(case: tuple[AffinePrediction, MpcProblem]) -> Any:
        loop.last = solver.solve(*case, warm_start=True)
        return loop.last

    def prepare(step: int) -> tuple[AffinePrediction, MpcProblem]:
        case = loop.problem(step)
        if len(problems) < settings.scaling_solves and not passes:
            problems.append(case)
        return case

    passes: list[Any] = []
    deadline = time.perf_counter() + settings.scaling_budget_s
    for _ in range(settings.repeat):
        passes.append(
            time_calls(
                solve, settings.scaling_solves, prepare=prepare, deadline=deadline, min_calls=2
            )
        )
    samples = [s for timing in passes for s in timing.samples_s]
    solutions = [s for timing in passes for s in timing.results]
    objectives = [s.objective if s.usable else math.nan for s in passes[0].results]
    # The first solve includes OSQP's set-up and factorisation: apart from the median.
    point.osqp.solves = len(samples)
    point.osqp.first_s = samples[0]
    point.osqp.median_s = median(samples[1:])
    point.osqp.iterations_median = median([float(s.iterations) for s in solutions[1:]])
    return problems, objectives


def scaling_case(rooms: int, horizon: int, settings: BenchSettings) -> ScalingPoint:
    """OSQP (warm, along a closed loop) and CVXOPT (the same first problems) on one size."""
    point = ScalingPoint(rooms, horizon, horizon * (horizon + 1) // 2 * rooms**2)
    _skips(point, settings)
    if point.osqp.skipped:
        return point
    weights = MpcWeights(INPUT_WEIGHT, settings.slack_weight)
    problems, objectives = _run_osqp(point, settings, weights)
    if point.cvxopt.skipped:
        return point
    timing = time_calls(
        lambda i: solve_with_cvxopt(*problems[i], weights, tolerances=CVXOPT_DEFAULT_TOLERANCES),
        min(settings.cvxopt_solves, len(problems)),
        deadline=time.perf_counter() + settings.scaling_budget_s,
        min_calls=2,
    )
    diffs = [
        relative_difference(objectives[i], reference.objective)
        for i, reference in enumerate(timing.results)
        if reference.usable and math.isfinite(objectives[i])
    ]
    point.cvxopt.solves = timing.calls
    point.cvxopt.median_s = timing.median_s
    point.objective_max_abs_rel_diff = max(abs(d) for d in diffs) if diffs else None
    return point


def run_scaling(settings: BenchSettings, log: Log) -> ScalingSection:
    cases = []
    for rooms, horizon in settings.scaling_cases:
        log.info(f"scaling: {rooms} rooms, N = {horizon} ...")
        began = time.perf_counter()
        cases.append(scaling_case(rooms, horizon, settings))
        log.info(f"  done in {time.perf_counter() - began:.1f} s")
    return ScalingSection(INPUT_WEIGHT, settings.slack_weight, cases)


__all__ = ["impulse_gains", "random_building", "run_scaling", "scaling_case"]
