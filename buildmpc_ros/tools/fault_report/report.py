"""The fault study's outputs: ``faults.png``, ``report.md``, ``faults.json`` and the table on
the terminal."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.faults import NODE_BEHAVIOUR, FaultEffect
from buildmpc_ros.tools.fault_report.analysis import (
    RECOVERY_TOLERANCE_K,
    FaultRow,
    ReferenceRun,
)
from buildmpc_ros.tools.fault_report.options import FaultOptions
from buildmpc_ros.tools.fault_report.runs import ARMAX_PARAMETERS, TrainingInfo

#: A change of comfort violation the observations count as one, K·h.
NOTABLE_VIOLATION_KH = 0.5
#: Log lines the report shows per fault (the rest are counted).
LOG_LINES_SHOWN = 8


@dataclass
class FaultReport:
    """Everything ``faults.json`` holds."""

    options: FaultOptions
    training: TrainingInfo | None
    reference: ReferenceRun
    rows: Sequence[FaultRow]
    wall_s: float

    def to_json(self) -> dict[str, Any]:
        return {
            "command": self.options.command,
            "controller": self.options.controller,
            "start": format_time(self.options.start_s),
            "days": self.options.days,
            "seed": self.options.seed,
            "training": None if self.training is None else self.training.to_json(),
            "reference": self.reference.to_json(),
            "faults": [row.to_json() for row in self.rows],
            "wall_s": self.wall_s,
        }


def plot_deltas(rows: Sequence[FaultRow], path: Path, title: str) -> Path:
    """Horizontal bars: comfort violation and energy against the fault-free run, per fault."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    labels = [row.display_label for row in rows]
    colours = ["tab:purple" if row.gated else "tab:blue" for row in rows]
    y = np.arange(len(rows))
    height = 0.4 + 0.35 * len(rows)
    figure, axes = plt.subplots(1, 2, figsize=(12, max(3.0, height)), sharey=True)
    panels = (
        ([row.effect.violation_delta_kh for row in rows], "Δ comfort violation [K·h]"),
        ([row.effect.energy_delta_kwh for row in rows], "Δ energy [kWh]"),
    )
    for axis, (values, xlabel) in zip(axes, panels, strict=True):
        axis.barh(y, values, color=colours)
        if max(abs(v) for v in values) > 20.0:
            # One fault can be a hundred times another: a symmetric log keeps both visible.
            axis.set_xscale("symlog", linthresh=1.0)
            axis.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
            xlabel += " (symmetric log scale)"
        axis.margins(x=0.25)
        axis.set_xlabel(xlabel)
        axis.axvline(0.0, color="k", lw=0.8)
        axis.grid(axis="x", alpha=0.3)
        for yi, value in zip(y, values, strict=True):
            axis.annotate(
                f"{value:+.2f}",
                (value, yi),
                xytext=(3 if value >= 0 else -3, 0),
                textcoords="offset points",
                ha="left" if value >= 0 else "right",
                va="center",
                fontsize=8,
            )
    axes[0].set_yticks(y, labels, fontsize=8)
    axes[0].invert_yaxis()
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _recovery(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f}"


def _reasons(effect: FaultEffect, limit: int = 2) -> str:
    if not effect.reasons:
        return "—"
    text = "; ".join(f"{reason} ×{count}" for reason, count in effect.reasons[:limit])
    more = len(effect.reasons) - limit
    return (text + f"; +{more} more") if more > 0 else text


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def report_markdown(
    options: FaultOptions,
    config: LoopConfig,
    rows: Sequence[FaultRow],
    reference: ReferenceRun,
    training: TrainingInfo | None,
    figure: Path,
    wall_s: float,
) -> str:
    """The whole report."""
    lines = [
        *_intro(options, config, training),
        *_reference_text(reference),
        *_results_table(rows),
        "",
        f"![violation and energy deltas per fault]({figure.name})",
        "",
    ]
    if any(row.gated for row in rows):
        lines += [
            "Rows marked *[gate]* run the same fault with the controller handed NaN for every "
            "room state whose quality is not ok (`FaultScenario.unusable_quality`). The nodes "
            "do not gate: `nodes/convert.py::room_states_from_msg` passes on any finite value, "
            "so the held or frozen reading reaches the controller; the gated rows show what "
            "gating would change.",
            "",
        ]
    lines += observations(rows)
    lines += _behaviour_table()
    lines += _log_lines(rows)
    lines += [
        "## Not covered",
        "",
        "- The numbers come from the core closed loop. The nodes play the same faults "
        "themselves (`buildmpc run --faults FILE`, parameter `faults.scenario_file`), and "
        "test/tools/test_faults_graph.py shows the node graph under a scenario giving the "
        "core loop's run bit for bit; the mpc_node process killed and restarted is tested "
        "with real processes in test/nodes/test_mpc_restart.py. Hostile messages: "
        "test/nodes/test_bad_input.py and test/nodes/test_hostile_input.py.",
        "- One fault per run; combinations can be given with --scenario (still one run per fault).",
        "",
        f"Wall time: {wall_s:.0f} s on {options.engine.describe()}.",
        "",
    ]
    return "\n".join(lines)


