"""The benchmark's figures as typed records, each with one ``to_json()``.

The JSON of ``buildmpc bench --json`` is :meth:`BenchReport.to_json`; its keys are those of
the records below, nested as the sections are.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class FittedModel:
    """A model of the solver section: fit time, s, parameters, rows and 12-step MSE, K²."""

    fit_time_s: float
    dof: int
    train_rows: int
    mse_12_steps_c2: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, payload: dict[str, Any]) -> FittedModel:
        return cls(**{name: payload[name] for name in cls.__dataclass_fields__})


@dataclass
class SolverCase:
    """One row of the solver table: a (model, solver, R) over every timed instant.

    Times are s. ``median_s``, ``p99_s``, ``max_s``: the whole step (our solvers: the
    controller's step, features to fallback checks; references: prediction + solve);
    ``solve_median_s``: the solver's own time (``MpcSolution.solve_time_s``: QP or NLP build
    and solve); ``model_share``: median fraction of a step spent in the model's prediction;
    ``fallbacks``: steps whose command was the fallback (references: unusable plans), with
    their reasons counted; ``instants`` keeps row, pass, time, objective and status of every
    step.
    """

    family: str
    solver: str
    input_weight: float
    horizon: int
    solves: int
    usable: int
    statuses: list[Any]
    median_s: float | None
    p99_s: float | None
    max_s: float | None
    first_solve_s: float | None
    model_median_s: float | None
    model_share: float | None
    iterations_median: float | None
    instants: list[dict[str, Any]]
    solve_median_s: float | None = None
    solve_p99_s: float | None = None
    fallbacks: int = 0
    fallback_reasons: dict[str, int] = field(default_factory=dict)
    solvers_used: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class ObjectiveDifference:
    """Our solver's objective against the reference's on the instants both solved."""

    family: str
    solver: str
    reference: str
    input_weight: float
    pairs: int
    reference_objective_median: float | None
    median_abs: float | None
    largest: float | None
    smallest: float | None

    def to_json(self) -> dict[str, Any]:
        payload = asdict(self)
        payload["max"] = payload.pop("largest")
        payload["min"] = payload.pop("smallest")
        return payload


@dataclass
class WorkerMemory:
    """Memory of one worker process, MB (see the solver section's notes)."""

    family: str
    solver: str
    baseline_rss: float
    after_imports_rss: float
    after_loading_rss: float
    peak_rss: float
    solve_increment_rss: float
    solve_traced_peak: float
    heavy_modules: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class SolverSection:
    models: dict[str, FittedModel]
    warmup_row: int
    rows: list[int]
    cases: list[SolverCase]
    objective_differences: list[ObjectiveDifference]
    memory_mb: list[WorkerMemory]
    message_median_s: dict[str, float | None] = field(default_factory=dict)
    wall_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "models": {family: m.to_json() for family, m in self.models.items()},
            "instants": {"warmup_row": self.warmup_row, "rows": list(self.rows)},
            "cases": [c.to_json() for c in self.cases],
            "objective_differences": [d.to_json() for d in self.objective_differences],
            "memory_mb": [m.to_json() for m in self.memory_mb],
            "message_median_s": dict(self.message_median_s),
            "wall_s": self.wall_s,
        }


@dataclass
class ScalingSolver:
    """One solver on one scaling case; ``solves`` is None when it did not run."""

    skipped: str | None = None
    solves: int | None = None
    first_s: float | None = None
    median_s: float | None = None
    iterations_median: float | None = None

    def to_json(self) -> dict[str, Any]:
        if self.solves is None:
            return {"skipped": self.skipped}
        return {
            "skipped": self.skipped,
            "solves": self.solves,
            "first_s": self.first_s,
            "median_s": self.median_s,
            "iterations_median": self.iterations_median,
        }


@dataclass
class ScalingPoint:
    """Solve times of one (rooms, horizon) case: the controller's solver against CVXOPT.

    ``form`` is the QP form the solver chose ("condensed" or "sparse"), ``solver`` the
    solvers that returned the plans.
    """

    rooms: int
    horizon: int
    form: str = ""
    solver: str = ""
    mpc: ScalingSolver = field(default_factory=ScalingSolver)
    cvxopt: ScalingSolver = field(default_factory=ScalingSolver)
    objective_max_abs_rel_diff: float | None = None

    @property
    def duties(self) -> int:
        return self.horizon * self.rooms

    def to_json(self) -> dict[str, Any]:
        payload: dict[str, Any] = {
            "rooms": self.rooms,
            "horizon": self.horizon,
            "duties": self.duties,
            "form": self.form,
            "solver": self.solver,
            "mpc": self.mpc.to_json(),
            "cvxopt": self.cvxopt.to_json(),
        }
        if self.cvxopt.solves is not None:
            payload["objective_max_abs_rel_diff"] = self.objective_max_abs_rel_diff
        return payload


@dataclass
class ScalingSection:
    input_weight: float
    slack_weight: float
    cases: list[ScalingPoint]
    slope: float | None = None
    sparse_slope: float | None = None
    figure: str | None = None
    wall_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "input_weight": self.input_weight,
            "slack_weight": self.slack_weight,
            "cases": [c.to_json() for c in self.cases],
            "slope": self.slope,
            "sparse_slope": self.sparse_slope,
            "figure": self.figure,
            "wall_s": self.wall_s,
        }


