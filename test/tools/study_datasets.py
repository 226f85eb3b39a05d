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


def synthetic_dataset(weeks: int, seed: int = 0) -> Dataset:
    """A one-room data set of ``weeks`` weeks at 30 min: a first-order room driven by random
    ambient temperature, irradiance and heating energy, with noise (fits give real numbers)."""
    rng = np.random.default_rng(seed)
    step_s = 1800.0
    k = int(weeks * 7 * 24 * 3600 / step_s)
    hours = np.arange(k) * step_s / 3600.0
    ambient_c = 5.0 + 5.0 * np.sin(2 * np.pi * hours / 24.0) + rng.normal(0.0, 1.0, k)
    ghi_w_m2 = np.clip(600.0 * np.sin(2 * np.pi * (hours - 6.0) / 24.0), 0.0, None)
    energy_j = rng.uniform(0.0, 1.8e6, k)  # up to 1 kW over the step
    temperature_c = np.empty(k)
    temperature_c[0] = 20.0
    for i in range(1, k):
        temperature_c[i] = (
            temperature_c[i - 1]
            + 0.05 * (ambient_c[i - 1] - temperature_c[i - 1])
            + 1.5e-6 * energy_j[i - 1]
            + 5e-4 * ghi_w_m2[i - 1]
            + rng.normal(0.0, 0.02)
        )
    return Dataset(
        room_names=["a"],
        step_s=step_s,
        time_s=1.7e9 + np.arange(k) * step_s,
        temperature_c=temperature_c[:, None],
        ambient_c=ambient_c,
        ghi_w_m2=ghi_w_m2,
        energy_j=energy_j[:, None],
        duty=(energy_j / 1.8e6)[:, None],
        supply_c=np.full(k, 35.0),
        mode=np.ones(k, dtype=int),
    )