def _weather_text(options: FaultOptions) -> str:
    choice = options.weather_choice
    if not choice.path:
        return f"the packaged year `{choice.source}`"
    return (
        f"`{choice.source}` (site from the file: {choice.latitude_deg:.2f}°, "
        f"{choice.longitude_deg:.2f}°)"
    )


def _intro(options: FaultOptions, config: LoopConfig, training: TrainingInfo | None) -> list[str]:
    lines = [
        "# Faults and hostile input in the closed loop",
        "",
        "Generated by:",
        "",
        "```",
        options.command,
        "```",
        "",
        f"Controller: **{'MPC with ARMAX' if options.controller == 'armax' else 'hysteresis'}**"
        f"; runs of {options.days:g} days from {format_time(options.start_s)}, seed "
        f"{options.seed}, weather {_weather_text(options)}; control step "
        f"{config.step_s:g} s, horizon "
        f"{config.horizon_steps} steps. Every fault runs on its own against the fault-free "
        "reference (same seed, weather, model). Numbers are from the core closed loop "
        "(`core.simulation.simulate`, which test/tools/test_loop.py shows equal to the node "
        "graph), with each fault injected where it happens in the graph (`core.faults`).",
        "",
    ]
    if training is not None:
        rmse = ", ".join(f"{k} {v:.3f}" for k, v in training.train_rmse_1step_c.items())
        lines += [
            f"Model: ARMAX {ARMAX_PARAMETERS}, identified on {training.training_days:g} days "
            f"of the hysteresis baseline from {training.training_start} "
            f"({training.rows} rows; one-step training RMSE °C: {rmse}).",
            "",
        ]
    return lines


def _reference_text(reference: ReferenceRun) -> list[str]:
    reasons = "; ".join(_cell(r) for r in reference.fallback_reasons) or "none"
    return [
        f"Fault-free reference: comfort violation {reference.violation_kh:.2f} K·h (all "
        f"rooms; {reference.below_kh:.2f} below the lower bound, "
        f"{reference.above_kh:.2f} above the upper), energy "
        f"{reference.energy_kwh:.2f} kWh, {reference.fallback_steps} fallback steps "
        f"({reasons}), checks {'pass' if reference.passed else 'FAIL'}.",
        "",
        "Comfort violation and energy are computed from the *true* room temperatures and the "
        "true hydronic energy (a faulty sensor or meter must not hide its own effect), summed "
        "over the rooms, for the whole run, minus the reference. *Recovery*: hours from the "
        "fault's end to the first control instant at which the controller is out of fallback "
        "and every room is within the bounds (or no more than "
        f"{RECOVERY_TOLERANCE_K:g} K further out than in the "
        "reference); n/a: not within the run. *Fallback steps*: control instants in fallback "
        "from the fault's start on at which the reference was not; *reasons* are theirs, "
        "numbers replaced by N. *Checks*: duty cycles "
        "finite and in [0, 1]; a decision at every control instant; one data row per "
        "instant; every raw step's valve state is the PWM of the commanded duty (or the held "
        "state while the valve link is lost).",
        "",
    ]


def _results_table(rows: Sequence[FaultRow]) -> list[str]:
    lines = [
        "## Results",
        "",
        "| fault | window (UTC) | Δ violation [K·h] (below / above) | Δ energy [kWh] | "
        "recovery [h] | fallback steps | reasons | operator sees | checks |",
        "|---|---|---:|---:|---:|---:|---|---|---|",
    ]
    for row in rows:
        effect = row.effect
        failed = [c.name for c in row.checks if not c.passed]
        lines.append(
            "| "
            + " | ".join(
                [
                    _cell(row.display_label),
                    f"{effect.window[0][5:16]} → {effect.window[1][5:16]}",
                    f"{effect.violation_delta_kh:+.2f} ({effect.below_delta_kh:+.2f} / "
                    f"{effect.above_delta_kh:+.2f})",
                    f"{effect.energy_delta_kwh:+.2f}",
                    _recovery(effect.recovery_h),
                    str(effect.fallback_steps),
                    _cell(_reasons(effect)),
                    _cell(row.operator_signal),
                    "pass" if not failed else _cell("FAIL: " + "; ".join(failed)),
                ]
            )
            + " |"
        )
    return lines


