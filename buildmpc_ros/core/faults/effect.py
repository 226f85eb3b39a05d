"""What one fault did: true comfort and energy, fallbacks, flags and log lines, against the
fault-free run."""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.faults.record import FaultRecord
from buildmpc_ros.core.metrics import (
    J_PER_KWH,
    comfort_violation_kh,
    sample_weights_s,
    violation_k,
)
from buildmpc_ros.core.sensing import QUALITY_NAMES, QUALITY_OK
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING
from buildmpc_ros.core.units import HOUR_S

if TYPE_CHECKING:
    from buildmpc_ros.core.simulation import SimulationResult


@dataclass(frozen=True)
class TruthKpis:
    """Comfort and energy of the true values of a run (all rooms summed).

    Attributes
    ----------
    violation_kh, below_kh, above_kh : float
        Comfort violation of the true temperatures against the schedule's bounds for the
        plant's mode, K·h: total, below the lower bound, above the upper bound.
    energy_kwh : float
        True hydronic heating plus cooling energy, kWh.
    pointwise_k : (K, R) array
        Violation at each control instant, K.
    """

    violation_kh: float
    below_kh: float
    above_kh: float
    energy_kwh: float
    pointwise_k: np.ndarray


def truth_kpis(record: FaultRecord, config: LoopConfig) -> TruthKpis:
    """The :class:`TruthKpis` of a run recorded with a fault scenario."""
    truth = record.truth
    lower = np.full(len(truth), math.nan)
    upper = np.full(len(truth), math.nan)
    # The plant is always heating or cooling; any other mode is judged as heating.
    heating = truth.mode != MODE_COOLING
    for mode, rows in ((MODE_HEATING, heating), (MODE_COOLING, ~heating)):
        if rows.any():
            lower[rows], upper[rows] = config.comfort.bounds(truth.time_s[rows], mode)
    temperature = truth.temperature_c
    violation = comfort_violation_kh(truth.time_s, temperature, lower, upper, step_s=truth.step_s)
    weights = sample_weights_s(truth.time_s, truth.step_s) / HOUR_S
    below = np.nan_to_num(np.maximum(lower[:, None] - temperature, 0.0))
    above = np.nan_to_num(np.maximum(temperature - upper[:, None], 0.0))
    return TruthKpis(
        violation_kh=float(np.sum(violation)),
        below_kh=float(np.sum(weights @ below)),
        above_kh=float(np.sum(weights @ above)),
        energy_kwh=float(np.nansum(np.abs(truth.energy_j))) / J_PER_KWH,
        pointwise_k=np.nan_to_num(violation_k(temperature, lower[:, None], upper[:, None])),
    )


@dataclass
class FaultEffect:
    """What one fault did, against the fault-free run.

    Attributes
    ----------
    label : str
    window : (str, str)
        Start and end, ISO 8601 UTC.
    kpis, reference : TruthKpis
        Of the run and of the fault-free run.
    recovery_h : float or None
        Hours from the end of the fault to the first control instant at which the controller
        is out of fallback and every room's true temperature is within the bounds (or no
        further out than in the fault-free run, + 0.1 K); None if that never happens.
    fallback_steps : int
        Control instants in fallback from the fault's start on at which the fault-free run
        was not in fallback.
    reasons : list of (str, int)
        Their fallback reasons (numbers replaced by N) and counts, most frequent first.
    episodes, recoveries : int
        Fallback onsets ("fallback to hysteresis" log lines) and recoveries ("MPC recovered
        from fallback") from the fault's start on that the fault-free run does not have.
    qualities : dict of str to int
        Room-steps flagged per quality from the fault's start to its end + one step.
    lost_commands : int
        Raw steps whose valve command did not reach the plant.
    dropped_readings : dict of str to int
    log : list of str
        The log lines from the fault's start on that the fault-free run does not have.
    """

    label: str
    window: tuple[str, str]
    kpis: TruthKpis
    reference: TruthKpis
    recovery_h: float | None
    fallback_steps: int
    reasons: list[tuple[str, int]]
    episodes: int
    recoveries: int
    qualities: dict[str, int]
    lost_commands: int
    dropped_readings: dict[str, int]
    log: list[str]

    @property
    def violation_delta_kh(self) -> float:
        return self.kpis.violation_kh - self.reference.violation_kh

    @property
    def below_delta_kh(self) -> float:
        return self.kpis.below_kh - self.reference.below_kh

    @property
    def above_delta_kh(self) -> float:
        return self.kpis.above_kh - self.reference.above_kh

    @property
    def energy_delta_kwh(self) -> float:
        return self.kpis.energy_kwh - self.reference.energy_kwh


_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def fallback_flags(result: SimulationResult) -> np.ndarray:
    """(K,) bool: the control instants decided by a fallback."""
    return np.array([bool(d.get("fallback", False)) for d in result.decisions], dtype=bool)


def fault_effect(
    index: int,
    result: SimulationResult,
    reference: SimulationResult,
    config: LoopConfig,
    tolerance_k: float = 0.1,
) -> FaultEffect:
    """The numbers of fault ``index`` of ``result``'s scenario against ``reference``."""
    record, ref = result.faults, reference.faults
    if record is None or ref is None:
        raise ValueError("fault_effect needs runs simulated with a fault scenario")
    if not np.array_equal(record.decision_time_s, ref.decision_time_s):
        raise ValueError("the run and the reference must cover the same control instants")
    fault = record.scenario.faults[index]
    begin, end = record.windows_s[index]
    kpis, ref_kpis = truth_kpis(record, config), truth_kpis(ref, config)
    times = record.decision_time_s
    fallback, ref_fallback = fallback_flags(result), fallback_flags(reference)
    after = times >= begin - 1e-6
    caused = fallback & ~ref_fallback & after
    reasons = Counter(
        _NUMBER.sub("N", str(result.decisions[k].get("fallback_reason", "")))
        for k in np.flatnonzero(caused)
    )
    worse = np.any(kpis.pointwise_k > ref_kpis.pointwise_k + tolerance_k, axis=1)
    ok = ~fallback & ~worse & record.controller_up
    candidates = np.flatnonzero((times >= end - 1e-6) & ok)
    recovery = float((times[candidates[0]] - end) / HOUR_S) if candidates.size else None
    span = (times >= begin - 1e-6) & (times <= end + config.step_s + 1e-6)
    flags = record.quality[span]
    qualities = {
        QUALITY_NAMES[int(code)]: int(np.sum(flags == code))
        for code in np.unique(flags)
        if code != QUALITY_OK
    }
    ref_log = set(ref.log)
    log = [
        f"{format_time(t)} {level} [{node}] {text}"
        for t, level, node, text in record.log
        if t >= begin - 1e-6 and (t, level, node, text) not in ref_log
    ]
    return FaultEffect(
        label=fault.label,
        window=(format_time(begin), format_time(end)),
        kpis=kpis,
        reference=ref_kpis,
        recovery_h=recovery,
        fallback_steps=int(caused.sum()),
        reasons=reasons.most_common(),
        episodes=int(np.sum(record.fallback_started & ~ref.fallback_started & after)),
        recoveries=int(np.sum(record.recovered & ~ref.recovered & after)),
        qualities=qualities,
        lost_commands=int(record.link_lost.sum()),
        dropped_readings=dict(record.dropped_readings),
        log=log,
    )
