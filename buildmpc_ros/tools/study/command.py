"""``buildmpc study`` run end to end: data, tasks, summary, and the files it writes."""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from buildmpc_ros.tools.common import write_json
from buildmpc_ros.tools.study.data import (
    DataDescription,
    StudyData,
    file_data,
    generated_data,
    training_weeks,
    week_index,
)
from buildmpc_ros.tools.study.figures import plot_study
from buildmpc_ros.tools.study.models import StudyModel
from buildmpc_ros.tools.study.options import (
    PAPER_REPETITIONS,
    StudyOptions,
    study_models,
    unique_models,
)
from buildmpc_ros.tools.study.report import repetition_text, report_markdown, summary_table
from buildmpc_ros.tools.study.results import (
    FitRecord,
    SizeSummary,
    StudyResult,
    StudyTiming,
    Throughput,
    earlier_wall_s,
    summarise,
    throughput,
    write_csv,
)
from buildmpc_ros.tools.study.tasks import Task, fit_store, run_tasks, task_seed
from buildmpc_ros.tools.train import HOUR_STEPS


def handle(args: argparse.Namespace) -> int:
    options = StudyOptions.from_args(args)
    began = time.perf_counter()
    if options.data is not None:
        study_data = file_data(options.data)
    else:
        study_data = generated_data(
            options.year_start,
            options.days,
            options.seed,
            options.cache_dir,
            options.progress,
            weather_file=options.weather,
        )
    data = study_data.dataset
    week = week_index(data)
    weeks = usable_weeks(week, options.sizes)
    families, variants = study_models(options)
    models = unique_models(families, variants)
    unknown = sorted(set(options.caps) - {m.name for m in models})
    if unknown:
        raise ValueError(
            f"--repetitions-cap names models not in this study: {unknown}; "
            f"models: {[m.name for m in models]}"
        )
    tasks = study_tasks(options, models, weeks)
    engine = options.engine
    run = run_tasks(tasks, data, week, engine, fit_store(options.cache_dir))
    fits: list[FitRecord] = run.results
    summary = summarise(fits, models, options.sizes)
    speeds = throughput(
        fits, run.walls_s, models, options.sizes, PAPER_REPETITIONS, cpu_s=run.cpu_s
    )
    wall_s = time.perf_counter() - began
    ran = run.computed_count
    timing = StudyTiming(
        wall_s=wall_s,
        fits=len(tasks),
        fits_run=ran,
        wall_total_s=wall_s + (earlier_wall_s(options.output) if ran < len(tasks) else 0.0),
    )
    options.output.mkdir(parents=True, exist_ok=True)
    files = write_outputs(
        options, study_data, week, families, variants, fits, summary, timing, speeds
    )
    print(summary_table(summary, models, options.sizes))
    print(
        f"wall time  {wall_s:.0f} s for {ran} fits on {engine.describe()}"
        + (f" ({len(tasks) - ran} reused)" if ran < len(tasks) else "")
    )
    for path in files:
        print(f"wrote      {path}")
    return 0


def usable_weeks(week: np.ndarray, sizes: Sequence[int]) -> np.ndarray:
    """The usable weeks of the (K,) week index; ``ValueError`` when a training size would leave
    no validation week."""
    weeks = np.unique(week[week >= 0])
    if weeks.size < 2:
        raise ValueError(f"the data hold {weeks.size} usable week(s); the study needs at least 2")
    too_large = [s for s in sizes if s >= weeks.size]
    if too_large:
        raise ValueError(
            f"training sizes {too_large} leave no validation week: the data hold "
            f"{weeks.size} weeks, so sizes must be below {weeks.size}"
        )
    return weeks


def study_tasks(
    options: StudyOptions, models: Sequence[StudyModel], weeks: np.ndarray
) -> list[Task]:
    """Every (repetition, size, model) of the study, without the repetitions beyond a cap."""
    return [
        Task(
            model,
            size,
            repetition,
            tuple(int(w) for w in training_weeks(weeks, size, repetition, options.seed)),
            task_seed(options.seed, repetition, size, model.name),
        )
        for repetition in range(options.repetitions)
        for size in options.sizes
        for model in models
        if repetition < options.caps.get(model.name, options.repetitions)
    ]


def write_outputs(
    options: StudyOptions,
    study_data: StudyData,
    week: np.ndarray,
    families: list[StudyModel],
    variants: list[StudyModel],
    fits: Sequence[FitRecord],
    summary: Sequence[SizeSummary],
    timing: StudyTiming,
    speeds: Sequence[Throughput] = (),
) -> list[Path]:
    """Figures, the per-fit and summary CSVs, the JSON and report.md into ``options.output``."""
    out = options.output
    files = []
    figures = (
        (families, "families.png", "1-hour prediction error"),
        (variants, "armax_variants.png", "ARMAX inputs and constraints"),
    )
    for models, name, title in figures:
        if models:
            text = f"{title}, {repetition_text(options, models)}"
            files.append(plot_study(summary, models, options.sizes, out / name, text))
    files.append(write_csv(out / "fits.csv", [f.csv_row() for f in fits]))
    files.append(write_csv(out / "summary.csv", [s.csv_row() for s in summary]))
    description = DataDescription.of(study_data.dataset, week)
    models = unique_models(families, variants)
    result = StudyResult(
        command=options.command(),
        data={**study_data.source.to_json(), **description.to_json()},
        repetitions=options.repetitions,
        repetitions_per_model={
            m.name: min(options.repetitions, options.caps.get(m.name, options.repetitions))
            for m in models
        },
        sizes_weeks=list(options.sizes),
        prediction_steps=HOUR_STEPS,
        models=models,
        timing=timing,
        jobs=options.jobs,
        summary=summary,
        engine=options.engine.describe(),
        throughput=speeds,
    )
    files.append(write_json(out / "study.json", result, indent=2))
    report = out / "report.md"
    report.write_text(
        report_markdown(
            options,
            study_data.source,
            description,
            families,
            variants,
            fits,
            summary,
            timing,
            speeds,
        )
    )
    files.append(report)
    return files
