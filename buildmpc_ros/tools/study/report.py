"""The study's ``report.md``: command, data, protocol, models, result tables, claims, files."""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from buildmpc_ros.core.units import HOUR_S, MINUTE_S
from buildmpc_ros.tools.common import markdown_table
from buildmpc_ros.tools.study.claims import paper_comparison
from buildmpc_ros.tools.study.data import MIN_WEEK_FRACTION, DataDescription, DataSource
from buildmpc_ros.tools.study.models import StudyModel
from buildmpc_ros.tools.study.options import PAPER_REPETITIONS, StudyOptions, unique_models
from buildmpc_ros.tools.study.results import (
    PERCENTILES,
    FitRecord,
    SizeSummary,
    StudyTiming,
    Throughput,
    find_summary,
)
from buildmpc_ros.tools.train import HOUR_STEPS


def summary_table(
    summary: Sequence[SizeSummary], models: Sequence[StudyModel], sizes: Sequence[int]
) -> str:
    """Models in rows, training sizes in columns, cells ``median [p16, p84]`` in °C²."""
    header = "| model | " + " | ".join(f"{s} wk" for s in sizes) + " |"
    lines = [header, "|---|" + "---:|" * len(sizes)]
    for model in models:
        cells = []
        for size in sizes:
            entry = find_summary(summary, model.name, size)
            if entry is None or not math.isfinite(entry.median_mse_c2):
                cells.append("n/a")
                continue
            cell = f"{entry.median_mse_c2:.4f} [{entry.p16_mse_c2:.4f}, {entry.p84_mse_c2:.4f}]"
            if entry.failed:
                cell += f" ({entry.failed} failed)"
            cells.append(cell)
        lines.append(f"| {model.label} (`{model.name}`) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def report_markdown(
    options: StudyOptions,
    source: DataSource,
    description: DataDescription,
    families: list[StudyModel],
    variants: list[StudyModel],
    fits: Sequence[FitRecord],
    summary: Sequence[SizeSummary],
    timing: StudyTiming,
    speeds: Sequence[Throughput] = (),
) -> str:
    """The whole report; ``families`` and ``variants`` are the models of the two figures."""
    models = unique_models(families, variants)
    lines = [
        "# Sample efficiency: 1-hour open-loop prediction error versus training weeks",
        "",
        "Produced by",
        "",
        "```",
        options.command(),
        "```",
        "",
        _timing_text(options, source, timing),
        "",
        *_data_section(source, description),
        *_protocol_section(options, description, models),
        *_models_section(models, options.sizes, fits),
        *_results_section(summary, families, variants, options.sizes, fits),
        "## Compared with the paper's claims",
        "",
    ]
    lines += paper_comparison(summary, options.sizes) or [
        "- No claim of the paper is testable with the models run."
    ]
    lines += _throughput_section(speeds, options.sizes)
    if options.notes is not None:
        lines += ["", "## Notes", "", options.notes.read_text(encoding="utf-8").strip()]
    lines += [
        "",
        "## Files",
        "",
        f"- `summary.csv`: median, p{PERCENTILES[0]:g}, p{PERCENTILES[-1]:g} per model and "
        "size (and the median error at the end of the hour).",
        "- `fits.csv`: one row per fit: training weeks, seed, validation MSE (overall, at the end "
        "of the hour, per room), fitted parameters, fit time.",
        "- `study.json`: the command, data, models and summary.",
        "",
    ]
    return "\n".join(lines)


def _data_section(source: DataSource, description: DataDescription) -> list[str]:
    lines = ["## Data", ""]
    rooms = ", ".join(description.rooms)
    if source.kind == "simulated":
        lines += [
            f"- Simulated {source.building}, rooms {rooms}, under the "
            f"{source.controller}: {source.days:g} days from {source.start} (UTC), "
            f"noise seed {source.seed}.",
            (
                f"- Weather: the shipped typical year `{source.weather}` (PVGIS, 45°N 8°E; "
                "hourly ambient temperature and global horizontal irradiance)."
                if source.weather_sha256 is None
                else f"- Weather: the file `{source.weather}` (`--weather`, SHA-256 "
                f"{source.weather_sha256[:12]}…), whose site the building took."
            ),
        ]
    else:
        lines.append(f"- Dataset file `{source.file}`, rooms {rooms}.")
    partial = "half a week" if MIN_WEEK_FRACTION == 0.5 else f"{MIN_WEEK_FRACTION:g} of a week"
    lines += [
        f"- {description.rows} rows of {description.step_s / MINUTE_S:g} min from "
        f"{description.first_row} to {description.last_row}; {description.heating_rows} rows "
        f"in heating mode, {description.cooling_rows} in cooling mode.",
        f"- {description.weeks} weekly folds ({description.rows_used} rows); rows of a last, "
        f"partial week (less than {partial}) are not used.",
        "",
    ]
    return lines