@dataclass
class LoopRun:
    """One closed-loop run: wall time, s (median of the passes), sim-time speed-up, and the
    wall time of a year extrapolated from it. ``lost_commands`` (ROS runs) and ``fallbacks``
    with ``solve_median_s`` (the core MPC run) are None where they do not apply;
    ``peak_rss_mb``: each node process's peak resident set size (one process per node)."""

    name: str
    via: str
    days: float
    wall_s: float
    walls_s: list[float]
    speedup: float
    year_wall_s: float
    meets_year_target: bool
    lost_commands: int | None = None
    fallbacks: int | None = None
    solve_median_s: float | None = None
    peak_rss_mb: dict[str, float | None] | None = None

    def to_json(self) -> dict[str, Any]:
        payload = asdict(self)
        for key in ("lost_commands", "fallbacks", "peak_rss_mb"):
            if payload[key] is None:
                del payload[key]
        if self.fallbacks is None:
            del payload["solve_median_s"]
        return payload


@dataclass
class LoopSection:
    start: str
    year_target_s: float
    runs: list[LoopRun]
    wall_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "start": self.start,
            "year_target_s": self.year_target_s,
            "runs": [r.to_json() for r in self.runs],
            "wall_s": self.wall_s,
        }


@dataclass
class BagWrite:
    """Writing the benchmark bag: counts, wall s, rates, sizes (MB) and resident memory."""

    messages: int
    topics: int
    sim_days: float
    wall_s: float
    messages_per_s: float
    payload_mb: float
    payload_mb_per_s: float
    file_mb: float
    file_mb_per_s: float
    make_message_us: float
    rss_before_mb: float | None
    rss_first_sample_mb: float | None
    rss_max_mb: float | None
    rss_after_mb: float | None
    rss_samples: list[tuple[int, float | None]]

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class BagRead:
    messages: int
    wall_s: float
    messages_per_s: float
    payload_mb_per_s: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class BagReplay:
    """One replay variant: what the player published and the subscriber received."""

    subscriber_history: str
    own_executor: bool
    finished: bool
    bag_seconds: float
    published: int
    received: int
    lost: int
    played_s: float
    wall_s: float
    published_per_s: float | None
    messages_per_s: float | None
    limit_messages: int
    limit_s: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class BagSection:
    bag: str
    kept: bool
    write: BagWrite
    read: BagRead
    replay: list[BagReplay]
    wall_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "bag": self.bag,
            "kept": self.kept,
            "write": self.write.to_json(),
            "read": self.read.to_json(),
            "replay": [r.to_json() for r in self.replay],
            "wall_s": self.wall_s,
        }


Section = SolverSection | ScalingSection | LoopSection | BagSection


@dataclass
class FamilyFigures:
    """The committed figures of one model family (times in s, memory in MB).

    ``solve_median_s``: the solver's own time; ``step_median_s``: the controller's whole step
    plus building its two messages (``message_median_s``, timed in the parent process);
    ``reference_median_s``: the reference solver's own time on the same problems (written as
    ``cvxopt_median_s`` or ``cobyla_median_s``); ``fallbacks`` over ``instants`` controller
    steps (all R); ``rss_mb``: peak RSS of the family's controller worker.
    """

    family: str
    solve_median_s: float | None
    step_median_s: float | None
    message_median_s: float | None
    reference: str
    reference_median_s: float | None
    fallbacks: int
    instants: int
    rss_mb: float | None
    objective_max_abs_rel_diff: float | None
    by_input_weight: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "solve_median_s": self.solve_median_s,
            "step_median_s": self.step_median_s,
            "message_median_s": self.message_median_s,
            f"{self.reference}_median_s": self.reference_median_s,
            "fallbacks": self.fallbacks,
            "instants": self.instants,
            "rss_mb": self.rss_mb,
            "objective_max_abs_rel_diff": self.objective_max_abs_rel_diff,
            "by_input_weight": self.by_input_weight,
        }


@dataclass
class Figures:
    """``figures.json``: the headline figures of one run (see the issue's list).

    ``scaling`` holds ``{rooms, horizon, median_s}`` per case; ``loop`` the wall time of one
    simulated year with MPC-ARMAX through the graph in one process, with one process per
    node, and in the core loop (each extrapolated from its shorter run, s).
    """

    date: str
    command: str
    load_average: list[float]
    families: dict[str, FamilyFigures]
    scaling: list[dict[str, Any]]
    scaling_slope: float | None
    loop: dict[str, float | None]
    mpc_node_peak_rss_mb: float | None = None
    block: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        payload: dict[str, Any] = {
            "date": self.date,
            "command": self.command,
            "load_average": self.load_average,
        }
        payload.update({family: f.to_json() for family, f in self.families.items()})
        payload["rss_mb"] = {family: f.rss_mb for family, f in self.families.items()}
        payload["scaling"] = self.scaling
        payload["scaling_slope"] = self.scaling_slope
        payload["loop"] = self.loop
        payload["mpc_node_peak_rss_mb"] = self.mpc_node_peak_rss_mb
        if self.block is not None:
            payload["block"] = self.block
        return payload


@dataclass
class BenchReport:
    """Everything one ``buildmpc bench`` run measured, and on what."""

    machine: dict[str, Any]
    command: str
    settings: dict[str, Any]
    sections: dict[str, Section] = field(default_factory=dict)
    prepare_s: float | None = None
    wall_s: float | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "machine": self.machine,
            "command": self.command,
            "settings": self.settings,
            "sections": {name: s.to_json() for name, s in self.sections.items()},
            "prepare_s": self.prepare_s,
            "wall_s": self.wall_s,
        }


__all__ = [
    "BagRead",
    "BagReplay",
    "BagSection",
    "BagWrite",
    "BenchReport",
    "FamilyFigures",
    "Figures",
    "FittedModel",
    "LoopRun",
    "LoopSection",
    "ObjectiveDifference",
    "ScalingPoint",
    "ScalingSection",
    "ScalingSolver",
    "Section",
    "SolverCase",
    "SolverSection",
    "WorkerMemory",
]
