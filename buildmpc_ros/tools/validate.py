"""``buildmpc validate``: the plant against ANSI/ASHRAE Standard 140 (BESTEST) example results.

Runs the BESTEST cases (:mod:`buildmpc_ros.core.validation`; case files in the package's
``data/bestest``) and writes ``report.md`` with every figure beside the six example programs
of the standard's Annex B8 and their range, PNG bar charts like the standard's figures, and
with ``--json`` the figures keyed by case and metric as in ``results-600-900.csv``.

``--apartment`` checks the project's own building instead (``results/plant/report.md``): its
free-floating and hysteresis-baseline temperatures over a winter and a summer fortnight and its
annual ideal heating and cooling demand per m² of floor.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
from pathlib import Path

from buildmpc_ros.core import validation
from buildmpc_ros.tools.cluster import Engine, UnitStore, add_engine_arguments, run_units
from buildmpc_ros.tools.common import (
    code_digest,
    data_digest,
    digest,
    format_number,
    markdown_table,
    write_json,
)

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
    parser.add_argument(
        "--jobs", type=int, default=1, help="local worker processes (default 1: none)"
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        default=Path("results/tmp/validate"),
        help="folder of the stored case results (default: %(default)s)",
    )
    add_engine_arguments(parser, "reuse the case results stored in CACHE_DIR")
    parser.add_argument("--no-progress", action="store_true", help="no progress report")
    parser.add_argument(
        "--apartment",
        action="store_true",
        help="report the default apartment instead (free-floating and baseline fortnights, "
        "annual demand); --output defaults to results/plant",
    )
    parser.set_defaults(handler=handle)


def handle(args: argparse.Namespace) -> int:
    from buildmpc_ros.core.weather import load_weather

    if args.apartment:
        output = args.output if args.output != Path("results/validation") else Path("results/plant")
        return apartment_report(args.weather, output, args.json)

    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    if not names:
        raise ValueError("--cases names no case")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    engine = Engine.from_args(args, args.jobs, progress=not args.no_progress)
    cases = [validation.load_case(name) for name in names]
    weather = load_weather(args.weather) if args.weather else None
    references = validation.load_references()
    sensitive = [c for c in cases if c.name in SENSITIVITY_CASES]
    variants = sensitivity_units(sensitive, weather)
    # Every case and every variant of the sensitivity is one unit: all run together.
    units = [(case, weather) for case in cases] + [unit for *_, unit in variants]
    keys = [case_key(case, case_weather) for case, case_weather in units]
    store = UnitStore(args.cache_dir / "cases")
    metrics = run_units(case_metrics, units, keys, engine, store=store, desc="cases").results
    figures: dict[str, dict[str, float]] = {}
    for case, result in zip(cases, metrics[: len(cases)], strict=True):
        figures[case.name] = result
        print(f"{case.name}: " + ", ".join(f"{k} {v:.3f}" for k, v in result.items()))
    args.output.mkdir(parents=True, exist_ok=True)
    charts = [] if args.no_charts else write_charts(figures, references, args.output)
    weather_name = args.weather.name if args.weather else None
    report = render_report(figures, references, charts, cases, weather_name)
    if sensitive:
        changed = metrics[len(cases) :]
        rows = [
            (name, metric, label, figures[name][metric], result[metric])
            for (name, metric, label, _), result in zip(variants, changed, strict=True)
        ]
        report += render_sensitivity(rows, references)
    (args.output / "report.md").write_text(report, encoding="utf-8")
    if args.json:
        write_json(args.json, figures)
    print(f"wrote {args.output / 'report.md'}")
    return 0


SENSITIVITY_CASES = {
    "600": "annual_heating",
    "600FF": "mean_zone_temp_hourly_integrated",
    "900": "annual_heating",
}


def _variants(case) -> dict:
    """Inputs the source does not fix, each changed alone (none is used for the results)."""
    b = case.building

    def windows(**changes):
        rooms = tuple(
            dataclasses.replace(
                r, windows=tuple(dataclasses.replace(w, **changes) for w in r.windows)
            )
            for r in b.rooms
        )
        return dataclasses.replace(b, rooms=rooms)

    u = b.rooms[0].windows[0].u_w_m2k
    return {
        "window U - 0.3 W/(m² K)": (windows(u_w_m2k=u - 0.3), False),
        "air density at sea level": (dataclasses.replace(b, altitude_m=0.0), False),
        "no long-wave exchange with the sky": (b, True),
    }


def sensitivity_units(cases, weather) -> list[tuple[str, str, str, tuple]]:
    """(case, metric, variant, unit) for each variant of each case: the unit is the changed
    (case, weather) whose ``metric`` is set beside the case's own figure."""
    rows = []
    for case in cases:
        metric = SENSITIVITY_CASES[case.name]
        own = weather if weather is not None else _load(case)
        for label, (building, no_sky) in _variants(case).items():
            varied = own
            if no_sky:
                varied = dataclasses.replace(own, sky_temperature_c=own.ambient_c.copy())
            changed = dataclasses.replace(case, building=building)
            rows.append((case.name, metric, label, (changed, varied)))
    return rows


