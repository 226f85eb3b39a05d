"""The properties every core-loop run with a fault scenario must keep, whatever the fault."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from buildmpc_ros.core.config import LoopConfig

if TYPE_CHECKING:
    from buildmpc_ros.core.simulation import SimulationResult


@dataclass(frozen=True)
class Check:
    """One property a run must have."""

    name: str
    passed: bool
    detail: str


def control_instants(config: LoopConfig, start_s: float, end_s: float) -> np.ndarray:
    """The control instants in ``[start_s, end_s)`` on the raw grid from ``start_s``, UNIX s."""
    raw = np.arange(start_s, end_s - 1e-6, config.raw_step_s)
    return np.array([t for t in raw if config.is_control_instant(float(t))], dtype=float)


def expected_valves(
    config: LoopConfig,
    raw_time_s: np.ndarray,
    decision_time_s: np.ndarray,
    duty: np.ndarray,
    controller_up: np.ndarray,
) -> np.ndarray:
    """Valve states the PWM of the commanded duties gives in each raw step, (S, R) bool.

    Within the period of a decision at ``d`` the valve is open for the first
    ``round(duty · steps)`` raw steps (halves up); without a decision covering a raw step
    (before the first, or while no controller answered) every valve is closed.
    """
    steps = int(round(config.step_s / config.raw_step_s))
    on_steps = np.floor(np.asarray(duty, float) * steps + 0.5)
    out = np.zeros((len(raw_time_s), on_steps.shape[1] if on_steps.ndim == 2 else 0), bool)
    index = np.searchsorted(decision_time_s, raw_time_s + 1e-6, side="right") - 1
    for s, (time_s, k) in enumerate(zip(raw_time_s, index, strict=True)):
        if k < 0 or not controller_up[k]:
            continue
        offset = int(round((time_s - decision_time_s[k]) / config.raw_step_s))
        if offset < steps:
            out[s] = offset < on_steps[k]
    return out


def run_checks(result: SimulationResult, config: LoopConfig, end_s: float) -> list[Check]:
    """The properties every run must keep, whatever the fault.

    - every commanded duty cycle finite and in [0, 1];
    - a decision at every control instant (by the controller, or the valve driver's closed
      valves while it is down), each for every room;
    - one data row per control instant (its parts NaN where a fault lost them);
    - the valves applied in every raw step are the PWM of the commanded duty, or the held
      state while the valve link is lost.
    """
    record = result.faults
    if record is None:
        raise ValueError("run_checks needs a run simulated with a fault scenario")
    rooms = len(config.room_names)
    duty = np.asarray(result.duty_commanded, dtype=float)
    checks = []
    bad = ~np.isfinite(duty) | (duty < 0.0) | (duty > 1.0)
    checks.append(
        Check(
            "duty finite and in [0, 1]",
            duty.ndim == 2 and not bad.any(),
            f"{int(bad.sum())} bad values in {duty.size}",
        )
    )
    instants = control_instants(config, record.start_s, end_s)
    same = len(record.decision_time_s) == len(instants) and np.allclose(
        record.decision_time_s, instants, atol=1e-3
    )
    decided = (
        same and duty.shape == (len(instants), rooms) and len(result.decisions) == len(instants)
    )
    down = int((~record.controller_up).sum())
    checks.append(
        Check(
            "a decision at every control instant",
            bool(decided),
            f"{len(result.decisions)} decisions for {len(instants)} instants"
            + (f" ({down} by the valve driver: controller down)" if down else ""),
        )
    )
    dataset = result.dataset
    rows_ok = len(dataset) == len(instants) and np.allclose(dataset.time_s, instants, atol=1e-3)
    checks.append(
        Check(
            "one dataset row per control instant",
            bool(rows_ok),
            f"{len(dataset)} rows for {len(instants)} instants",
        )
    )
    expected = expected_valves(
        config, record.raw_time_s, record.decision_time_s, duty, record.controller_up
    )
    applied = record.valves_applied
    ok_steps = np.all(applied == expected, axis=1)
    held_ok = np.ones(len(applied), dtype=bool)
    lost = record.link_lost
    for s in np.flatnonzero(lost):
        held = applied[s - 1] if s > 0 else np.zeros(rooms, dtype=bool)
        held_ok[s] = np.array_equal(applied[s], held)
    valves_ok = np.where(lost, held_ok, ok_steps)
    checks.append(
        Check(
            "valves follow the commanded PWM (held while the link is lost)",
            bool(valves_ok.all()),
            f"{int((~valves_ok).sum())} of {len(applied)} raw steps differ"
            + (f"; {int(lost.sum())} raw steps held" if lost.any() else ""),
        )
    )
    return checks
