"""Per-room thermal energy from one heat meter and the valve states.

The unit has a single heat meter for the whole hydronic loop and one on/off valve per room.
With a pump that holds a constant pressure, an open valve passes its design mass flow, so the
metered power is shared among the open valves in proportion to their design mass flows (the
paper's equation for the actuator gain of room i)::

    Q_act,i = Q_total * m_i b_i / sum_j m_j b_j

The allocation is applied to every raw meter period (1 min) with the valve states that held over
it, and summed over the control step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def _design_flows(design_mass_flow_kg_s: np.ndarray) -> np.ndarray:
    flows = np.asarray(design_mass_flow_kg_s, dtype=float)
    if flows.ndim != 1 or flows.shape[0] == 0:
        raise ValueError(f"design_mass_flow_kg_s must be a non-empty 1-D array, got {flows.shape}")
    if not np.isfinite(flows).all() or np.any(flows <= 0.0):
        raise ValueError(f"design_mass_flow_kg_s must be positive and finite, got {flows}")
    return flows


def _valve_opening(valve_open: np.ndarray, rooms: int) -> np.ndarray:
    """Return the valve openings as floats in [0, 1], shape (rooms,)."""
    opening = np.asarray(valve_open)
    if opening.shape != (rooms,):
        raise ValueError(f"valve_open must have shape ({rooms},), got {opening.shape}")
    opening = opening.astype(float)
    if not np.isfinite(opening).all() or np.any((opening < 0.0) | (opening > 1.0)):
        raise ValueError(f"valve_open must be booleans or openings in [0, 1], got {valve_open}")
    return opening


def allocate(
    total_power_w: float, design_mass_flow_kg_s: np.ndarray, valve_open: np.ndarray
) -> np.ndarray:
    """Share the metered power among the rooms in proportion to ``m_i b_i``.

    Parameters
    ----------
    total_power_w : float
        Metered thermal power of the unit, W (positive heats, negative cools).
    design_mass_flow_kg_s : (R,) array
        Design mass flow of each room's panel, kg/s, positive.
    valve_open : (R,) bool array
        Valve states ``b_i``. Openings in [0, 1] are accepted too (a continuous valve whose
        mass flow is proportional to its opening).

    Returns
    -------
    (R,) array
        Power delivered to each room, W. Closed valves get exactly 0.0. The entries sum to
        ``total_power_w`` (to rounding) whenever a valve is open; with every valve closed the
        share is undefined and all entries are 0.0 (the caller books the power as unallocated).

    Raises
    ------
    ValueError
        If ``total_power_w`` is NaN or infinite, or on bad shapes or values.
    """
    power = float(total_power_w)
    if not math.isfinite(power):
        raise ValueError(f"total_power_w must be finite, got {total_power_w}")
    flows = _design_flows(design_mass_flow_kg_s)
    opening = _valve_opening(valve_open, flows.shape[0])
    weights = flows * opening
    total_weight = float(weights.sum())
    if total_weight <= 0.0:
        return np.zeros_like(flows)
    # np.where keeps closed rooms at +0.0 even for negative (cooling) power.
    return np.where(weights > 0.0, power * (weights / total_weight), 0.0)


@dataclass
class StepEnergy:
    """Energy booked to each room over one control step.

    Attributes
    ----------
    energy_j : (R,) array
        Energy delivered to each room, J (signed: positive heats, negative cools).
    mean_power_w : (R,) array
        ``energy_j / period_s``, W; NaN when no sample was added.
    valve_duty : (R,) array
        Fraction of the sampled time each valve was open, 0..1; NaN when no sample was added.
    metered_energy_j : float
        Total metered energy over the sampled periods, J (signed).
    unallocated_energy_j : float
        Metered energy of the periods in which every valve was closed, J; it is not in
        ``energy_j``, so ``energy_j.sum() + unallocated_energy_j == metered_energy_j``.
    period_s : float
        Sum of the sample periods, s.
    sample_count : int
        Number of meter samples added.
    room_names : list of str, length R
    step_s : float
        Nominal control step, s.
    """

    energy_j: np.ndarray
    mean_power_w: np.ndarray
    valve_duty: np.ndarray
    metered_energy_j: float
    unallocated_energy_j: float
    period_s: float
    sample_count: int
    room_names: list[str] = field(default_factory=list)
    step_s: float = math.nan

    @property
    def coverage(self) -> float:
        """Sampled fraction of the nominal step, ``period_s / step_s`` (1.0 when complete)."""
        return self.period_s / self.step_s


class EnergyEstimator:
    """Accumulate per-room energy over a control step from raw heat-meter samples.

    Parameters
    ----------
    room_names : list of str, length R
    design_mass_flow_kg_s : (R,) array
        Design mass flow of each room's panel, kg/s (positive, finite).
    step_s : float
        Nominal control step, s; only reported (``StepEnergy.step_s``, ``coverage``): the
        caller decides when a step ends by calling :meth:`close_step`.
    """

    def __init__(
        self, room_names: list[str], design_mass_flow_kg_s: np.ndarray, step_s: float
    ) -> None:
        if not room_names:
            raise ValueError("room_names must not be empty")
        if len(set(room_names)) != len(room_names):
            raise ValueError(f"room_names must be unique, got {room_names}")
        flows = _design_flows(design_mass_flow_kg_s)
        if flows.shape[0] != len(room_names):
            raise ValueError(
                f"design_mass_flow_kg_s has {flows.shape[0]} entries for {len(room_names)} rooms"
            )
        step_s = float(step_s)
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise ValueError(f"step_s must be positive and finite, got {step_s}")
        self.room_names = list(room_names)
        self.design_mass_flow_kg_s = flows
        self.step_s = step_s
        self._reset()

    def _reset(self) -> None:
        rooms = len(self.room_names)
        self._energy_j = np.zeros(rooms)
        self._open_s = np.zeros(rooms)
        self._metered_j = 0.0
        self._unallocated_j = 0.0
        self._period_s = 0.0
        self._count = 0

    @property
    def pending_period_s(self) -> float:
        """Sampled time accumulated since the last :meth:`close_step`, s."""
        return self._period_s

    def add_sample(self, meter_power_w: float, period_s: float, valve_open: np.ndarray) -> None:
        """Book one raw meter period.

        Parameters
        ----------
        meter_power_w : float
            Mean metered power over the period, W (signed).
        period_s : float
            Length of the meter period, s (positive).
        valve_open : (R,) bool array
            Valve states that held over the period (openings in [0, 1] accepted).

        Raises
        ------
        ValueError
            If the power is NaN or infinite (the caller flags the step), the period is not
            positive and finite, or ``valve_open`` has the wrong shape. Nothing is booked then.
        """
        period = float(period_s)
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period_s must be positive and finite, got {period_s}")
        power = allocate(meter_power_w, self.design_mass_flow_kg_s, valve_open)
        opening = _valve_opening(valve_open, len(self.room_names))
        metered_j = float(meter_power_w) * period
        self._energy_j += power * period
        self._open_s += opening * period
        self._metered_j += metered_j
        if not np.any(opening > 0.0):
            self._unallocated_j += metered_j
        self._period_s += period
        self._count += 1

    def close_step(self) -> StepEnergy:
        """Return the energy of the step accumulated so far and start a new step."""
        if self._period_s > 0.0:
            mean_power = self._energy_j / self._period_s
            duty = self._open_s / self._period_s
        else:
            mean_power = np.full(len(self.room_names), math.nan)
            duty = np.full(len(self.room_names), math.nan)
        result = StepEnergy(
            energy_j=self._energy_j.copy(),
            mean_power_w=mean_power,
            valve_duty=duty,
            metered_energy_j=self._metered_j,
            unallocated_energy_j=self._unallocated_j,
            period_s=self._period_s,
            sample_count=self._count,
            room_names=list(self.room_names),
            step_s=self.step_s,
        )
        self._reset()
        return result
