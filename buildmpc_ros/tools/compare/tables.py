"""Tables of ``buildmpc compare``: the Markdown tables of ``report.md`` and ``summary.csv``.

The Markdown tables keep their own layout (right-aligned number columns, unpadded cells),
which :func:`buildmpc_ros.tools.common.markdown_table` does not write.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

from buildmpc_ros.tools.compare.analysis import DegreeDayAnalysis
from buildmpc_ros.tools.compare.options import BASELINE_YEAR, BASELINES, PERIODS, SAVINGS_AT_DSD
from buildmpc_ros.tools.compare.summary import RunSummary, Summaries


# ------------------------------------------------------------------------------ formatting
def format_percent(value: float | None) -> str:
    """A saving or a relative gap as a signed percentage ("–" if undefined)."""
    return "–" if value is None or not math.isfinite(value) else f"{100.0 * value:+.1f} %"


def format_fixed(value: float | None, digits: int = 2) -> str:
    """A number with ``digits`` decimals ("–" if undefined)."""
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def format_ms(value_s: float | None) -> str:
    """A duration in s as ms with one decimal ("–" if there is none)."""
    return "–" if value_s is None else f"{1e3 * value_s:.1f}"


def dsd_label(period: str) -> str:
    return "HDSD" if period == "heating" else "CDSD"


# ----------------------------------------------------------------------------------- tables
def kpi_table(summaries: Summaries, controllers: Sequence[str], period: str) -> str:
    rows = [
        "| controller | energy kWh (meter) | energy kWh (true) | saving vs hysteresis "
        "| saving vs hysteresis_schedule | violation K·h (below / above) | max violation K "
        "| in bounds "
        "| solve median ms | solve p99 ms | fallback steps | run s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for controller in controllers:
        s = summaries.get((controller, period))
        if s is None:
            continue
        rows.append(
            f"| {controller} | {format_fixed(s.period_energy_kwh())} "
            f"| {format_fixed(s.period_energy_kwh(true=True))} "
            f"| {format_percent(s.savings.get('hysteresis'))} "
            f"| {format_percent(s.savings.get('hysteresis_schedule'))} "
            f"| {format_fixed(s.violation_kh)} ({format_fixed(s.violation_below_kh, 1)} / "
            f"{format_fixed(s.violation_above_kh, 1)}) | {format_fixed(s.max_violation_k)} "
            f"| {100.0 * s.share_in_bounds:.1f} % "
            f"| {format_ms(s.solve.median_s)} | {format_ms(s.solve.p99_s)} "
            f"| {s.steps.fallback} / {s.steps.total} | {s.wall_s:.0f} |"
        )
    return "\n".join(rows)


def oracle_table(summaries: Summaries, controllers: Sequence[str], period: str) -> str:
    rows = [
        "| controller | energy − oracle kWh | relative | violation − oracle K·h "
        "| max violation − oracle K |",
        "|---|---:|---:|---:|---:|",
    ]
    for controller in controllers:
        s = summaries.get((controller, period))
        if s is None or s.vs_oracle is None or controller in BASELINES:
            continue
        gap = s.vs_oracle
        rows.append(
            f"| {controller} | {gap.energy_kwh:+.2f} | {format_percent(gap.energy_rel)} "
            f"| {gap.violation_kh:+.2f} | {gap.max_violation_k:+.2f} |"
        )
    return "\n".join(rows) if len(rows) > 2 else ""


def room_table(summaries: Summaries, controllers: Sequence[str], period: str) -> str:
    """Energy and violation (below / above the bounds) per room."""
    first = next((summaries[(c, period)] for c in controllers if (c, period) in summaries), None)
    if first is None:
        return ""
    rooms = first.kpis.room_names
    rows = [
        "| controller | " + " | ".join(f"{r} kWh, K·h below / above" for r in rooms) + " |",
        "|---|" + "---:|" * len(rooms),
    ]
    for controller in controllers:
        s = summaries.get((controller, period))
        if s is None:
            continue
        energy = s.kpis.heating_energy_kwh if period == "heating" else s.kpis.cooling_energy_kwh
        cells = [
            f"{float(energy[i]):.1f}, {float(s.sides.below_kh[i]):.1f} / "
            f"{float(s.sides.above_kh[i]):.1f}"
            for i in range(len(rooms))
        ]
        rows.append(f"| {controller} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def fallback_table(summaries: Summaries, controllers: Sequence[str]) -> str:
    rows = ["| controller | period | reason | steps |", "|---|---|---|---:|"]
    for controller in controllers:
        for period in PERIODS:
            s = summaries.get((controller, period))
            if s is None:
                continue
            for reason, count in s.steps.fallback_reasons.items():
                rows.append(f"| {controller} | {period} | {reason} | {count} |")
    return "\n".join(rows) if len(rows) > 2 else "No fallback step in any run."


def regression_table(analysis: DegreeDayAnalysis, controllers: Sequence[str], period: str) -> str:
    label = "HDD" if period == "heating" else "CDD"
    dsd = dsd_label(period)
    points = [f"{p:g}" for p in SAVINGS_AT_DSD]
    reference = analysis.reference
    header = (
        f"| controller | days | θ_{label} kWh/(K·d) | θ_sol kWh/(kWh/m²) | c kWh | R² "
        f"| {dsd} range (common axis) | R² (common axis) "
        + "".join(f"| saving vs {reference} at {p} {dsd} " for p in points)
        + f"| saving vs {reference} regression on the run's days "
        + f"| saving over {reference}'s days |"
    )
    rows = [header, "|---|" + "---:|" * (9 + len(points))]
    for controller in (BASELINE_YEAR, *controllers):
        if controller in analysis.fits:
            rows.append(_regression_row(analysis, controller, points))
    return "\n".join(rows)


def _regression_row(analysis: DegreeDayAnalysis, controller: str, points: Sequence[str]) -> str:
    fit, line = analysis.fit_of(controller), analysis.line_of(controller)
    saving = analysis.savings_at.get(controller, {}).get(analysis.reference, {})
    if fit is None:
        cells = f"| {controller} | – | – | – | – | – "
    else:
        cells = (
            f"| {controller} | {fit.n} | {fit.theta_dd:.3f} "
            f"| {fit.theta_sol:.3f} | {fit.c:.2f} "
            f"| {format_fixed(fit.r2)} "
        )
    if line is not None:
        cells += f"| {line.dsd_min:.1f} – {line.dsd_max:.1f} | {format_fixed(line.r2)} "
    else:
        cells += "| – | – "
    for point in points:
        value = saving.get(point)
        extrapolated = line is not None and not line.covers(float(point))
        mark = " (extrap.)" if value is not None and extrapolated else ""
        cells += f"| {format_percent(value)}{mark} "
    cells += f"| {format_percent(analysis.own_days_saving.get(controller))} "
    cells += f"| {format_percent(analysis.year_saving.get(controller))} "
    return cells + "|"


# -------------------------------------------------------------------------------------- CSV
#: Columns of ``summary.csv``, one row per controller and period.
CSV_COLUMNS = (
    "controller",
    "period",
    "days",
    "heating_kwh",
    "cooling_kwh",
    "true_heating_kwh",
    "true_cooling_kwh",
    "saving_vs_hysteresis",
    "saving_vs_hysteresis_schedule",
    "violation_kh",
    "violation_below_kh",
    "violation_above_kh",
    "max_violation_k",
    "share_in_bounds",
    "solve_time_median_s",
    "solve_time_p99_s",
    "fallback_steps",
    "control_steps",
    "energy_minus_oracle_kwh",
    "violation_minus_oracle_kh",
    "wall_s",
)


def csv_row(s: RunSummary) -> list:
    """One row of ``summary.csv`` (empty cells for undefined values)."""
    gap = s.vs_oracle
    values = (
        s.controller,
        s.period,
        s.days,
        s.heating_kwh,
        s.cooling_kwh,
        s.true_heating_kwh,
        s.true_cooling_kwh,
        s.savings.get("hysteresis"),
        s.savings.get("hysteresis_schedule"),
        s.violation_kh,
        s.violation_below_kh,
        s.violation_above_kh,
        s.max_violation_k,
        s.share_in_bounds,
        s.solve.median_s,
        s.solve.p99_s,
        s.steps.fallback,
        s.steps.total,
        gap.energy_kwh if gap is not None else None,
        gap.violation_kh if gap is not None else None,
        s.wall_s,
    )
    return ["" if v is None else v for v in values]


def write_csv(path: Path, summaries: Summaries, controllers: Sequence[str]) -> Path:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_COLUMNS)
        for period in PERIODS:
            for controller in controllers:
                s = summaries.get((controller, period))
                if s is not None:
                    writer.writerow(csv_row(s))
    return path
