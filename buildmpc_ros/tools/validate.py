"""``buildmpc validate``: the plant against ANSI/ASHRAE Standard 140 (BESTEST) example results.

Runs the BESTEST cases (:mod:`buildmpc_ros.core.validation`; case files in the package's
``data/bestest``) and writes ``report.md`` with every figure beside the six example programs
of the standard's Annex B8 and their range, PNG bar charts like the standard's figures, and
with ``--json`` the figures keyed by case and metric as in ``results-600-900.csv``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from buildmpc_ros.core import validation
from buildmpc_ros.tools.common import format_number, markdown_table, write_json

CHARTS = {
    "annual_loads": (
        "Annual heating and sensible cooling (MWh)",
        ["annual_heating", "annual_sensible_cooling"],
    ),
    "peak_loads": (
        "Peak heating and sensible cooling, hourly means (kW)",
        ["peak_heating_hourly_integrated", "peak_sensible_cooling_hourly_integrated"],
    ),
    "free_float": (
        "Free-floating zone temperature, hourly means (°C)",
        [
            "max_zone_temp_hourly_integrated",
            "min_zone_temp_hourly_integrated",
            "mean_zone_temp_hourly_integrated",
        ],
    ),
}


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "validate",
        help="run the ASHRAE 140 (BESTEST) cases and compare with the example programs",
        description="Simulate BESTEST cases with the plant's thermal network (ideal "
        "thermostat or free-floating) and report each figure beside the six example "
        "programs of ASHRAE 140-2020 Annex B8 and their range.",
    )
    parser.add_argument(
        "--cases",
        default=",".join(validation.DEFAULT_CASES),
        help="comma-separated case names (package data) or YAML files (default: %(default)s)",
    )
    parser.add_argument("--weather", type=Path, help="weather file instead of the cases' own")
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.add_argument(
        "--output",
        "-o",
        type=Path,
        default=Path("results/validation"),
        help="directory of report.md and the charts (default: %(default)s)",
    )
    parser.add_argument("--no-charts", action="store_true", help="skip the PNG charts")
    parser.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from buildmpc_ros.core.weather import load_weather

    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    if not names:
        raise ValueError("--cases names no case")
    cases = [validation.load_case(name) for name in names]
    weather = load_weather(args.weather) if args.weather else None
    references = validation.load_references()
    figures: dict[str, dict[str, float]] = {}
    for case in cases:
        result = validation.run_case(case, weather)
        figures[case.name] = result.metrics
        print(f"{case.name}: " + ", ".join(f"{k} {v:.3f}" for k, v in result.metrics.items()))
    args.output.mkdir(parents=True, exist_ok=True)
    charts = [] if args.no_charts else write_charts(figures, references, args.output)
    weather_name = args.weather.name if args.weather else None
    report = render_report(figures, references, charts, cases, weather_name)
    (args.output / "report.md").write_text(report, encoding="utf-8")
    if args.json:
        write_json(args.json, figures)
    print(f"wrote {args.output / 'report.md'}")
    return 0


def comparison_rows(figures, references) -> list[list]:
    """One row per figure: case, metric, unit, value, programs' min, max, mean, outside."""
    rows = []
    for case, metrics in figures.items():
        for metric, value in metrics.items():
            ref = references.get((case, metric))
            unit = validation.METRICS[metric][0]
            if ref is None:
                rows.append([case, metric, unit, value, None, None, None, None])
                continue
            off = validation.outside_range(value, ref)
            rows.append([case, metric, unit, value, ref.low, ref.high, ref.mean, off])
    return rows


def render_report(figures, references, charts, cases, weather_name) -> str:
    rows = comparison_rows(figures, references)
    table = []
    outside = []
    for case, metric, unit, value, low, high, mean, off in rows:
        label = validation.METRICS[metric][1]
        if low is None:
            table.append([case, label, unit, format_number(value), "", "", "", "no reference"])
            continue
        if off == 0.0:
            verdict = "inside"
        else:
            span = high - low
            verdict = f"{off:+.3g} {unit} ({100 * off / max(abs(mean), 1e-9):+.1f} % of mean)"
            outside.append((case, label, off, unit, span))
        table.append(
            [
                case,
                label,
                unit,
                format_number(value),
                format_number(low),
                format_number(high),
                format_number(mean),
                verdict,
            ]
        )
    inside = sum(1 for r in rows if r[7] == 0.0)
    lines = [
        "# The plant against ANSI/ASHRAE Standard 140-2020 (BESTEST)",
        "",
        "Written by `buildmpc validate`. Cases from the package's `data/bestest/*.yaml` (inputs "
        "and their source: `data/bestest/CASES.md`, `SOURCE.md`); reference values: the six "
        "example programs of Annex B8 (BSIMAC, CSE, DeST, EnergyPlus, ESP-r, TRNSYS), "
        "`results-600-900.csv`. The standard calls the programs' range a plausibility range, "
        "not an acceptance band.",
        "",
        f"Weather: {weather_name or ', '.join(sorted({c.weather_file.name for c in cases}))}. "
        f"Figures inside the programs' min-max range: **{inside} of {len(rows)}**.",
        "",
        markdown_table(
            ["case", "figure", "unit", "plant", "min", "max", "mean", "vs range"], table
        ),
        "",
    ]
    if outside:
        lines += ["## Outside the range", ""]
        for case, label, off, unit, span in outside:
            lines.append(
                f"- {case} {label}: {off:+.3g} {unit} beyond the nearest end of the range "
                f"(the range spans {span:.3g} {unit})."
            )
        lines.append("")
    lines += [f"![{name}]({name}.png)" for name in charts]
    return "\n".join(lines) + "\n"


def write_charts(figures, references, output: Path) -> list[str]:
    """Bar charts in the style of the standard's figures: the programs' bars and the plant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    written = []
    for name, (title, metrics) in CHARTS.items():
        groups = [
            (case, metric) for metric in metrics for case in figures if metric in figures[case]
        ]
        if not groups:
            continue
        programs = list(validation.PROGRAMS)
        width = 0.8 / (len(programs) + 1)
        fig, ax = plt.subplots(figsize=(max(6.0, 1.8 * len(groups)), 4.0))
        x = np.arange(len(groups))
        colours = plt.get_cmap("tab10")
        for p, program in enumerate(programs):
            values = [
                references[g].programs[program] if g in references else np.nan for g in groups
            ]
            ax.bar(
                x + (p - len(programs) / 2) * width,
                values,
                width,
                label=program,
                color=colours(p),
                alpha=0.8,
            )
        plant = [figures[c][m] for c, m in groups]
        ax.bar(x + (len(programs) / 2) * width, plant, width, label="buildmpc plant", color="black")
        ax.set_xticks(x)
        ax.set_xticklabels([f"{c}\n{validation.METRICS[m][1]}" for c, m in groups], fontsize=7)
        ax.set_title(title)
        ax.axhline(0.0, color="grey", linewidth=0.5)
        ax.legend(fontsize=7, ncol=4)
        fig.tight_layout()
        fig.savefig(output / f"{name}.png", dpi=110)
        plt.close(fig)
        written.append(name)
    return written
