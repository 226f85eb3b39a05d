"""A synthetic history of two neighbouring rooms with first-order physics, for the model and
solver tests: random valve duties, a daily ambient and solar cycle, and noise."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, Dataset

STEP_S = 1800.0


def two_room_dataset(
    rows: int,
    seed: int = 0,
    *,
    room_names: tuple[str, str] = ("a", "b"),
    start_s: float = 1.6e9,
    ambient_mean_c: float = 5.0,
    ambient_swing_k: float = 5.0,
    ghi_peak_w_m2: float = 600.0,
    open_share: float = 0.5,
    power_w: tuple[float, float] = (1500.0, 1000.0),
    cooling_from_row: int | None = None,
    loss_per_step: float = 0.06,
    coupling_per_step: float = 0.03,
    solar_k_per_w_m2: float = 3e-4,
    heating_k_per_kwh: float | Callable[[float], float] = 1.2,
    noise_k: float = 0.005,
    initial_c: float = 21.0,
    supply_c: float = 35.0,
) -> Dataset:
    """Rows of ``STEP_S`` from ``start_s``; ambient ``ambient_mean_c`` ± ``ambient_swing_k``
    a day plus 1 K noise; a room's valve open ``open_share`` of the steps at a random duty,
    delivering ``power_w`` when open (negative from ``cooling_from_row`` on, in mode cooling);
    ``heating_k_per_kwh`` may depend on the ambient temperature (°C) of the step."""
    rng = np.random.default_rng(seed)
    t = start_s + STEP_S * np.arange(rows)
    hour = np.mod(t, 86400.0) / 3600.0
    ambient = (
        ambient_mean_c
        + ambient_swing_k * np.sin(2 * np.pi * (hour - 9) / 24)
        + rng.normal(0, 1, rows)
    )
    ghi = np.clip(ghi_peak_w_m2 * np.sin(np.pi * (hour - 6) / 12), 0, None)
    mode = np.full(rows, MODE_HEATING)
    if cooling_from_row is not None:
        mode[cooling_from_row:] = MODE_COOLING
    sign = np.where(mode == MODE_HEATING, 1.0, -1.0)[:, None]
    duty = rng.uniform(0, 1, (rows, 2)) * (rng.uniform(size=(rows, 2)) < open_share)
    energy = sign * duty * np.asarray(power_w) * STEP_S
    gain = heating_k_per_kwh if callable(heating_k_per_kwh) else lambda _: heating_k_per_kwh
    temp = np.zeros((rows, 2))
    temp[0] = initial_c
    for k in range(rows - 1):
        temp[k + 1] = (
            temp[k]
            + loss_per_step * (ambient[k + 1] - temp[k])
            + coupling_per_step * (temp[k, ::-1] - temp[k])
            + solar_k_per_w_m2 * ghi[k + 1]
            + gain(ambient[k + 1]) * energy[k] / 3.6e6
            + rng.normal(0, noise_k, 2)
        )
    first, second = room_names
    return Dataset(
        room_names=[first, second],
        step_s=STEP_S,
        time_s=t,
        temperature_c=temp,
        ambient_c=ambient,
        ghi_w_m2=ghi,
        energy_j=energy,
        duty=duty,
        supply_c=np.full(rows, supply_c),
        mode=mode,
        neighbours={first: [second], second: [first]},
    )
