"""What ``buildmpc compare`` runs: the controllers, periods, defaults and the paper's settings.

The numbers the report states in prose (R and λ, the oracle's closeness tolerances, the
degree-day bases, the savings' DSD points) are defined here once and quoted from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from buildmpc_ros.core.config import parse_time
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools.cluster import Engine

#: Every controller ``compare`` knows, in the order of the tables.
CONTROLLERS = ("hysteresis", "hysteresis_schedule", "armax", "rf", "picnn", "ficnn", "oracle")
#: Controllers that need a trained model (named after the model family).
MODEL_FAMILIES = ("armax", "rf", "picnn", "ficnn")
#: Model families that run on torch (one torch thread while they train or control).
TORCH_FAMILIES = ("picnn", "ficnn")
#: The references of the savings.
BASELINES = ("hysteresis", "hysteresis_schedule")
#: The controllers of ``--quick`` unless ``--controllers`` is given.
QUICK_CONTROLLERS = ("hysteresis", "hysteresis_schedule", "armax", "oracle")
PERIODS = ("heating", "cooling")
#: The training run's days (the baseline's normal operation, a year by default) in the
#: regressions: the paper's many baseline days beside the few experiment days.
BASELINE_YEAR = "training_baseline"
PERIOD_MODES = {"heating": MODE_HEATING, "cooling": MODE_COOLING}
#: Scopes of the degree-solar-day regressions: the whole unit and the room of the figures.
REGRESSION_SCOPES = ("total", "bedroom_1")
#: The room of the trajectory figures (the paper's experiments heated and cooled bedrooms).
FIGURE_ROOM = "bedroom_1"

#: Base temperatures of the degree days, °C. With the regression's constant c the fit does
#: not depend on them as long as no day of a period crosses the base (paper, footnote on
#: eq. HDD2); 18 °C is the usual base of both.
DEGREE_DAY_BASE_C = {"heating": 18.0, "cooling": 18.0}
#: A line in report.md below which hand-written notes are kept when the report is rewritten.
NOTES_MARKER = "<!-- notes: everything below this line is kept when the report is regenerated -->"
#: Degree solar days at which the regressions' savings are quoted (the paper's 5 and 15).
SAVINGS_AT_DSD = (5.0, 15.0)

#: The paper's experiments: R, the weight of the squared duty, and λ, the weight of the
#: comfort slack.
INPUT_WEIGHT = 1.0
SLACK_WEIGHT = 100.0
#: "Close to the oracle": energy within this share of the oracle's ...
ORACLE_CLOSE_ENERGY_REL = 0.10
#: ... and at most this much more comfort violation per day, K·h/day.
ORACLE_CLOSE_VIOLATION_KH_PER_DAY = 0.5

#: ``--quick``: training days per period (two baseline runs, one before each period),
#: evaluation days per period.
QUICK_TRAIN_DAYS = 4.0
QUICK_DAYS = 1.0

#: Held-out evaluation: the days of the typical year around each evaluation period (the
#: period plus this margin before and after it) are left out of the training data, days.
HOLDOUT_MARGIN_DAYS = 2.0
#: Each training chunk is simulated from this long before its first row, and those rows are
#: dropped: the plant starts warm. Not longer than the margin, so the warm-up never runs in
#: an evaluation period's weather. Days.
WARMUP_DAYS = 2.0
#: A piece of the training span shorter than this after the held-out days are cut out is
#: not simulated, days.
MIN_CHUNK_DAYS = 1.0

DEFAULTS = {
    "train_start": "2024-01-01",
    "train_days": 365.0,
    "seed": 0,
    "heating_start": "2025-01-13",
    "cooling_start": "2025-07-07",
    "days": 28.0,
    "output": Path("results/comparison"),
    "cache": Path("results/tmp/compare"),
    "jobs": 2,
}


@dataclass(frozen=True)
class CompareOptions:
    """What ``buildmpc compare`` runs.

    Attributes
    ----------
    train_start : str
        ISO date the training run starts at (ignored with ``quick``).
    train_days : float
        Sim days of the training run (with ``quick``: of each of the two short runs).
    seed : int
        Seed of the training run's noise; the evaluation runs use ``seed + 1``.
    heating_start, cooling_start : str
        ISO dates the heating and the cooling evaluation periods start at.
    days : float
        Sim days of each evaluation period.
    controllers : tuple of str
        Subset of :data:`CONTROLLERS`.
    output : Path
        Folder of the report, figures and numbers.
    cache : Path
        Folder of the cached training set and model files.
    quick : bool
        Short training (two runs of ``train_days`` ending at each period's start), small
        forest and few ICNN epochs: for tests and CI.
    jobs : int
        Local worker processes for training and closed-loop runs (1: in this process).
    progress : bool
        Show progress (a bar on a terminal, a line every 30 s elsewhere).
    reuse_runs : bool
        Take closed-loop runs from the records of an earlier, identical run (same
        configuration, period, seed, settings and model file) instead of running them again
        (``--resume``, the default). The records' keys carry a digest of the package's source,
        so a change of the code runs them again.
    scheduler : str or None
        Address of a ``dask.distributed`` scheduler to run on instead of local workers.
    worker_threads : int
        torch and BLAS threads per worker.
    weather : str
        Weather file of the evaluation runs (and of the training runs without
        ``train_weather``); empty: the packaged PVGIS year. Its site becomes the building's.
    train_weather : str
        Another weather file (of the same site) to train on: the evaluation periods' weather
        is then not in the training data, and the training span is not cut.
    """

    train_start: str = DEFAULTS["train_start"]
    train_days: float = DEFAULTS["train_days"]
    seed: int = DEFAULTS["seed"]
    heating_start: str = DEFAULTS["heating_start"]
    cooling_start: str = DEFAULTS["cooling_start"]
    days: float = DEFAULTS["days"]
    controllers: tuple[str, ...] = CONTROLLERS
    output: Path = DEFAULTS["output"]
    cache: Path = DEFAULTS["cache"]
    quick: bool = False
    jobs: int = DEFAULTS["jobs"]
    progress: bool = True
    reuse_runs: bool = False
    weather: str = ""
    train_weather: str = ""
    scheduler: str | None = None
    worker_threads: int = 1

    def __post_init__(self) -> None:
        for name in ("train_start", "heating_start", "cooling_start"):
            parse_time(getattr(self, name))  # ValueError naming the text
        for name in ("train_days", "days"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {value}")
        if not self.controllers:
            raise ValueError("--controllers must name at least one controller")
        unknown = [c for c in self.controllers if c not in CONTROLLERS]
        if unknown:
            raise ValueError(f"unknown controller {unknown[0]!r}; known: {', '.join(CONTROLLERS)}")
        if len(set(self.controllers)) != len(self.controllers):
            raise ValueError(f"--controllers names a controller twice: {self.controllers}")
        if isinstance(self.jobs, bool) or int(self.jobs) != self.jobs or self.jobs < 1:
            raise ValueError(f"--jobs must be a positive integer, got {self.jobs}")
        if self.worker_threads < 1:
            raise ValueError(f"--worker-threads must be >= 1, got {self.worker_threads}")

    @property
    def engine(self) -> Engine:
        """Where the fits and runs go (stored results are reused as ``reuse_runs`` says)."""
        return Engine(
            jobs=int(self.jobs),
            scheduler=self.scheduler,
            resume=self.reuse_runs,
            progress=self.progress,
            worker_threads=self.worker_threads,
        )

    @property
    def eval_seed(self) -> int:
        return int(self.seed) + 1

    def period_start_s(self, period: str) -> float:
        return parse_time(self.heating_start if period == "heating" else self.cooling_start)

    def training_span(self) -> list[tuple[float, float]]:
        """(start_s, days) of the training runs before the held-out days are cut out."""
        if not self.quick:
            return [(parse_time(self.train_start), float(self.train_days))]
        # Both modes must be in the training data, or a model has no actuator gain for one.
        ends = [self.period_start_s(p) - HOLDOUT_MARGIN_DAYS * DAY_S for p in PERIODS]
        return [(end - self.train_days * DAY_S, float(self.train_days)) for end in ends]

    def evaluation_spans(self) -> list[tuple[float, float]]:
        """(start_s, end_s) of each evaluation period with :data:`HOLDOUT_MARGIN_DAYS`."""
        margin = HOLDOUT_MARGIN_DAYS * DAY_S
        return [
            (self.period_start_s(p) - margin, self.period_start_s(p) + self.days * DAY_S + margin)
            for p in PERIODS
        ]

    def training_chunks(self) -> list[tuple[float, float]]:
        """(start_s, days) of the baseline runs that make the training set: the training
        span without the instants and the typical-year hours of the evaluation periods
        (with their margin); with ``train_weather``, the span as it is (other weather)."""
        from buildmpc_ros.tools.compare.holdout import held_out_chunks

        if self.train_weather:
            return self.training_span()
        return held_out_chunks(self.training_span(), self.evaluation_spans(), MIN_CHUNK_DAYS)

    @property
    def families(self) -> list[str]:
        return [c for c in self.controllers if c in MODEL_FAMILIES]


def model_hyperparameters(family: str, quick: bool, horizon_steps: int, seed: int) -> dict:
    """The paper's configuration of each model family (small versions with ``quick``)."""
    if family == "armax":
        return {"delta": 3, "tau": 9, "actuator": "energy", "fit_method": "nnls"}
    if family == "rf":
        # One forest per horizon step up to the MPC's horizon; n_jobs=1: one process each.
        size = {"n_trees": 10, "min_samples_leaf": 20} if quick else {}
        return {
            "n_trees": 200,
            "min_samples_leaf": 200,
            **size,
            "horizon_max": int(horizon_steps),
            "n_jobs": 1,
            "seed": int(seed),
        }
    if family in TORCH_FAMILIES:
        short = {"epochs": 5, "patience": 3} if quick else {}
        return {**short, "seed": int(seed)}
    raise ValueError(f"unknown model family {family!r}")


def mpc_settings() -> Any:
    """The paper's experiments: R = :data:`INPUT_WEIGHT`, λ = :data:`SLACK_WEIGHT` (horizon:
    the loop's default, 12 × 30 min)."""
    from buildmpc_ros.core.mpc.policy import MpcSettings

    return MpcSettings(input_weight=INPUT_WEIGHT, slack_weight=SLACK_WEIGHT)