def case_metrics(unit: tuple) -> dict[str, float]:
    """The figures of one (case, weather or None) unit (runs on a worker)."""
    case, weather = unit
    return {k: float(v) for k, v in validation.run_case(case, weather).metrics.items()}


def case_key(case, weather) -> str:
    """Key of a unit's stored figures: the case (building, thermostat) and the weather's
    content (the case's own file when ``weather`` is None)."""
    if weather is None:
        weather_key = hashlib.sha256(Path(case.weather_file).read_bytes()).hexdigest()
    else:
        weather_key = data_digest(weather, length=64)
    key = digest({"case": case, "weather": weather_key, "code": code_digest()}, length=20)
    return f"{case.name}-{key}"


def _load(case):
    from buildmpc_ros.core.weather import load_weather

    return load_weather(case.weather_file)


def render_sensitivity(rows, references) -> str:
    table = []
    for case, metric, label, base, value in rows:
        ref = references.get((case, metric))
        off = validation.outside_range(value, ref) if ref else float("nan")
        table.append(
            [
                case,
                validation.METRICS[metric][1],
                label,
                format_number(base),
                format_number(value),
                f"{value - base:+.3g}",
                "inside" if off == 0.0 else f"{off:+.3g}",
            ]
        )
    lines = [
        "## Why figures lie outside: sensitivity to what the source does not fix",
        "",
        "The results above use the documented methods of `CASES.md` and were not adjusted. "
        "The figures outside the range lie on the side of a zone that loses somewhat more "
        "heat than the programs' (more heating, less cooling, a cooler free float). Each row "
        "changes one input that the BESTEST source leaves open and reruns the case:",
        "",
        markdown_table(
            ["case", "figure", "changed", "as reported", "changed to", "difference", "vs range"],
            table,
        ),
        "",
        "Reading: the window's U is the input the source does not give (2.9 W/(m² K) is an "
        "estimate from the pane data with ISO 6946 surface resistances; the programs derive "
        "it from the panes with their own, variable surface coefficients); a U lower by "
        "0.3 W/(m² K) alone moves the figures by about their distance to the range. The "
        "long-wave exchange with the sky is modelled by the programs too: the row shows its "
        "size, not an option. Air at sea-level density (a fixed density, as some programs "
        "take) moves the figures away from the range, so the site's pressure used here is "
        "not the cause. The constant ISO 6946 surface coefficients, where the programs use "
        "dynamic convection and radiation models, are the remaining difference the source "
        "leaves open.",
        "",
    ]
    return "\n".join(lines)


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


# ----------------------------------------------------------------- the project's apartment

FORTNIGHTS = {"winter": "2025-01-10T00:00:00Z", "summer": "2025-07-10T00:00:00Z"}
FORTNIGHT_DAYS = 14
DEMAND_BAND_C = (20.0, 26.0)
# SIA 380/1:2016 limit of the heating demand of new multi-family housing,
# Q_H,li = Q_H,li0 + ΔQ_H,li A_th / A_E (kWh/m² of heated floor, reference climate).
SIA_380_1_MFH_KWH_M2 = (13.0, 15.0)


