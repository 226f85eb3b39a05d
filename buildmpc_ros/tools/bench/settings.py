"""Sizes and constants of ``buildmpc bench``: the two presets and the paper's figures.

Only the standard library and :mod:`buildmpc_ros.core.units` here: the solver worker imports
this module before it measures its baseline memory.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from buildmpc_ros.core.units import DAY_S, MINUTE_S

SECTIONS = ("solvers", "scaling", "loop", "bags")
#: Sections run only when named in ``--only`` (a whole-building run takes a quarter of an hour).
OPTIONAL_SECTIONS = ("block",)
FAMILIES = ("armax", "rf", "picnn", "ficnn")
AFFINE_FAMILIES = ("armax", "rf")
#: Solver pairs per family: (ours, the paper's reference). "mpc": the controller's QP solver
#: (:class:`~buildmpc_ros.core.mpc.solvers.MpcQpSolver`); "ccp": its convex-concave procedure.
SOLVER_PAIRS = {"affine": ("mpc", "cvxopt"), "convex": ("ccp", "cobyla")}
#: Our solver of each kind, and the reference's.
OURS = ("mpc", "ccp")
#: The paper's Table "Computational resources" (i7-7500U, N = 6 h, R = 0, λ = 100):
#: solve time, s, and memory, MB. FICNN: "similar results" to PICNN, no figures.
PAPER_FIGURES = {"armax": (0.2, 36.0), "rf": (1.5, 68.0), "picnn": (3.0, 158.0)}
#: CVXOPT's own default tolerances (what the paper ran), not the tests' tight reference ones.
CVXOPT_DEFAULT_TOLERANCES = {"abstol": 1e-7, "reltol": 1e-6, "feastol": 1e-7, "maxiters": 100}
#: Horizon of the affine cases (ARMAX, RF), steps: 6 h at 30 min as in the paper's table.
AFFINE_HORIZON = 12
#: Steps of the open-loop prediction error reported beside each fitted model.
MSE_STEPS = 12
#: Target of the issue: a year of closed loop in under ten minutes of wall time.
YEAR_TARGET_S = 600.0
#: Objective differences are relative to max(|reference|, OBJECTIVE_FLOOR): the cost of one
#: kelvin-step of comfort violation is λ = 100, so a floor of 1 keeps plans that cost
#: (almost) nothing from turning round-off into large relative figures.
OBJECTIVE_FLOOR = 1.0
DEFAULT_WORK_DIR = Path("results") / "tmp" / "bench"
#: Raw 1-minute topics per minute: 3 room temperatures, heat meter, valve states, weather,
#: valve command.
MESSAGES_PER_MINUTE = 7
MINUTES_PER_DAY = round(DAY_S / MINUTE_S)


def relative_difference(ours: float, reference: float) -> float:
    """``(ours - reference) / max(|reference|, OBJECTIVE_FLOOR)``; negative: ours is cheaper."""
    return (ours - reference) / max(abs(reference), OBJECTIVE_FLOOR)


@dataclass(frozen=True)
class BenchSettings:
    """Sizes of every benchmark; :meth:`full` and :meth:`quick_preset` are the two presets.

    Attributes
    ----------
    quick : bool
    repeat : int
        Passes over each timed measurement (solver instants, scaling sequences, loop runs,
        bag reads); statistics pool all passes.
    families : tuple of str
        Model families of the solver section.
    train_start, eval_start : str
        ISO dates (UTC) of the simulated training and evaluation periods.
    train_days, eval_days : float
        Their lengths, days.
    instants : int
        Consecutive control instants of the affine models (ARMAX, RF): every one is a timed
        controller step and counts towards the fallbacks.
    reference_instants : int
        The first of those also solved by CVXOPT (tight tolerances).
    convex_instants, cobyla_instants : int
        The first instants of those solved by the convex-concave procedure and by COBYLA.
    input_weights : tuple of float
        R of the cases (λ is ``slack_weight``); COBYLA runs ``cobyla_input_weights`` only.
    convex_horizon : int
        Horizon of the ICNN cases (12 steps = 6 h; the quick preset shortens it).
    cobyla_max_iter : int
        COBYLA's budget of model evaluations.
    traced_cobyla_iter : int
        Its budget in the tracemalloc run: its arrays are allocated in the first iterations,
        while tracing slows its pure-Python iterations down many times.
    hyperparameters : dict family -> dict
        Keyword arguments of the model classes.
    scaling_cases : tuple of (rooms, horizon)
    scaling_solves, cvxopt_solves : int
        Random problems per scaling case for the controller's solver and (the first of them)
        CVXOPT.
    scaling_budget_s : float
        Wall time after which a scaling case stops adding solves (at least two are made).
    cvxopt_max_variables : int
        Size cap of CVXOPT in the scaling cases: duties N R of its dense formulation.
    loop_days, mpc_days : float
        Sim days of the hysteresis loop and of the MPC-ARMAX loop (one process, and core).
    process_days : float
        Sim days of the MPC-ARMAX loop with one process per node (``buildmpc soak``'s way).
    bag_days : float
        Sim days of the benchmark bag (365: a year).
    replay_messages : int
        Replay slice: stop after this many messages ...
    replay_timeout_s : float
        ... or this much wall time.
    block_floors, block_units : int
        Shape of the block section's building (floors x units of the apartment).
    block_train_start, block_train_days : str, float
        Its baseline data set (core loop, hysteresis law) for ARMAX.
    block_mpc_start, block_mpc_days : str, float
        Its MPC-ARMAX run through the ROS graph.
    """

    quick: bool = False
    repeat: int = 1
    families: tuple[str, ...] = FAMILIES
    train_start: str = "2024-11-10"
    train_days: float = 56.0
    eval_start: str = "2025-01-20"
    eval_days: float = 23.0
    instants: int = 1000
    reference_instants: int = 200
    convex_instants: int = 6
    cobyla_instants: int = 1
    input_weights: tuple[float, ...] = (0.0, 1.0)
    cobyla_input_weights: tuple[float, ...] = (0.0, 1.0)
    slack_weight: float = 100.0
    convex_horizon: int = 12
    cobyla_max_iter: int = 20_000
    traced_cobyla_iter: int = 50
    hyperparameters: dict[str, dict[str, Any]] = field(
        default_factory=lambda: {
            "armax": {},
            "rf": {"n_jobs": -1},
            "picnn": {},
            "ficnn": {},
        }
    )
    scaling_cases: tuple[tuple[int, int], ...] = tuple(
        (rooms, horizon) for rooms in (3, 10, 30, 100, 300, 1000) for horizon in (12, 24, 48)
    )
    scaling_solves: int = 10
    cvxopt_solves: int = 2
    scaling_budget_s: float = 10.0
    cvxopt_max_variables: int = 150
    # Two days of each loop, extrapolated to a year: on a loaded 2-core machine 14 days of the
    # hysteresis loop through ROS alone took a quarter of an hour.
    loop_days: float = 2.0
    mpc_days: float = 2.0
    process_days: float = 1.5
    bag_days: float = 365.0
    replay_messages: int = 100_000
    replay_timeout_s: float = 30.0
    block_floors: int = 4
    block_units: int = 8
    block_train_start: str = "2024-12-20"
    block_train_days: float = 21.0
    block_mpc_start: str = "2025-01-10"
    block_mpc_days: float = 2.0

    @classmethod
    def full(cls, repeat: int = 1) -> BenchSettings:
        return cls(repeat=repeat)

    @classmethod
    def quick_preset(cls, repeat: int = 1) -> BenchSettings:
        small_net = {"hidden": (8,), "epochs": 5, "patience": 5}
        return cls(
            quick=True,
            repeat=repeat,
            families=("armax", "rf", "picnn"),
            train_days=3.0,
            eval_days=1.0,
            instants=6,
            reference_instants=6,
            convex_instants=2,
            cobyla_instants=1,
            convex_horizon=4,
            cobyla_input_weights=(0.0,),
            cobyla_max_iter=3000,
            traced_cobyla_iter=20,
            hyperparameters={
                "armax": {},
                "rf": {"n_trees": 8, "min_samples_leaf": 20},
                "picnn": dict(small_net),
                "ficnn": dict(small_net),
            },
            scaling_cases=((3, 12), (12, 12)),
            scaling_solves=4,
            cvxopt_solves=2,
            cvxopt_max_variables=40,
            scaling_budget_s=5.0,
            loop_days=0.25,
            mpc_days=0.25,
            process_days=0.25,
            bag_days=20_000 / MESSAGES_PER_MINUTE / MINUTES_PER_DAY,
            replay_messages=2000,
            replay_timeout_s=10.0,
            block_floors=2,
            block_units=2,
            block_train_days=3.0,
            block_mpc_days=0.25,
        )

    def to_json(self) -> dict[str, Any]:
        """The settings as plain JSON types (tuples as lists)."""
        return json.loads(json.dumps(asdict(self)))


__all__ = [
    "AFFINE_FAMILIES",
    "AFFINE_HORIZON",
    "CVXOPT_DEFAULT_TOLERANCES",
    "DEFAULT_WORK_DIR",
    "FAMILIES",
    "MESSAGES_PER_MINUTE",
    "MINUTES_PER_DAY",
    "MSE_STEPS",
    "OBJECTIVE_FLOOR",
    "OPTIONAL_SECTIONS",
    "OURS",
    "PAPER_FIGURES",
    "SECTIONS",
    "SOLVER_PAIRS",
    "YEAR_TARGET_S",
    "BenchSettings",
    "relative_difference",
]
