"""KPIs of each closed-loop run of ``buildmpc compare`` and their comparisons.

:class:`RunSummary` holds one run's KPIs, built on :class:`~buildmpc_ros.core.metrics.RunKpis`;
:func:`add_comparisons` adds the savings against the baselines and the distance to the oracle.
``RunSummary.to_json()`` writes the run's entry of ``results.json``.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.metrics import J_PER_KWH, RunKpis
from buildmpc_ros.core.types import Dataset
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools.compare.cache import RunOutput, mode_counts
from buildmpc_ros.tools.compare.options import (
    BASELINES,
)

Summaries = dict[tuple[str, str], "RunSummary"]


# -------------------------------------------------------------------------------- run KPIs
@dataclass(frozen=True)
class SolveTimes:
    """Solve times of a run's control steps, s (``None``: the controller solves nothing)."""

    median_s: float | None
    p99_s: float | None
    max_s: float | None

    @classmethod
    def of(cls, decisions: Sequence[dict]) -> SolveTimes:
        times = _finite([d.get("solve_time_s") for d in decisions])
        if not times.size:
            return cls(None, None, None)
        return cls(float(np.median(times)), float(np.percentile(times, 99)), float(times.max()))


@dataclass(frozen=True)
class ControlSteps:
    """How many control steps a run had and how many of them fell back (and why).

    Attributes
    ----------
    total : int
    fallback : int
    fallback_reasons : dict of str to int
        Steps per reason, most frequent first; reasons that differ only in numbers are one.
    """

    total: int
    fallback: int
    fallback_reasons: dict[str, int]

    @classmethod
    def of(cls, decisions: Sequence[dict]) -> ControlSteps:
        fallbacks = [d for d in decisions if d.get("fallback")]
        groups = (fallback_reason_group(str(d.get("fallback_reason", ""))) for d in fallbacks)
        reasons = Counter(groups)
        return cls(len(decisions), len(fallbacks), dict(reasons.most_common()))


@dataclass(frozen=True)
class ViolationSides:
    """Comfort violation per room below the lower and above the upper bound, K·h.

    Attributes
    ----------
    below_kh, above_kh : (R,) arrays
    """

    below_kh: np.ndarray
    above_kh: np.ndarray


@dataclass(frozen=True)
class OracleGap:
    """A run minus the oracle's run of the same period.

    Attributes
    ----------
    energy_kwh : float
        Period energy minus the oracle's, kWh.
    energy_rel : float or None
        Period energy over the oracle's, minus 1 (``None``: the oracle used none).
    violation_kh : float
        Comfort violation minus the oracle's, K·h.
    max_violation_k : float
        Maximum violation minus the oracle's, K.
    """

    energy_kwh: float
    energy_rel: float | None
    violation_kh: float
    max_violation_k: float

    def to_json(self) -> dict:
        return {
            "energy_kwh": self.energy_kwh,
            "energy_rel": self.energy_rel,
            "violation_kh": self.violation_kh,
            "max_violation_k": self.max_violation_k,
        }


@dataclass(frozen=True)
class RunSummary:
    """KPIs of one closed-loop run: energies, comfort, solve times, fallbacks.

    Attributes
    ----------
    controller, period : str
    start : str
        ISO time of the run's first row.
    days : float
        Length of the run, d.
    mode_rows : dict of str to int
        Rows per heat-meter mode.
    kpis : RunKpis
        Energy (meter) and comfort per room.
    true_heating_kwh, true_cooling_kwh : float
        Hydronic energy the plant really delivered, kWh (both positive).
    sides : ViolationSides
        The violation split at the two bounds, per room.
    solve : SolveTimes
    steps : ControlSteps
    duty_min, duty_max : float or None
        Range of the commanded duty, 0..1.
    wall_s : float
        Wall time of the run, s.
    savings, true_savings : dict of str to (float or None)
        Saving (meter, true energy) against each baseline: ``1 - E / E_baseline``.
    vs_oracle : OracleGap or None
        Distance to the oracle (``None`` for the oracle and without an oracle run).
    """

    controller: str
    period: str
    start: str
    days: float
    mode_rows: dict[str, int]
    kpis: RunKpis
    true_heating_kwh: float
    true_cooling_kwh: float
    sides: ViolationSides
    solve: SolveTimes
    steps: ControlSteps
    duty_min: float | None
    duty_max: float | None
    wall_s: float
    savings: dict[str, float | None] = field(default_factory=dict)
    true_savings: dict[str, float | None] = field(default_factory=dict)
    vs_oracle: OracleGap | None = None

    @property
    def heating_kwh(self) -> float:
        return self.kpis.total_heating_energy_kwh

    @property
    def cooling_kwh(self) -> float:
        return self.kpis.total_cooling_energy_kwh

    @property
    def violation_kh(self) -> float:
        return self.kpis.total_comfort_violation_kh

    @property
    def max_violation_k(self) -> float:
        return self.kpis.total_max_violation_k

    @property
    def share_in_bounds(self) -> float:
        return self.kpis.total_share_in_bounds

    @property
    def violation_below_kh(self) -> float:
        return float(self.sides.below_kh.sum())

    @property
    def violation_above_kh(self) -> float:
        return float(self.sides.above_kh.sum())

    def period_energy_kwh(self, true: bool = False) -> float:
        """The energy that matters in the run's period: heating in heating, cooling in
        cooling, as the meter saw it or (``true``) as truly delivered, kWh."""
        if self.period == "heating":
            return float(self.true_heating_kwh if true else self.heating_kwh)
        return float(self.true_cooling_kwh if true else self.cooling_kwh)

    def to_json(self) -> dict:
        """The run's entry of ``results.json`` (its keys, in their order, are the file's)."""
        out = {
            "controller": self.controller,
            "period": self.period,
            "start": self.start,
            "days": self.days,
            "mode_rows": self.mode_rows,
            "heating_kwh": self.heating_kwh,
            "cooling_kwh": self.cooling_kwh,
            "true_heating_kwh": self.true_heating_kwh,
            "true_cooling_kwh": self.true_cooling_kwh,
            "violation_kh": self.violation_kh,
            "max_violation_k": self.max_violation_k,
            "violation_below_kh": self.violation_below_kh,
            "violation_above_kh": self.violation_above_kh,
            "share_in_bounds": self.share_in_bounds,
            "rooms": self.kpis.to_dict()
            | {
                "violation_below_kh": self.sides.below_kh.tolist(),
                "violation_above_kh": self.sides.above_kh.tolist(),
            },
            "control_steps": self.steps.total,
            "solve_time_median_s": self.solve.median_s,
            "solve_time_p99_s": self.solve.p99_s,
            "solve_time_max_s": self.solve.max_s,
            "fallback_steps": self.steps.fallback,
            "fallback_reasons": self.steps.fallback_reasons,
            "duty_min": self.duty_min,
            "duty_max": self.duty_max,
            "wall_s": self.wall_s,
            "savings": self.savings,
            "true_savings": self.true_savings,
        }
        if self.vs_oracle is not None:
            out["vs_oracle"] = self.vs_oracle.to_json()
        return out


