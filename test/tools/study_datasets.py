"""Data sets for the study tests: one room, constant values, rows at the given instants."""

from __future__ import annotations

import numpy as np

from buildmpc_ros.core.types import Dataset


def constant_dataset(time_s: np.ndarray) -> Dataset:
    """A one-room data set with a row at each of ``time_s`` (shape (K,), s), all values fixed."""
    k = time_s.size
    return Dataset(
        room_names=["a"],
        step_s=1800.0,
        time_s=time_s,
        temperature_c=np.full((k, 1), 21.0),
        ambient_c=np.zeros(k),
        ghi_w_m2=np.zeros(k),
        energy_j=np.zeros((k, 1)),
        duty=np.zeros((k, 1)),
        supply_c=np.full(k, 30.0),
        mode=np.ones(k, dtype=int),
    )
