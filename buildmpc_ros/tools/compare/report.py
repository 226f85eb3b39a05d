"""``report.md`` of ``buildmpc compare``, one function per section.

The sentences of its *Reading* are generated from the
numbers, so that a rerun keeps them true, and every setting it states is quoted from the
constant the code uses.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.units import HOUR_S, MINUTE_S
from buildmpc_ros.tools.compare.analysis import DegreeDayAnalysis
from buildmpc_ros.tools.compare.cache import TrainingSet
from buildmpc_ros.tools.compare.figures import Figures
from buildmpc_ros.tools.compare.options import (
    BASELINE_YEAR,
    FIGURE_ROOM,
    INPUT_WEIGHT,
    MODEL_FAMILIES,
    NOTES_MARKER,
    ORACLE_CLOSE_ENERGY_REL,
    ORACLE_CLOSE_VIOLATION_KH_PER_DAY,
    PERIODS,
    SLACK_WEIGHT,
    TORCH_FAMILIES,
    CompareOptions,
)
from buildmpc_ros.tools.compare.runs import ModelFit
from buildmpc_ros.tools.compare.summary import RunSummary, Summaries
from buildmpc_ros.tools.compare.tables import (
    dsd_label,
    fallback_table,
    format_fixed,
    format_percent,
    kpi_table,
    oracle_table,
    regression_table,
    room_table,
)

#: Analyses of a comparison: period -> scope -> analysis.
Analyses = dict[str, dict[str, DegreeDayAnalysis]]


@dataclass
class WallTimes:
    """Wall time of each phase of a comparison, s, and how many runs came from records."""

    training_set_s: float = 0.0
    models_s: float = 0.0
    runs_s: float = 0.0
    runs_reused: int = 0
    analysis_s: float = 0.0
    total_s: float = 0.0

    def to_json(self) -> dict:
        return {
            "training_set_s": self.training_set_s,
            "models_s": self.models_s,
            "runs_s": self.runs_s,
            "runs_reused": self.runs_reused,
            "analysis_s": self.analysis_s,
            "total_s": self.total_s,
        }


@dataclass(frozen=True)
class ReportInputs:
    """Everything ``report.md`` is written from."""

    options: CompareOptions
    config: LoopConfig
    command: str
    wall: WallTimes
    training: TrainingSet
    models: dict[str, ModelFit]
    summaries: Summaries
    analyses: Analyses
    figures: Figures


def command_line(explicit: Sequence[str]) -> str:
    """The command that reproduces the run (the options that differ from the defaults)."""
    return " ".join(["buildmpc", "compare", *explicit])


# ------------------------------------------------------------------------ reading the numbers
def describe_results(
    summaries: Summaries,
    analyses: dict[str, DegreeDayAnalysis | None],
    controllers: Sequence[str],
) -> list[str]:
    """Bullets that read the numbers (generated, so a rerun keeps them true).

    ``analyses`` holds the ``total`` analysis of each period.
    """
    lines = _savings_lines(summaries, controllers)
    lines += _oracle_distance_lines(summaries, controllers)
    for period in PERIODS:
        analysis = analyses.get(period)
        if analysis:
            lines += _regression_lines(analysis, period, controllers)
    lines += _icnn_heating_lines(summaries)
    return lines


def _savings_lines(summaries: Summaries, controllers: Sequence[str]) -> list[str]:
    """Per period: the baselines' energy and violation, and each MPC's savings."""
    lines: list[str] = []
    mpcs = [c for c in controllers if c in MODEL_FAMILIES or c == "oracle"]
    for period in PERIODS:
        parts = []
        for controller in mpcs:
            s = summaries.get((controller, period))
            if s is None:
                continue
            parts.append(
                f"{controller} {format_percent(s.savings.get('hysteresis'))} vs hysteresis / "
                f"{format_percent(s.savings.get('hysteresis_schedule'))} vs "
                f"hysteresis_schedule at {format_fixed(s.violation_kh)} K·h"
            )
        base = summaries.get(("hysteresis", period))
        if not parts or base is None:
            continue
        schedule = summaries.get(("hysteresis_schedule", period))
        schedule_text = (
            f", hysteresis_schedule {format_fixed(schedule.period_energy_kwh())} kWh at "
            f"{format_fixed(schedule.violation_kh)} K·h"
            if schedule is not None
            else ""
        )
        lines.append(
            f"- **{period.capitalize()}** (baseline hysteresis "
            f"{format_fixed(base.period_energy_kwh())} kWh at "
            f"{format_fixed(base.violation_kh)} K·h"
            f"{schedule_text}); savings (positive: less energy than the baseline): "
            + "; ".join(parts)
            + "."
        )
    return lines


def is_close_to_oracle(summary: RunSummary) -> bool:
    """Within :data:`ORACLE_CLOSE_ENERGY_REL` of the oracle's energy and at most
    :data:`ORACLE_CLOSE_VIOLATION_KH_PER_DAY` more violation per day than it."""
    gap = summary.vs_oracle
    if gap is None or gap.energy_rel is None:
        return False
    per_day = gap.violation_kh / max(summary.days, 1e-9)
    return abs(gap.energy_rel) <= ORACLE_CLOSE_ENERGY_REL and (
        per_day <= ORACLE_CLOSE_VIOLATION_KH_PER_DAY
    )


def _oracle_distance_lines(summaries: Summaries, controllers: Sequence[str]) -> list[str]:
    lines: list[str] = []
    if any(("oracle", p) in summaries for p in PERIODS) and any(
        c in MODEL_FAMILIES for c in controllers
    ):
        lines.append(
            f"- Distance to the oracle ('close' means within "
            f"±{100.0 * ORACLE_CLOSE_ENERGY_REL:g} % of its energy and at most "
            f"{ORACLE_CLOSE_VIOLATION_KH_PER_DAY:g} K·h/day more comfort violation than it):"
        )
    for period in PERIODS:
        if ("oracle", period) not in summaries:
            continue
        for controller in controllers:
            s = summaries.get((controller, period))
            if s is None or controller not in MODEL_FAMILIES:
                continue
            gap = s.vs_oracle
            per_day = gap.violation_kh / max(s.days, 1e-9)
            verdict = "close to the oracle" if is_close_to_oracle(s) else "not close to the oracle"
            lines.append(
                f"  - {period}, {controller}: {verdict} (energy "
                f"{format_percent(gap.energy_rel)}, violation {gap.violation_kh:+.2f} K·h = "
                f"{per_day:+.2f} K·h/day)."
            )
    return lines


def _regression_lines(
    analysis: DegreeDayAnalysis, period: str, controllers: Sequence[str]
) -> list[str]:
    label = dsd_label(period)
    r2 = [
        (name, fit.r2)
        for name in analysis.fits
        if name != BASELINE_YEAR
        and (fit := analysis.fit_of(name)) is not None
        and fit.r2 is not None
        and math.isfinite(fit.r2)
    ]
    if not r2:
        return [f"- {period}: too few complete days for the {label} regressions."]
    weakest = min(r2, key=lambda item: item[1])
    reference = analysis.reference
    reference_fit = analysis.fit_of(reference)
    lines = [
        f"- {period} {label} regressions: R² of the controllers' full fits from "
        f"{format_fixed(weakest[1])} ({weakest[0]}) to {format_fixed(max(v for _, v in r2))} "
        f"over {analysis.fit_of(weakest[0]).n} days; the common axis takes the solar "
        f"ratio of {reference} ({reference_fit.n} days, R² "
        f"{format_fixed(reference_fit.r2)}). A few weeks of one season span a narrow range of "
        "degree days, in which daily degree days and irradiation go together, so θ_DD "
        "and θ_sol of a short run are poorly separated (even of the wrong sign) and "
        "savings at fixed degree solar days outside the observed range are "
        "extrapolations."
    ]
    own = analysis.own_days_saving
    if own:
        lines.append(
            f"  - Against the {reference} regression on each run's own days: "
            + "; ".join(f"{c} {format_percent(v)}" for c, v in own.items() if c in controllers)
            + ". The hysteresis run is the same controller as the training baseline: "
            "its value is the error of this estimate, not a saving."
        )
    year = analysis.year_saving
    if year:
        lines.append(
            f"  - Applied to every {period} day of {reference} (the paper's estimate "
            "over its whole measurement period): "
            + "; ".join(f"{c} {format_percent(v)}" for c, v in year.items() if c in controllers)
            + f" against {reference}. This extrapolates each run's line, fitted on a "
            "few days, over the whole season; the hysteresis entry (the same controller) "
            "shows how far off that can be."
        )
    return lines


def _icnn_heating_lines(summaries: Summaries) -> list[str]:
    """Why an ICNN MPC heats more than the oracle: the convexity caveat."""
    lines: list[str] = []
    for family in TORCH_FAMILIES:
        s = summaries.get((family, "heating"))
        if s is None or ("oracle", "heating") not in summaries:
            continue
        cool = summaries.get((family, "cooling"))
        cool_gap = cool.vs_oracle if cool is not None else None
        lines.append(
            f"- {family} in heating: violation {s.vs_oracle.violation_kh:+.2f} K·h and "
            f"energy {format_percent(s.vs_oracle.energy_rel)} against the oracle (cooling: "
            f"{format_fixed(cool_gap.violation_kh if cool_gap else None)} K·h, energy "
            f"{format_percent(cool_gap.energy_rel) if cool_gap else '–'}"
            "). In heating the binding lower comfort bound is a non-convex constraint for an "
            "ICNN (the convexity caveat); the solver replaces it by its tangent, a convex inner "
            "restriction, and iterates (convex-concave procedure), so a plan is feasible for "
            "the model but may heat more than the model's optimum and ends at a stationary "
            "point, not necessarily the optimum. The paper ran no ICNN heating experiments "
            "for this reason."
        )
    return lines


# ----------------------------------------------------------------------------------- report
def _held_out(options) -> str:
    from buildmpc_ros.tools.compare.holdout import held_out_text

    return held_out_text(options)


def write_report(path: Path, inputs: ReportInputs) -> Path:
    """``report.md``: command, wall time, tables, figures and a reading of the numbers.

    Notes written by hand below :data:`NOTES_MARKER` in an earlier report are kept.
    """
    lines = _header_section(inputs) + _setup_section(inputs) + _models_section(inputs.models)
    for period in PERIODS:
        if any((c, period) in inputs.summaries for c in inputs.options.controllers):
            lines += _period_section(inputs, period, path.parent)
    lines += _fallbacks_section(inputs, path.parent) + _reading_section(inputs)
    text = "\n".join(lines)
    if path.is_file():
        previous = path.read_text()
        if NOTES_MARKER in previous:
            text += "\n" + previous[previous.index(NOTES_MARKER) :]
    path.write_text(text)
    return path


def _header_section(inputs: ReportInputs) -> list[str]:
    wall, summaries = inputs.wall, inputs.summaries
    reused = (
        f" ({wall.runs_reused} of {len(summaries)} runs taken from the records of an identical "
        "earlier run, `--resume`)"
        if wall.runs_reused
        else ""
    )
    models = inputs.models
    models_cached = bool(models) and all(m.cached for m in models.values())
    return [
        "# Closed-loop comparison of the controllers",
        "",
        "Generated by `buildmpc compare` (paper: sections *Example closed-loop experiments* "
        "and *Energy consumption*).",
        "",
        "```",
        inputs.command,
        "```",
        "",
        f"Wall time: {wall.total_s:.0f} s in total (training set "
        f"{wall.training_set_s:.0f} s{' from the cache' if inputs.training.cached else ''}, "
        f"models {wall.models_s:.0f} s{' from the cache' if models_cached else ''}"
        f", closed-loop runs {wall.runs_s:.0f} s{reused}, analysis and figures "
        f"{wall.analysis_s:.0f} s) on {inputs.options.engine.describe()} "
        f"({os.cpu_count()} cores here). The wall time of each run is in the column *run s*.",
        "",
    ]


def _setup_section(inputs: ReportInputs) -> list[str]:
    from buildmpc_ros.core.baseline import BaselineController

    options, config, training = inputs.options, inputs.config, inputs.training
    chunks = ", ".join(
        f"{days:g} days from {format_time(start)}" for start, days in options.training_chunks()
    )
    step_min = config.step_s / MINUTE_S
    horizon_h = config.horizon_steps * config.step_s / HOUR_S
    setpoint = config.setpoint
    band_k = BaselineController(config).band_k
    mode_rows = "; ".join(
        f"{p} {inputs.summaries[(c, p)].mode_rows}"
        for p in PERIODS
        for c in options.controllers[:1]
        if (c, p) in inputs.summaries
    )
    return [
        "## Setup",
        "",
        f"- Training set: the building under its hysteresis baseline (occupant set points), "
        f"{chunks}, seed {options.seed}; {training.rows} rows of {step_min:g} min; heat-meter "
        f"mode rows: {training.mode_rows}.",
        f"- Evaluation: {options.days:g} days from {options.heating_start} (heating) and "
        f"{options.days:g} days from {options.cooling_start} (cooling), seed "
        f"{options.eval_seed}, every controller from the same initial plant state and "
        "weather. The mode is the building's own seasonal switch (auto); the heat meter "
        f"reported, in rows per mode: {mode_rows}.",
        f"- Held-out evaluation: {_held_out(options)}. The weather is a typical year read "
        "periodically, so the same days of the year repeat in every year; the cut removes "
        "them. Each training chunk starts after a warm-up whose rows are dropped, so the "
        "models' windows start only where their lags are all in the chunk. Weather: "
        f"{Path(options.weather).name if options.weather else 'the packaged PVGIS year'}.",
        "- Forecasts are perfect (error model none) for every MPC, as for the oracle; the "
        "paper's experiments used real forecasts.",
        f"- MPC: horizon {config.horizon_steps} steps × {step_min:g} min = {horizon_h:g} h, "
        f"R = {INPUT_WEIGHT:g}, λ = {SLACK_WEIGHT:g} (the paper's experiments); "
        "the comfort bounds and set points are the defaults of the building configuration "
        "(nothing tuned here).",
        "- Oracle: the same MPC problem with the plant's own linearised model from the true "
        "state; the bound on what a data-driven MPC can reach in this loop.",
        f"- hysteresis: the building's baseline (occupant set point {setpoint.heating_c:g} °C "
        f"heating, {setpoint.cooling_c:g} °C cooling, band {band_k:g} K); hysteresis_schedule: "
        "the same law following the comfort schedule, which tells savings from prediction "
        "apart from savings from the relaxed daytime bounds.",
        "- Energies: *meter* is the per-room estimate of the energy estimator (what the "
        "heat meter sees, split by design mass flow); *true* is the hydronic energy the "
        "plant really delivered. Savings use the meter energy of the period's mode.",
        "",
    ]


def _models_section(models: dict[str, ModelFit]) -> list[str]:
    lines = [
        "## Models",
        "",
        "| model | hyperparameters | degrees of freedom | fit time s | one-step training RMSE °C |",
        "|---|---|---:|---:|---|",
    ]
    for family, fit in models.items():
        rmse = ", ".join(f"{k} {v:.3f}" for k, v in fit.train_rmse_c.items())
        hyper = ", ".join(f"{k}={v}" for k, v in fit.hyperparameters.items())
        cached = " (cached)" if fit.cached else ""
        lines.append(f"| {family} | {hyper} | {fit.dof} | {fit.fit_time_s:.1f}{cached} | {rmse} |")
    return lines


def _period_section(inputs: ReportInputs, period: str, folder: Path) -> list[str]:
    summaries, controllers = inputs.summaries, inputs.options.controllers
    lines = [
        "",
        f"## {period.capitalize()} period",
        "",
        kpi_table(summaries, controllers, period),
        "",
        "Per room:",
        "",
        room_table(summaries, controllers, period),
    ]
    table = oracle_table(summaries, controllers, period)
    if table:
        lines += ["", "Distance to the oracle:", "", table]
    for scope, analysis in inputs.analyses.get(period, {}).items():
        lines += _regression_paragraph(analysis, scope, period, controllers)
    return lines + _period_figures(inputs.figures, period, folder)


def _regression_paragraph(
    analysis: DegreeDayAnalysis, scope: str, period: str, controllers: Sequence[str]
) -> list[str]:
    if analysis.reference is None:
        return [
            "",
            f"No degree-solar-day regression ({scope}): fewer than 3 complete local "
            "days, or days too alike to fit.",
        ]
    return [
        "",
        f"{dsd_label(period)} regression of the daily energy "
        f"({scope}; base {analysis.base_c:g} °C; common axis with the solar ratio "
        f"of {analysis.reference}):",
        "",
        regression_table(analysis, controllers, period),
    ]


def _relative_link(path: Path, folder: Path) -> str:
    return Path(path).relative_to(folder).as_posix()


def _period_figures(figures: Figures, period: str, folder: Path) -> list[str]:
    lines: list[str] = []
    if period in figures.energy:
        lines += ["", f"![{period} energy]({_relative_link(figures.energy[period], folder)})"]
    if period in figures.bedroom:
        lines += [
            "",
            f"Representative week ({figures.window[period]}), {FIGURE_ROOM} under every "
            "controller:",
            "",
            f"![{period} {FIGURE_ROOM}]({_relative_link(figures.bedroom[period], folder)})",
        ]
    runs = figures.runs.get(period, {})
    if runs:
        lines += [
            "",
            "Every room, per controller: "
            + ", ".join(f"[{c}]({_relative_link(p, folder)})" for c, p in runs.items()),
        ]
    return lines


def _fallbacks_section(inputs: ReportInputs, folder: Path) -> list[str]:
    lines = ["", "## Fallbacks", "", fallback_table(inputs.summaries, inputs.options.controllers)]
    if inputs.figures.summary is not None:
        lines += ["", f"![summary]({_relative_link(inputs.figures.summary, folder)})"]
    return lines


def _reading_section(inputs: ReportInputs) -> list[str]:
    totals = {period: scopes.get("total") for period, scopes in inputs.analyses.items()}
    return [
        "",
        "## Reading",
        "",
        "The paper measured 26-49 % savings of MPC against its baseline (HDSD/CDSD "
        "regressions over 156 experiment days in two bedrooms). Here, on the simulated "
        "apartment:",
        "",
        *describe_results(inputs.summaries, totals, inputs.options.controllers),
        "",
        "Numbers: `results.json` (everything, per room), `summary.csv` (one row per "
        "controller and period).",
        "",
    ]
