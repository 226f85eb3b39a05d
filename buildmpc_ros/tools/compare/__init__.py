"""``buildmpc compare``: the closed-loop comparison of the controllers, as in the paper.

What it does (paper, sections "Example closed-loop experiments" and "Energy consumption"):

1. a training set from normal operation: the building under its hysteresis baseline for a year
   of sim time (cached as a data set CSV, keyed by its parameters), held out from the
   evaluation: the days of the typical year of each evaluation period, with a margin of
   ``HOLDOUT_MARGIN_DAYS`` before and after, are cut out of the training year
   (:mod:`.holdout`), and each remaining chunk starts after ``WARMUP_DAYS`` of warm-up whose
   rows are dropped; or, with ``--train-weather``, a year of another weather file of the same
   site;
2. the models of the paper, trained on it: ARMAX (δ = 3, τ = 9, actuator energy, NNLS), the
   random forest with linear leaves (200 trees, 200 samples per leaf, one forest per horizon
   step up to the MPC horizon), PICNN and FICNN (their defaults); cached as model files;
3. closed-loop runs of every controller for a heating and a cooling period: the two hysteresis
   baselines (occupant set point, comfort-schedule set point), MPC with each model, and the
   oracle MPC (the plant's own linearised model, perfect forecast), in parallel processes;
4. KPIs per controller and period (energy as the meters see it and as truly delivered,
   savings against each baseline, comfort violation, solve times, fallbacks, distance to the
   oracle), the HDSD/CDSD regressions of daily energy, and figures like the paper's;
5. ``report.md``, ``results.json``, ``summary.csv`` and PNG figures in the output folder.

Seeds: the training run uses ``--seed``; every evaluation run uses ``--seed + 1`` (the same
sensor and meter noise stream for every controller, another one than in training).

Cache (``--cache``, default ``results/tmp/compare``, not committed): the training set
(``datasets/``), the model files (``models/``) and a record of every closed-loop run
(``runs/``: its data set CSV and a JSON of the rest), each keyed by a digest of what it
depends on, the package's source code among it (:func:`buildmpc_ros.tools.common.code_digest`).
Training sets are reused whenever their key matches; models and run records with ``--resume``
(the default; an interrupted comparison runs only what is missing), and ``--no-resume`` runs
everything again. Fits and runs are units of work on ``dask.distributed``
(:mod:`buildmpc_ros.tools.cluster`: ``--jobs`` local workers or ``--scheduler ADDRESS``; the
workers write the models and records, so a remote cluster needs the cache folder shared).
Nothing read from the cache can execute code.

Modules: :mod:`.options` (what runs, the paper's settings), :mod:`.cache` (keys, training set,
run records), :mod:`.runs` (model fits and closed-loop runs as units of work),
:mod:`.summary` (typed run summaries and their comparisons), :mod:`.analysis` (HDSD/CDSD
regressions), :mod:`.figures`, :mod:`.tables` (Markdown tables, ``summary.csv``), :mod:`.report`
(``report.md``), :mod:`.command` (the whole comparison and its
command line).
"""

from buildmpc_ros.tools.compare.analysis import (
    DailySamples,
    DegreeDayAnalysis,
    RegressionLine,
    daily_samples,
    degree_day_analysis,
)
from buildmpc_ros.tools.compare.cache import (
    RunOutput,
    TrainingSet,
    concatenate,
    load_run,
    mode_counts,
    run_key,
    save_run,
    training_dataset,
    training_key,
)
from buildmpc_ros.tools.compare.command import (
    CompareResult,
    add_parser,
    compare,
    handle,
    options_from_args,
)
from buildmpc_ros.tools.compare.figures import representative_window
from buildmpc_ros.tools.compare.holdout import held_out_chunks, weather_hours
from buildmpc_ros.tools.compare.options import (
    BASELINE_YEAR,
    BASELINES,
    CONTROLLERS,
    DEFAULTS,
    DEGREE_DAY_BASE_C,
    HOLDOUT_MARGIN_DAYS,
    MODEL_FAMILIES,
    NOTES_MARKER,
    PERIOD_MODES,
    PERIODS,
    QUICK_CONTROLLERS,
    SAVINGS_AT_DSD,
    WARMUP_DAYS,
    CompareOptions,
    model_hyperparameters,
    mpc_settings,
)
from buildmpc_ros.tools.compare.report import command_line, write_report
from buildmpc_ros.tools.compare.runs import (
    ModelFit,
    RunTask,
    TrainTask,
    build_controller,
    run_task,
    train_models,
    train_task,
)
from buildmpc_ros.tools.compare.summary import (
    ControlSteps,
    OracleGap,
    RunSummary,
    SolveTimes,
    ViolationSides,
    add_comparisons,
    run_summary,
    violation_sides_kh,
)
from buildmpc_ros.tools.compare.tables import write_csv

__all__ = [
    "BASELINES",
    "BASELINE_YEAR",
    "CONTROLLERS",
    "DEFAULTS",
    "DEGREE_DAY_BASE_C",
    "MODEL_FAMILIES",
    "NOTES_MARKER",
    "PERIODS",
    "PERIOD_MODES",
    "QUICK_CONTROLLERS",
    "SAVINGS_AT_DSD",
    "CompareOptions",
    "CompareResult",
    "ControlSteps",
    "DailySamples",
    "DegreeDayAnalysis",
    "ModelFit",
    "OracleGap",
    "RegressionLine",
    "RunOutput",
    "RunSummary",
    "RunTask",
    "SolveTimes",
    "TrainTask",
    "TrainingSet",
    "ViolationSides",
    "add_comparisons",
    "add_parser",
    "build_controller",
    "command_line",
    "compare",
    "concatenate",
    "daily_samples",
    "degree_day_analysis",
    "handle",
    "load_run",
    "mode_counts",
    "model_hyperparameters",
    "mpc_settings",
    "options_from_args",
    "representative_window",
    "run_key",
    "run_summary",
    "run_task",
    "save_run",
    "train_models",
    "train_task",
    "training_dataset",
    "training_key",
    "HOLDOUT_MARGIN_DAYS",
    "WARMUP_DAYS",
    "held_out_chunks",
    "weather_hours",
    "violation_sides_kh",
    "write_csv",
    "write_report",
]