def _finite(values: Sequence[float | None]) -> np.ndarray:
    array = np.asarray([v for v in values if v is not None], dtype=float)
    return array[np.isfinite(array)]


def fallback_reason_group(reason: str) -> str:
    """Group fallback reasons that differ only in numbers ("got 2", "got 3")."""
    return re.sub(r"\d+(\.\d+)?", "#", reason)


def run_summary(output: RunOutput, config: LoopConfig) -> RunSummary:
    """KPIs of one run: energies, comfort, solve times, fallbacks (no comparisons yet: see
    :func:`add_comparisons`)."""
    from buildmpc_ros.tools.report import run_kpis

    data = output.dataset
    true = output.true_energy_j
    duty = np.asarray(output.duty_commanded, dtype=float)
    below, above = violation_sides_kh(data, config)
    return RunSummary(
        controller=output.controller,
        period=output.period,
        start=format_time(float(data.time_s[0])),
        days=float(len(data) * data.step_s / DAY_S),
        mode_rows=mode_counts(data),
        kpis=run_kpis(data, config.comfort),
        true_heating_kwh=float(np.maximum(true, 0.0).sum() / J_PER_KWH),
        true_cooling_kwh=float(np.maximum(-true, 0.0).sum() / J_PER_KWH),
        sides=ViolationSides(below, above),
        solve=SolveTimes.of(output.decisions),
        steps=ControlSteps.of(output.decisions),
        duty_min=float(np.nanmin(duty)) if duty.size else None,
        duty_max=float(np.nanmax(duty)) if duty.size else None,
        wall_s=output.wall_s,
    )


def violation_sides_kh(data: Dataset, config: LoopConfig) -> tuple[np.ndarray, np.ndarray]:
    """Comfort violation below the lower bound and above the upper bound per room, K·h.

    They add up to the total violation: at any instant at most one side is violated. Below
    is what heating (or too much cooling) must prevent; above is, in heating, mostly solar
    overheating that a heating-only system cannot remove.
    """
    from buildmpc_ros.core.metrics import comfort_violation_kh
    from buildmpc_ros.tools.report import comfort_bounds

    lower, upper = comfort_bounds(data, config.comfort)
    # A bound far away stands for "no bound" on the other side.
    far = np.full_like(lower, 1e3)
    args = (data.time_s, data.temperature_c)
    below = comfort_violation_kh(*args, lower, far, step_s=data.step_s)
    above = comfort_violation_kh(*args, -far, upper, step_s=data.step_s)
    return below, above


def _saving(energy: float, reference: float) -> float | None:
    from buildmpc_ros.core.metrics import savings

    try:
        return savings(energy, reference)
    except ValueError:
        return None  # no reference energy: a saving is undefined


def add_comparisons(summaries: Summaries) -> Summaries:
    """The summaries with their savings against each baseline and distance to the oracle."""
    compared: Summaries = {}
    for (controller, period), summary in summaries.items():
        energy = summary.period_energy_kwh()
        true_energy = summary.period_energy_kwh(true=True)
        savings: dict[str, float | None] = {}
        true_savings: dict[str, float | None] = {}
        for baseline in BASELINES:
            reference = summaries.get((baseline, period))
            if reference is None or baseline == controller:
                continue
            savings[baseline] = _saving(energy, reference.period_energy_kwh())
            true_savings[baseline] = _saving(true_energy, reference.period_energy_kwh(true=True))
        gap = None
        oracle = summaries.get(("oracle", period))
        if oracle is not None and controller != "oracle":
            oracle_energy = oracle.period_energy_kwh()
            gap = OracleGap(
                energy_kwh=energy - oracle_energy,
                energy_rel=(energy / oracle_energy - 1.0) if oracle_energy > 0 else None,
                violation_kh=summary.violation_kh - oracle.violation_kh,
                max_violation_k=summary.max_violation_k - oracle.max_violation_k,
            )
        compared[(controller, period)] = replace(
            summary, savings=savings, true_savings=true_savings, vs_oracle=gap
        )
    return compared
