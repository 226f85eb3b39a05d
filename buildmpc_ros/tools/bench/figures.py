"""``figures.json``: the headline figures of a run, taken from its sections' records."""

from __future__ import annotations

from typing import Any

from buildmpc_ros.tools.bench.records import (
    BenchReport,
    FamilyFigures,
    Figures,
    LoopSection,
    ScalingSection,
    SolverCase,
    SolverSection,
)
from buildmpc_ros.tools.bench.settings import AFFINE_FAMILIES, OURS, SOLVER_PAIRS
from buildmpc_ros.tools.bench.timing import median

#: ``figures.json``'s loop keys: (key, run name, via) of the MPC-ARMAX runs.
LOOP_KEYS = (
    ("graph_one_process_year_s", "ROS graph"),
    ("graph_processes_year_s", "ROS graph, one process per node"),
    ("core_year_s", "core simulate"),
)


def _pooled(cases: list[SolverCase], key: str) -> float | None:
    """Median over every instant of ``cases`` (all R) of an instant's ``key``."""
    return median([i[key] for case in cases for i in case.instants])


def family_figures(section: SolverSection, family: str) -> FamilyFigures:
    """One family's figures: medians pooled over both R, fallbacks summed."""
    ours_name, reference = SOLVER_PAIRS["affine" if family in AFFINE_FAMILIES else "convex"]
    ours = [c for c in section.cases if c.family == family and c.solver == ours_name]
    refs = [c for c in section.cases if c.family == family and c.solver == reference]
    message = section.message_median_s.get(family)
    step = _pooled(ours, "total_s")
    diffs = [
        abs(v)
        for d in section.objective_differences
        if d.family == family
        for v in (d.largest, d.smallest)
        if v is not None
    ]
    rss = [m.peak_rss for m in section.memory_mb if m.family == family and m.solver in OURS]
    by_weight: dict[str, dict[str, Any]] = {}
    for case in ours:
        ref = next((c for c in refs if c.input_weight == case.input_weight), None)
        by_weight[f"{case.input_weight:g}"] = {
            "solve_median_s": case.solve_median_s,
            "step_median_s": None if case.median_s is None else case.median_s + (message or 0.0),
            f"{reference}_median_s": None if ref is None else ref.solve_median_s,
            "fallbacks": case.fallbacks,
            "instants": case.solves,
        }
    return FamilyFigures(
        family=family,
        solve_median_s=_pooled(ours, "solve_s"),
        step_median_s=None if step is None else step + (message or 0.0),
        message_median_s=message,
        reference=reference,
        reference_median_s=_pooled(refs, "solve_s"),
        fallbacks=sum(c.fallbacks for c in ours),
        instants=sum(c.solves for c in ours),
        rss_mb=max(rss) if rss else None,
        objective_max_abs_rel_diff=max(diffs) if diffs else None,
        by_input_weight=by_weight,
    )


def make_figures(report: BenchReport) -> Figures:
    """The figures of the sections that ran (absent sections give empty entries)."""
    solvers = report.sections.get("solvers")
    scaling = report.sections.get("scaling")
    loop = report.sections.get("loop")
    families = {}
    if isinstance(solvers, SolverSection):
        present = dict.fromkeys(c.family for c in solvers.cases)
        families = {family: family_figures(solvers, family) for family in present}
    points, slope = [], None
    if isinstance(scaling, ScalingSection):
        points = [
            {"rooms": p.rooms, "horizon": p.horizon, "median_s": p.mpc.median_s}
            for p in scaling.cases
        ]
        slope = scaling.slope
    years: dict[str, float | None] = {key: None for key, _ in LOOP_KEYS}
    node_rss = None
    if isinstance(loop, LoopSection):
        for key, via in LOOP_KEYS:
            run = next((r for r in loop.runs if r.name == "MPC-ARMAX" and r.via == via), None)
            years[key] = None if run is None else run.year_wall_s
            if run is not None and run.peak_rss_mb:
                node_rss = run.peak_rss_mb.get("mpc_node")
    block = report.sections.get("block")
    return Figures(
        date=report.machine["date"],
        command=report.command,
        load_average=report.machine["load_average_start"],
        families=families,
        scaling=points,
        scaling_slope=slope,
        loop=years,
        mpc_node_peak_rss_mb=node_rss,
        block=block.figures() if hasattr(block, "figures") else None,
    )


__all__ = ["LOOP_KEYS", "family_figures", "make_figures"]
