"""What a core-loop run with a fault scenario showed, beyond its data set."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.faults.scenario import FaultScenario
from buildmpc_ros.core.types import Dataset


@dataclass
class FaultRecord:
    """What a run with faults showed, beyond its data set.

    Attributes
    ----------
    scenario : FaultScenario
    start_s : float
        Start of the run, UNIX s.
    windows_s : list of (float, float)
        ``(start, end)`` of each fault, UNIX s.
    raw_time_s : (S,) array
        Start of each raw step, UNIX s.
    valves_commanded, valves_applied : (S, R) bool arrays
        What the valve driver commanded and what the plant applied in each raw step.
    link_lost : (S,) bool array
        True in the raw steps whose command did not reach the plant.
    decision_time_s : (K,) array
        The control instants, UNIX s.
    controller_up : (K,) bool array
        False where no controller answered (it was down; the valve driver closed the valves).
    fallback_started, recovered : (K,) bool arrays
        The MPC's transitions (all False for controllers without a fallback).
    energy_mode : (K,) int array
        The mode of the RoomEnergy the controller got (the MPC decides for it; ``MODE_OFF``
        when there was none).
    quality : (K, R) uint8 array
        The room-state quality flags (``QUALITY_*``).
    truth : Dataset
        The run's data set with the true values: ``temperature_c`` the mean true air
        temperature over each step (ending at ``time_s[k]``), ``energy_j`` the true hydronic
        energy of the step starting there (the run's remainder in the last row), ``mode``
        the plant's mode of that step.
    solar_gain_w : (K, R) array
        Mean solar gain over the step starting at ``time_s[k]``, W.
    dropped_readings : dict of str to int
        Raw readings dropped by the sensor aggregation, per reason.
    log : list of (float, str, str, str)
        ``(time_s, level, node, text)``: the lines the nodes would log, once per episode.
    """

    scenario: FaultScenario
    start_s: float
    windows_s: list[tuple[float, float]]
    raw_time_s: np.ndarray
    valves_commanded: np.ndarray
    valves_applied: np.ndarray
    link_lost: np.ndarray
    decision_time_s: np.ndarray
    controller_up: np.ndarray
    fallback_started: np.ndarray
    recovered: np.ndarray
    energy_mode: np.ndarray
    quality: np.ndarray
    truth: Dataset
    solar_gain_w: np.ndarray
    dropped_readings: dict[str, int]
    log: list[tuple[float, str, str, str]]
