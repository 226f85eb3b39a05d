"""Pulse-width modulation of duty cycles onto on/off valves.

A controller computes one duty cycle per room and control step (the fraction of the step the
valve is open, 0..1). The valves are on/off and are switched on a raw time grid (1 min), so
within each control period a valve is opened for a whole number of raw steps, at the start of
the period, and then closed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Solvers return bounds to within their tolerance; values this close to [0, 1] are clipped.
DUTY_TOLERANCE = 1e-9


@dataclass(frozen=True)
class PwmConfig:
    """Timing of the pulse-width modulation.

    Attributes
    ----------
    period_s : float
        PWM period, the control step, s (e.g. 1800).
    raw_step_s : float
        Switching grid, s (e.g. 60); ``period_s`` must be a whole multiple of it.
    min_on_s : float
        Shortest allowed opening, s (0 disables). Rounded up to whole raw steps.
    min_off_s : float
        Shortest allowed closing within a period, s (0 disables). Rounded up to whole raw
        steps.
    """

    period_s: float = 1800.0
    raw_step_s: float = 60.0
    min_on_s: float = 0.0
    min_off_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("period_s", "raw_step_s"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value}")
        ratio = self.period_s / self.raw_step_s
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"period_s ({self.period_s}) must be a whole multiple of raw_step_s "
                f"({self.raw_step_s})"
            )
        for name in ("min_on_s", "min_off_s"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value}")
        if self.min_on_steps + self.min_off_steps > self.steps:
            raise ValueError(
                f"min_on_s ({self.min_on_s}) and min_off_s ({self.min_off_s}), rounded up to "
                f"raw steps of {self.raw_step_s} s, do not fit into period_s ({self.period_s})"
            )

    @property
    def steps(self) -> int:
        """Raw steps per period."""
        return int(round(self.period_s / self.raw_step_s))

    @property
    def min_on_steps(self) -> int:
        return _whole_steps(self.min_on_s, self.raw_step_s)

    @property
    def min_off_steps(self) -> int:
        return _whole_steps(self.min_off_s, self.raw_step_s)


def _whole_steps(duration_s: float, raw_step_s: float) -> int:
    # Round up, with a little slack so that 120 s / 60 s is 2 and not 3 after rounding error.
    return int(math.ceil(duration_s / raw_step_s - 1e-9))


def _check_duty(duty: float) -> float:
    value = float(duty)
    if not math.isfinite(value) or value < -DUTY_TOLERANCE or value > 1.0 + DUTY_TOLERANCE:
        raise ValueError(f"duty must be finite and in [0, 1], got {duty}")
    return min(max(value, 0.0), 1.0)


def on_steps(duty: float, config: PwmConfig) -> int:
    """Number of raw steps the valve is open within one period for ``duty``.

    The on-time ``duty * period_s`` is rounded to the nearest raw step (halves round up), so
    the realised on-time is within half a raw step of the commanded one. Then the minimum
    times are applied, in whole raw steps:

    - an on-time shorter than ``min_on_s`` becomes 0 or ``min_on_s``, whichever is closer
      (a tie opens the valve);
    - an off-time shorter than ``min_off_s`` becomes 0 (valve open the whole period) or
      ``min_off_s``, whichever is closer (a tie keeps the valve closed for ``min_off_s``).

    With minimum times the realised on-time can therefore differ from the commanded one by up
    to half the larger minimum time.

    Raises
    ------
    ValueError
        If ``duty`` is not finite or outside [0, 1] (values within ``DUTY_TOLERANCE`` of the
        range are clipped).
    """
    value = _check_duty(duty)
    steps = config.steps
    count = int(math.floor(value * steps + 0.5))
    count = min(max(count, 0), steps)
    min_on = config.min_on_steps
    if 0 < count < min_on:
        count = min_on if 2 * count >= min_on else 0
    min_off = config.min_off_steps
    off = steps - count
    if 0 < off < min_off:
        count = steps - min_off if 2 * off >= min_off else steps
    return count


def pwm_schedule(duty: float, config: PwmConfig) -> np.ndarray:
    """Valve states over one period for ``duty``: open first, then closed.

    Parameters
    ----------
    duty : float
        Commanded open fraction, 0..1.
    config : PwmConfig

    Returns
    -------
    (config.steps,) bool array
        Entry ``k`` is the valve state over raw step ``[k, k+1) * raw_step_s`` of the period.
        The number of open steps is :func:`on_steps`.
    """
    return np.arange(config.steps) < on_steps(duty, config)


class PwmDriver:
    """Per-room PWM driver: holds the current schedules and answers which valves are open.

    Semantics of lost or late commands: a schedule is valid only for its own period
    ``[period_start_s, period_start_s + period_s)``. Outside every stored period (before the
    first command, or after a period ends without a new command) all valves are **closed**:
    closed is the safe state in both heating and cooling, and the supervisory layer flags the
    missing command. When periods overlap (a new command before the previous period ended),
    the most recent command that covers the instant wins, so a command issued just before its
    period starts does not cut the running period short.

    Parameters
    ----------
    room_names : list of str, length R
    config : PwmConfig
    """

    def __init__(self, room_names: list[str], config: PwmConfig) -> None:
        if not room_names:
            raise ValueError("room_names must not be empty")
        if len(set(room_names)) != len(room_names):
            raise ValueError(f"room_names must be unique, got {room_names}")
        self.room_names = list(room_names)
        self.config = config
        # The two most recent commands, oldest first: (period_start_s, (R, steps) schedule).
        self._commands: list[tuple[float, np.ndarray]] = []

    def set_duty(self, duty: np.ndarray, period_start_s: float) -> None:
        """Set the duty cycles of the period starting at ``period_start_s``.

        Parameters
        ----------
        duty : (R,) array
            Open fraction per room, 0..1.
        period_start_s : float
            Start of the period, s.

        Raises
        ------
        ValueError
            On a wrong shape, a duty outside [0, 1] or a non-finite start; the previous
            schedule is kept then.
        """
        duty = np.asarray(duty, dtype=float)
        rooms = len(self.room_names)
        if duty.shape != (rooms,):
            raise ValueError(f"duty must have shape ({rooms},), got {duty.shape}")
        start = float(period_start_s)
        if not math.isfinite(start):
            raise ValueError(f"period_start_s must be finite, got {period_start_s}")
        schedule = np.stack([pwm_schedule(d, self.config) for d in duty])
        self._commands = [*self._commands[-1:], (start, schedule)]

    def schedule(self, time_s: float) -> np.ndarray | None:
        """The (R, steps) schedule in force at ``time_s``, or None if no command covers it."""
        for start, schedule in reversed(self._commands):
            index = self._index(start, time_s)
            if index is not None:
                return schedule
        return None

    def active(self, time_s: float) -> bool:
        """True if a command covers ``time_s``."""
        return self.schedule(time_s) is not None

    def valve_states(self, time_s: float) -> np.ndarray:
        """Valve commands for the raw step starting at ``time_s``.

        Returns
        -------
        (R,) bool array
            True: open. All False when no command covers ``time_s``.
        """
        time_s = float(time_s)
        if not math.isfinite(time_s):
            raise ValueError(f"time_s must be finite, got {time_s}")
        for start, schedule in reversed(self._commands):
            index = self._index(start, time_s)
            if index is not None:
                return schedule[:, index].copy()
        return np.zeros(len(self.room_names), dtype=bool)

    def _index(self, start_s: float, time_s: float) -> int | None:
        # A small slack absorbs float error in stamps that sit on the raw grid.
        position = (time_s - start_s) / self.config.raw_step_s + 1e-6
        index = int(math.floor(position))
        if position < 0.0 or index >= self.config.steps:
            return None
        return index