def apartment_report(weather_file: Path | None, output: Path, json_path: Path | None) -> int:
    """Free-floating and baseline fortnights and the annual demand of the default apartment."""
    from buildmpc_ros.core.config import LoopConfig

    config = LoopConfig()
    weather = config.weather(str(weather_file) if weather_file else "")
    building = config.building
    figures: dict = {"fortnights": {}, "annual": {}}
    for season, start in FORTNIGHTS.items():
        figures["fortnights"][season] = {
            "free_floating": _free_floating(building, weather, start),
            "baseline": _baseline(config, weather, start),
        }
        if season == "winter":
            # The same blind rule acting all year (an occupant lowering the blinds against
            # the low winter sun): what winter shading would change.
            shaded = dataclasses.replace(
                config, building=dataclasses.replace(building, blinds_season_above_c=-30.0)
            )
            figures["fortnights"][season]["baseline_blinds_all_year"] = _baseline(
                shaded, weather, start
            )
        print(f"{season}: done")
    figures["annual"] = _annual_demand(building, weather)
    output.mkdir(parents=True, exist_ok=True)
    (output / "report.md").write_text(_render_apartment(figures, building, weather), "utf-8")
    if json_path:
        write_json(json_path, figures)
    print(f"wrote {output / 'report.md'}")
    return 0


def _room_stats(names, temperature_c) -> dict:
    return {
        name: {
            "min_c": float(temperature_c[:, i].min()),
            "mean_c": float(temperature_c[:, i].mean()),
            "max_c": float(temperature_c[:, i].max()),
        }
        for i, name in enumerate(names)
    }


def _free_floating(building, weather, start: str) -> dict:
    """Hourly mean air temperatures with the valves closed (the plant alone)."""
    import numpy as np

    from buildmpc_ros.core.config import parse_time
    from buildmpc_ros.core.plant import ThermalPlant
    from buildmpc_ros.core.units import DAY_S, HOUR_S

    start_s = parse_time(start)
    # A week before the fortnight lets the initial temperature fade.
    plant = ThermalPlant(building, weather, start_s - 7 * DAY_S)
    per_hour = int(HOUR_S / building.raw_step_s)
    closed = np.zeros(len(building.rooms), dtype=bool)
    for _ in range(7 * 24 * per_hour):
        plant.step(closed)
    hourly = []
    for _ in range(FORTNIGHT_DAYS * 24):
        hourly.append(np.mean([plant.step(closed).air_temperature_c for _ in range(per_hour)], 0))
    return _room_stats(building.room_names, np.array(hourly))


def _baseline(config, weather, start: str) -> dict:
    """The hysteresis baseline in the core loop (the ROS graph gives the same run)."""
    import numpy as np

    from buildmpc_ros.core.baseline import BaselineController
    from buildmpc_ros.core.config import parse_time
    from buildmpc_ros.core.simulation import simulate
    from buildmpc_ros.core.units import HOUR_S
    from buildmpc_ros.tools.report import comfort_bounds, run_kpis

    result = simulate(
        config, BaselineController(config), parse_time(start), FORTNIGHT_DAYS, weather=weather
    )
    data = result.dataset
    kpis = run_kpis(data, config.comfort)
    lower, upper = comfort_bounds(data, config.comfort)
    temperature = np.asarray(data.temperature_c, dtype=float)
    hours = config.step_s / HOUR_S
    above = np.nansum(np.maximum(temperature - upper, 0.0), axis=0) * hours
    below = np.nansum(np.maximum(lower - temperature, 0.0), axis=0) * hours
    stats = _room_stats(config.room_names, np.nan_to_num(temperature, nan=np.nanmean(temperature)))
    for i, name in enumerate(config.room_names):
        stats[name].update(
            heating_kwh=float(kpis.heating_energy_kwh[i]),
            cooling_kwh=float(kpis.cooling_energy_kwh[i]),
            violation_above_kh=float(above[i]),
            violation_below_kh=float(below[i]),
        )
    return stats


def _annual_demand(building, weather) -> dict:
    """Ideal convective heating below 20 °C and cooling above 26 °C over the typical year."""
    from buildmpc_ros.core.units import HOUR_S
    from buildmpc_ros.core.weather import CANONICAL_START_S

    start = CANONICAL_START_S - building.schedule_utc_offset_h * HOUR_S
    power_w, _ = validation.ideal_loads(building, weather, start, 365, DEMAND_BAND_C)
    floor = sum(r.floor_area_m2 for r in building.rooms)
    heating = power_w.clip(min=0.0).sum(axis=0) / 1e3
    cooling = (-power_w).clip(min=0.0).sum(axis=0) / 1e3
    out = {
        name: {
            "heating_kwh_m2": float(heating[i] / room.floor_area_m2),
            "cooling_kwh_m2": float(cooling[i] / room.floor_area_m2),
        }
        for i, (name, room) in enumerate(zip(building.room_names, building.rooms, strict=True))
    }
    out["unit"] = {
        "heating_kwh_m2": float(heating.sum() / floor),
        "cooling_kwh_m2": float(cooling.sum() / floor),
    }
    return out