def _behaviour_table() -> list[str]:
    lines = [
        "## What each part of the loop does, per fault",
        "",
        "| kind | the nodes | the operator sees |",
        "|---|---|---|",
    ]
    for kind, (nodes, operator) in NODE_BEHAVIOUR.items():
        lines.append(f"| {kind} | {_cell(nodes)} | {_cell(operator)} |")
    lines += [
        "",
        'The MPC logs one line at the onset of a fallback ("fallback to hysteresis: '
        '<reason>") and one at recovery ("MPC recovered from fallback"); DutyCycles.fallback '
        "and MpcPlan.fallback_reason carry it on every step. The other nodes throttle their "
        "warnings in wall time; the report lists them once per episode.",
        "",
        "## Log lines per fault",
        "",
    ]
    return lines


def _log_lines(rows: Sequence[FaultRow]) -> list[str]:
    lines = []
    for row in rows:
        lines.append(f"**{_cell(row.display_label)}**")
        lines.append("")
        shown = row.effect.log[:LOG_LINES_SHOWN]
        lines += [f"    {line}" for line in shown] or ["    (none)"]
        if len(row.effect.log) > len(shown):
            lines.append(f"    ... {len(row.effect.log) - len(shown)} more")
        lines.append("")
    return lines


def observations(rows: Sequence[FaultRow]) -> list[str]:
    """Observations drawn from the runs."""
    out = ["## Observations", ""]
    silent = [
        row.effect.label
        for row in rows
        if not row.gated
        and row.operator_signal == "nothing"
        and row.effect.violation_delta_kh > NOTABLE_VIOLATION_KH
    ]
    if silent:
        out.append(
            "- Faults that cost comfort and that nothing in the loop reports: "
            + ", ".join(silent)
            + "."
        )
    for row in rows:
        if row.mode_off_steps:
            out.append(
                f"- {row.effect.label}: at {row.mode_off_steps} control instants the MPC "
                "decided in mode off (no RoomEnergy told it the mode): every valve "
                "closed, no fallback flag, while the plant was heating or cooling."
            )
        effect = row.effect
        if effect.above_delta_kh > NOTABLE_VIOLATION_KH and effect.above_delta_kh > 2 * abs(
            effect.below_delta_kh
        ):
            out.append(
                f"- {effect.label}: {effect.above_delta_kh:+.2f} K·h above the upper bound: "
                "with heating only in this season, not heating is all a controller can do."
            )
        if (
            not row.gated
            and effect.fallback_steps
            and effect.violation_delta_kh < -NOTABLE_VIOLATION_KH
        ):
            out.append(
                f"- {effect.label}: {effect.fallback_steps} steps of hysteresis fallback gave "
                f"{effect.violation_delta_kh:+.2f} K·h against the MPC over the same hours "
                f"({effect.below_delta_kh:+.2f} below / {effect.above_delta_kh:+.2f} above "
                "the bounds): the reference MPC is not better than its fallback everywhere."
            )
    by_kind: dict[str, dict[bool, FaultRow]] = {}
    for row in rows:
        by_kind.setdefault(row.name.split("+")[0], {})[row.gated] = row
    for pair in by_kind.values():
        if True in pair and False in pair:
            plain, gated = pair[False], pair[True]
            out.append(
                f"- {plain.effect.label}: without the gate Δ violation "
                f"{plain.effect.violation_delta_kh:+.2f} K·h, {plain.effect.episodes} fallback "
                f"onset(s); with it {gated.effect.violation_delta_kh:+.2f} K·h, "
                f"{gated.effect.episodes} onset(s), recovery "
                f"{_recovery(gated.effect.recovery_h)} h."
                + (
                    " The gate costs comfort here: the fallback gives a room without a "
                    "measurement duty 0 (no heat on a guess), where the held value was close."
                    if gated.effect.violation_delta_kh
                    > plain.effect.violation_delta_kh + NOTABLE_VIOLATION_KH
                    else ""
                )
            )
    failed = [row.effect.label for row in rows if not row.passed]
    out.append(
        "- Every check passed in every run."
        if not failed
        else "- Checks FAILED in: " + ", ".join(failed) + "."
    )
    out.append("")
    return out


def table_text(rows: Sequence[FaultRow]) -> str:
    """The results as a fixed-width table for the terminal."""
    head = f"{'fault':44s} {'ΔK·h':>8s} {'ΔkWh':>8s} {'rec h':>6s} {'fb':>4s}  checks"
    lines = [head]
    for row in rows:
        label = row.display_label
        lines.append(
            f"{label[:44]:44s} {row.effect.violation_delta_kh:+8.2f} "
            f"{row.effect.energy_delta_kwh:+8.2f} {_recovery(row.effect.recovery_h):>6s} "
            f"{row.effect.fallback_steps:4d}  {'pass' if row.passed else 'FAIL'}"
        )
    return "\n".join(lines)
