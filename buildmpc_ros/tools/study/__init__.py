"""``buildmpc study``: the paper's sample-efficiency study (section "Numerical case study").

Protocol:

1. Data: a year of normal operation of the simulated apartment under the hysteresis baseline
   (occupant set points, the building's own heating/cooling switch), the shipped weather year
   (:func:`~buildmpc_ros.core.weather.default_weather`); generated with
   :func:`~buildmpc_ros.core.simulation.simulate` and cached as a dataset CSV, or given with
   ``--data``.
2. Weekly folds: week ``w`` holds the rows with ``7 d · w <= t - t_first < 7 d · (w + 1)``;
   weeks with less than half of a full week of rows (the last day of a 365-day year) are not
   used.
3. For each repetition and training size S (weeks): S weeks drawn at random (seeded by the
   study seed, the repetition and S, the same draw for every model), a model fitted on them,
   and validated on all other weeks by the mean squared error of the one-hour open-loop
   prediction (2 steps of 30 min, the mean over both steps, all valid start rows and all rooms;
   the value of :func:`~buildmpc_ros.core.models.evaluation.open_loop_mse` with ``steps=2``),
   driven by the inputs recorded in the validation data.
4. Median and 16/84 % percentiles over the repetitions, per model and size.

Every fit is stored as soon as it is done in ``CACHE_DIR/fits``, under a digest of what it
depends on (the data's content, the model settings, the draw and the seed); ``--resume`` (the
default) reuses them, so an interrupted study, or one extended with more repetitions or more
models, computes only the missing fits; as every fit is deterministic, the numbers are those
of a fresh run. ``--no-resume`` computes every fit again.

``--repetitions-cap MODEL=N`` runs an expensive model for the first N repetitions only (the
same draws as the other models' first N), to fit a study into a time budget.

Every (repetition, size, model) is one task with its own seeds; tasks run on
``dask.distributed`` (:mod:`buildmpc_ros.tools.cluster`: ``--jobs`` local worker processes or
the cluster of ``--scheduler``; one BLAS and one torch thread each), so the numbers do not
depend on where they ran. The report gives each model's measured throughput (fits per minute
per worker) and the wall time it projects for the paper's 100 repetitions on 2, 16 and 64
workers.

Modules: :mod:`.models` (the models), :mod:`.data` (data and weekly folds), :mod:`.tasks`
(the fits as units of work), :mod:`.results` (typed fits, summaries and ``study.json``),
:mod:`.claims` (the paper's claims), :mod:`.figures`, :mod:`.report` (``report.md``),
:mod:`.options` (the parser) and :mod:`.command` (the run).
"""

from buildmpc_ros.tools.study.command import handle
from buildmpc_ros.tools.study.data import training_weeks, week_index
from buildmpc_ros.tools.study.models import StudyModel, armax_variants, paper_models
from buildmpc_ros.tools.study.options import StudyOptions, add_parser
from buildmpc_ros.tools.study.tasks import task_seed

__all__ = [
    "StudyModel",
    "StudyOptions",
    "add_parser",
    "armax_variants",
    "handle",
    "paper_models",
    "task_seed",
    "training_weeks",
    "week_index",
]