def _sia_limit_kwh_m2(building) -> tuple[float, float]:
    """The SIA 380/1 limit for this unit: its envelope to outdoor air over its floor area."""
    envelope = sum(
        s.area_m2 for r in building.rooms for s in r.surfaces if s.boundary == "outside"
    ) + sum(w.area_m2 for r in building.rooms for w in r.windows)
    floor = sum(r.floor_area_m2 for r in building.rooms)
    base, per_ratio = SIA_380_1_MFH_KWH_M2
    return base + per_ratio * envelope / floor, envelope / floor


def _render_fortnight(season: str, runs: dict, names: list[str]) -> list[str]:
    """Tables of one fortnight: free-floating and baseline per room (and shaded variant)."""
    lines: list[str] = []
    start = FORTNIGHTS[season][:10]
    lines += [f"## {season.capitalize()} fortnight from {start}", ""]
    rows = []
    for name in names:
        ff, base = runs["free_floating"][name], runs["baseline"][name]
        rows.append(
            [
                name,
                f"{ff['min_c']:.1f} / {ff['mean_c']:.1f} / {ff['max_c']:.1f}",
                f"{base['min_c']:.1f} / {base['mean_c']:.1f} / {base['max_c']:.1f}",
                format_number(base["heating_kwh"]),
                format_number(base["cooling_kwh"]),
                format_number(base["violation_below_kh"]),
                format_number(base["violation_above_kh"]),
            ]
        )
    lines += [
        markdown_table(
            [
                "room",
                "free-floating min / mean / max °C (hourly means)",
                "baseline min / mean / max °C (30-min readings)",
                "baseline heating kWh",
                "cooling kWh",
                "below bounds K·h",
                "above bounds K·h",
            ],
            rows,
        ),
        "",
    ]
    if "baseline_blinds_all_year" in runs:
        shaded = runs["baseline_blinds_all_year"]
        rows = [
            [
                name,
                f"{shaded[name]['min_c']:.1f} / {shaded[name]['mean_c']:.1f} / "
                f"{shaded[name]['max_c']:.1f}",
                format_number(shaded[name]["heating_kwh"]),
                format_number(shaded[name]["violation_below_kh"]),
                format_number(shaded[name]["violation_above_kh"]),
            ]
            for name in names
        ]
        lines += [
            "With the blind rule acting all year (`blinds_season_above_c: -30`: the blinds "
            "also close against the winter sun above the windows' threshold):",
            "",
            markdown_table(
                [
                    "room",
                    "baseline min / mean / max °C",
                    "heating kWh",
                    "below K·h",
                    "above K·h",
                ],
                rows,
            ),
            "",
        ]
    return lines


def _render_apartment(figures, building, weather) -> str:
    lines = [
        "# The apartment plant: free-floating, baseline and annual demand",
        "",
        "Written by `buildmpc validate --apartment`. Building: the package's "
        "`data/buildings/umar_like_apartment.yaml` (constructions and their sources are "
        f"documented there); weather: {weather.source}.",
        "",
    ]
    for season, runs in figures["fortnights"].items():
        lines += _render_fortnight(season, runs, building.room_names)
    annual = figures["annual"]
    limit, ratio = _sia_limit_kwh_m2(building)
    rows = [
        [name, format_number(v["heating_kwh_m2"]), format_number(v["cooling_kwh_m2"])]
        for name, v in annual.items()
    ]
    lines += [
        "## Annual demand (ideal convective heating below 20 °C, cooling above 26 °C)",
        "",
        markdown_table(["room", "heating kWh/m²", "cooling kWh/m²"], rows),
        "",
        f"Typology figure: the SIA 380/1:2016 limit of the heating demand of new multi-family "
        f"housing, Q_H,li = {SIA_380_1_MFH_KWH_M2[0]:g} + {SIA_380_1_MFH_KWH_M2[1]:g} A_th/A_E "
        f"kWh/m², is {limit:.0f} kWh/m² for this unit (A_th/A_E = {ratio:.2f}, envelope to "
        "outdoor air over heated floor), at the standard's reference climate (Zürich) and "
        "standard use; the figure above is this weather file's year with this unit's gains.",
        "",
    ]
    return "\n".join(lines) + "\n"
