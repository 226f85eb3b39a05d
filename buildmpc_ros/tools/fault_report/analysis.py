"""Analysis of the fault study's runs: the fault-free reference and one row per fault run."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.faults import Check, Fault, FaultEffect, fault_effect, run_checks, truth_kpis
from buildmpc_ros.core.sensing import QUALITY_OK
from buildmpc_ros.core.types import MODE_OFF
from buildmpc_ros.tools.fault_report.options import FaultOptions

#: A run has recovered once every room is within the bounds or no further out than in the
#: reference plus this, K (the report quotes it).
RECOVERY_TOLERANCE_K = 0.1


def check_json(check: Check) -> dict[str, Any]:
    """A check as ``faults.json`` lists it."""
    return {"name": check.name, "passed": check.passed, "detail": check.detail}


@dataclass
class ReferenceRun:
    """The fault-free run: truth KPIs (K·h, kWh), fallback, checks."""

    violation_kh: float
    below_kh: float
    above_kh: float
    energy_kwh: float
    fallback_steps: int
    fallback_reasons: list[str]
    passed: bool
    checks: list[Check]
    flagged_room_steps: int
    wall_s: float

    @classmethod
    def of(cls, result: Any, config: LoopConfig, end_s: float, wall_s: float) -> ReferenceRun:
        """The reference ``result`` (a SimulationResult) analysed."""
        checks = run_checks(result, config, end_s)
        kpis = truth_kpis(result.faults, config)
        fallback = [d for d in result.decisions if d.get("fallback")]
        return cls(
            violation_kh=kpis.violation_kh,
            below_kh=kpis.below_kh,
            above_kh=kpis.above_kh,
            energy_kwh=kpis.energy_kwh,
            fallback_steps=len(fallback),
            fallback_reasons=sorted({str(d.get("fallback_reason", "")) for d in fallback}),
            passed=all(c.passed for c in checks),
            checks=checks,
            flagged_room_steps=int(np.sum(result.faults.quality != QUALITY_OK)),
            wall_s=wall_s,
        )

    def to_json(self) -> dict[str, Any]:
        return {**vars(self), "checks": [check_json(c) for c in self.checks]}


@dataclass
class FaultRow:
    """One run of one fault, analysed."""

    name: str
    fault: Fault
    gated: bool
    effect: FaultEffect
    checks: list[Check]
    mode_off_steps: int
    wall_s: float

    @property
    def passed(self) -> bool:
        return all(check.passed for check in self.checks)

    @property
    def operator_signal(self) -> str:
        """What an operator saw during this run (from its record)."""
        bits = []
        if self.effect.episodes:
            bits.append(f"{self.effect.episodes} fallback onset(s)")
        if self.effect.qualities:
            bits.append(
                "quality " + ", ".join(f"{k}×{v}" for k, v in sorted(self.effect.qualities.items()))
            )
        nodes = sorted(
            {line.split("[", 1)[1].split("]", 1)[0] for line in self.effect.log if "[" in line}
            - {"mpc_node"}
        )
        if nodes:
            bits.append("warnings: " + ", ".join(nodes))
        return "; ".join(bits) if bits else "nothing"

    @property
    def display_label(self) -> str:
        """The fault's label, marked ``[gate]`` for a run with the quality gate."""
        return self.effect.label + (" [gate]" if self.gated else "")

    def to_json(self) -> dict[str, Any]:
        """The entry of this run under ``faults`` in ``faults.json``."""
        effect = self.effect
        return {
            "name": self.name,
            "fault": self.fault.to_dict(),
            "gated": self.gated,
            "window": list(effect.window),
            "violation_kh": effect.kpis.violation_kh,
            "below_delta_kh": effect.below_delta_kh,
            "above_delta_kh": effect.above_delta_kh,
            "violation_delta_kh": effect.violation_delta_kh,
            "energy_kwh": effect.kpis.energy_kwh,
            "energy_delta_kwh": effect.energy_delta_kwh,
            "recovery_h": effect.recovery_h,
            "fallback_steps": effect.fallback_steps,
            "reasons": [list(r) for r in effect.reasons],
            "fallback_onsets": effect.episodes,
            "recoveries": effect.recoveries,
            "qualities": effect.qualities,
            "lost_commands": effect.lost_commands,
            "dropped_readings": effect.dropped_readings,
            "mode_off_steps": self.mode_off_steps,
            "operator_sees": self.operator_signal,
            "log": effect.log,
            "checks": [check_json(c) for c in self.checks],
            "wall_s": self.wall_s,
        }


def mode_off_steps(result: Any, begin: float, end: float, step_s: float) -> int:
    """Control instants in the fault's window (+ one step) at which the MPC decided in mode
    off although the plant was heating or cooling (no RoomEnergy told it the mode)."""
    record = result.faults
    times = record.decision_time_s
    rows = (times >= begin - 1e-6) & (times <= end + step_s + 1e-6)
    off = (record.energy_mode == MODE_OFF) & (record.truth.mode != MODE_OFF)
    return int(np.sum(rows & off & record.controller_up))


def analyse(
    name: str,
    fault: Fault,
    gated: bool,
    result: Any,
    reference: Any,
    config: LoopConfig,
    options: FaultOptions,
    wall_s: float,
) -> FaultRow:
    """Run ``name`` of ``fault`` (``result``) against ``reference``."""
    effect = fault_effect(0, result, reference, config, tolerance_k=RECOVERY_TOLERANCE_K)
    checks = run_checks(result, config, options.end_s)
    begin, end = result.faults.windows_s[0]
    # Only the MPC takes its mode from RoomEnergy; the hysteresis keeps the metered one.
    off = mode_off_steps(result, begin, end, config.step_s) if options.controller == "armax" else 0
    return FaultRow(
        name=name,
        fault=fault,
        gated=gated,
        effect=effect,
        checks=checks,
        mode_off_steps=off,
        wall_s=wall_s,
    )