def _protocol_section(
    options: StudyOptions, description: DataDescription, models: Sequence[StudyModel]
) -> list[str]:
    repetitions = repetition_text(options, models)
    step_min = HOUR_S / HOUR_STEPS / MINUTE_S
    return [
        "## Protocol",
        "",
        f"- {repetitions}; in each, for every training "
        f"size S in {', '.join(str(s) for s in options.sizes)} weeks, S weeks are drawn at random "
        "(the same draw for all models) for training, and all other weeks are the validation set.",
        "- Validation error: mean squared error of the open-loop prediction over 1 hour "
        f"({HOUR_STEPS} steps of {step_min:g} min; the mean over both steps), from every row of "
        "the validation weeks that has the model's lags and both steps inside the validation "
        f"data, over all {len(description.rooms)} rooms, driven by the inputs recorded in the "
        "data (estimated energies, or valve duties) and the measured weather "
        f"(`open_loop_mse(model, data, steps={HOUR_STEPS})`). `fits.csv` also has the error at "
        "the end of the hour and per room.",
        f"- Shown: median and {PERCENTILES[0]:g} % / {PERCENTILES[-1]:g} % percentiles over the "
        "repetitions (linear interpolation between the sorted values).",
        f"- The paper ran {PAPER_REPETITIONS} repetitions; this run has {repetitions}; "
        f"`--repetitions {PAPER_REPETITIONS}` without `--repetitions-cap` runs the paper's "
        "number.",
        "",
        "Models:",
        "",
    ]


def _models_section(
    models: Sequence[StudyModel], sizes: Sequence[int], fits: Sequence[FitRecord]
) -> list[str]:
    lines = []
    for model in models:
        settings = model.plain_hyperparameters()
        params = ", ".join(f"{k}={v}" for k, v in settings.items())
        defaults = ", ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in class_defaults(model.family).items()
            if k not in settings and k != "seed"
        )
        lines.append(
            f"- `{model.name}`: {model.label}; {model.family} with {params}"
            + (f" (core defaults: {defaults})" if defaults else "")
            + "."
        )
    dof = _dof_by_model(fits)
    if dof:
        lines += ["", "Fitted parameters (median over the fits, all rooms together):", ""]
        lines.append("| model | " + " | ".join(f"{s} wk" for s in sizes) + " |")
        lines.append("|---|" + "---:|" * len(sizes))
        for model in models:
            cells = [str(dof.get((model.name, s), "n/a")) for s in sizes]
            lines.append(f"| {model.name} | " + " | ".join(cells) + " |")
    return lines


def _results_section(
    summary: Sequence[SizeSummary],
    families: Sequence[StudyModel],
    variants: Sequence[StudyModel],
    sizes: Sequence[int],
    fits: Sequence[FitRecord],
) -> list[str]:
    lines = ["", "## Results", "", "MSE of the 1-hour prediction, °C²: median [p16, p84].", ""]
    if families:
        lines += [
            "Model families (figure `families.png`):",
            "",
            summary_table(summary, families, sizes),
            "",
            "![families](families.png)",
            "",
        ]
    if variants:
        lines += [
            "ARMAX inputs and constraints (figure `armax_variants.png`):",
            "",
            summary_table(summary, variants, sizes),
            "",
            "![ARMAX variants](armax_variants.png)",
            "",
        ]
    warned = [f for f in fits if f.warnings]
    if warned:
        names = sorted({f.model for f in warned})
        lines += [
            f"{len(warned)} fits raised warnings ({', '.join(names)}; see `fits.csv`), e.g.: "
            f"{warned[0].warnings}",
            "",
        ]
    failures = [f for f in fits if f.failed]
    if failures:
        lines += [f"{len(failures)} fits failed (see `fits.csv`), e.g.: {failures[0].error}", ""]
    times = _fit_times(fits)
    if times:
        lines += [
            "Median fit time per model, s: "
            + ", ".join(f"{name} {value:.2f}" for name, value in times.items())
            + ".",
            "",
        ]
    return lines


def class_defaults(family: str) -> dict[str, Any]:
    """Keyword defaults of the model class of ``family`` (what a study does not set)."""
    from buildmpc_ros.core.models.files import model_class

    signature = inspect.signature(model_class(family).__init__)
    return {
        name: (list(p.default) if isinstance(p.default, tuple) else p.default)
        for name, p in signature.parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
        and p.default is not inspect.Parameter.empty
        and name not in ("kind", "keep_forests")
    }


def _timing_text(options: StudyOptions, source: DataSource, timing: StudyTiming) -> str:
    loading = "simulating" if source.cached is False else "loading"
    if timing.fits_run == timing.fits:
        return (
            f"Wall time: {timing.wall_s / MINUTE_S:.1f} min for {timing.fits} fits on "
            f"{options.engine.describe()}, including {loading} the data."
        )
    return (
        f"Wall time: {timing.wall_total_s / MINUTE_S:.1f} min in total for {timing.fits} fits "
        f"on {options.engine.describe()}; the last invocation (`--resume`) ran "
        f"{timing.fits_run} of them in {timing.wall_s / MINUTE_S:.1f} min and reused the rest."
    )


def _throughput_section(speeds: Sequence[Throughput], sizes: Sequence[int]) -> list[str]:
    """The measured fits per minute per worker and the projected wall time of the paper's
    repetitions."""
    if not speeds:
        return []
    workers = sorted(speeds[0].projected_wall_s)
    headers = ["Model", "Fits", "Mean fit wall (s)", "Mean fit CPU (s)", "Fits / min / worker"]
    headers += [f"{speeds[0].repetitions} rep. on {n} workers (min)" for n in workers]
    rows = [
        [
            "all models" if s.model == "all" else f"`{s.model}`",
            s.fits,
            s.mean_fit_wall_s,
            s.mean_fit_cpu_s,
            s.fits_per_min_per_worker,
            *(s.projected_wall_s[n] / MINUTE_S for n in workers),
        ]
        for s in speeds
    ]
    basis = "CPU" if all(s.basis == "cpu" for s in speeds) else "wall"
    sizes_text = ",".join(str(s) for s in sizes)
    return [
        "",
        "## Throughput",
        "",
        "Time of each fit (fit and validation) on the worker that ran it, over this run's fits "
        "(also those reused, timed when they were computed). Fits per minute and the "
        f"projection use the {basis} time (CPU time: a worker with a core of its own, the fair "
        "measure when other work shares the machine). The projection is for the sizes of this "
        f"run ({sizes_text} weeks): repetitions x the sum over sizes of the mean fit time, over "
        "the workers, and never less than the longest fit (a model alone on the workers; *all "
        "models*: the whole study).",
        "",
        markdown_table(headers, rows),
    ]


def repetition_text(options: StudyOptions, models: Sequence[StudyModel]) -> str:
    """ "N repetitions", with the capped models' own numbers in parentheses."""
    capped = {
        m.name: options.caps[m.name]
        for m in models
        if options.caps.get(m.name, options.repetitions) < options.repetitions
    }
    text = f"{options.repetitions} repetition{'s' if options.repetitions != 1 else ''}"
    if capped:
        text += " (" + ", ".join(f"{k} {v}" for k, v in capped.items()) + ")"
    return text


def _dof_by_model(fits: Sequence[FitRecord]) -> dict[tuple[str, int], int]:
    groups: dict[tuple[str, int], list[int]] = {}
    for f in fits:
        if not f.failed:
            groups.setdefault((f.model, f.size_weeks), []).append(int(f.dof))
    return {k: int(np.median(v)) for k, v in groups.items()}


def _fit_times(fits: Sequence[FitRecord]) -> dict[str, float]:
    groups: dict[str, list[float]] = {}
    for f in fits:
        if not f.failed:
            groups.setdefault(f.model, []).append(float(f.fit_time_s))
    return {k: float(np.median(v)) for k, v in groups.items()}
