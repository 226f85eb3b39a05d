"""KPIs and figures of a closed-loop run, computed from its data set (what the meters said)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from buildmpc_ros.core.comfort import ComfortSchedule
from buildmpc_ros.core.metrics import RunKpis
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, Dataset


def comfort_bounds(data: Dataset, comfort: ComfortSchedule) -> tuple[np.ndarray, np.ndarray]:
    """Comfort bounds (K, R) at each sample of ``data`` for the mode that held then."""
    lower = np.full(len(data), np.nan)
    upper = np.full(len(data), np.nan)
    for mode in (MODE_HEATING, MODE_COOLING):
        rows = data.mode == mode
        if rows.any():
            lower[rows], upper[rows] = comfort.bounds(data.time_s[rows], mode)
    # Rows with the system off: comfort is judged on the bounds of the season around them.
    off = ~np.isfinite(lower)
    if off.any():
        season = (
            MODE_HEATING
            if (data.mode == MODE_HEATING).sum() >= (data.mode == MODE_COOLING).sum()
            else MODE_COOLING
        )
        lower[off], upper[off] = comfort.bounds(data.time_s[off], season)
    rooms = len(data.room_names)
    return np.repeat(lower[:, None], rooms, 1), np.repeat(upper[:, None], rooms, 1)


def run_kpis(data: Dataset, comfort: ComfortSchedule) -> RunKpis:
    """Energy per room (heating, cooling) and comfort against the schedule's bounds.

    The temperature of row k is the mean over the step ending at ``time_s[k]``; the energy of
    row k is that of the step starting there (see :class:`Dataset`).
    """
    lower, upper = comfort_bounds(data, comfort)
    energy = np.where(np.isfinite(data.energy_j), data.energy_j, 0.0)
    return RunKpis.from_run(
        data.room_names, data.time_s, data.temperature_c, lower, upper, energy, data.step_s
    )


def plot_run(
    data: Dataset,
    comfort: ComfortSchedule,
    path: str | Path,
    title: str,
    limits: tuple[np.ndarray, np.ndarray] | None = None,
) -> Path:
    """A figure like the paper's experiment figures, as PNG.

    Panels: (a) room temperatures with the comfort bounds (dashed) and, if given, ``limits``
    (dotted: e.g. the hysteresis band, as in the paper's baseline figure), (b) relative
    control input (valve duty), (c) ambient temperature, (d) global horizontal irradiance.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.dates as mdates
    import matplotlib.pyplot as plt

    when = (data.time_s * 1e3).astype("datetime64[ms]")
    lower, upper = comfort_bounds(data, comfort)
    figure, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True, height_ratios=[3, 2, 1.3, 1.3])
    for index, room in enumerate(data.room_names):
        axes[0].plot(when, data.temperature_c[:, index], lw=1.2, label=room)
        axes[1].step(when, data.duty[:, index], where="post", lw=1.0, label=room)
    lower_line = lower[:, 0] if lower.ndim == 2 else lower
    upper_line = upper[:, 0] if upper.ndim == 2 else upper
    axes[0].step(when, lower_line, "k--", where="post", lw=0.9, label="bounds")
    axes[0].step(when, upper_line, "k--", where="post", lw=0.9)
    if limits is not None:
        axes[0].step(when, limits[0], ":", color="0.35", where="post", lw=1.1, label="hysteresis")
        axes[0].step(when, limits[1], ":", color="0.35", where="post", lw=1.1)
    axes[0].set_ylabel("(a) room temperature [°C]")
    axes[0].legend(loc="upper right", ncol=4, fontsize=8)
    axes[1].set_ylabel("(b) relative input [-]")
    axes[1].set_ylim(-0.05, 1.05)
    axes[2].plot(when, data.ambient_c, color="tab:red", lw=1.0)
    axes[2].set_ylabel("(c) ambient [°C]")
    axes[3].plot(when, data.ghi_w_m2, color="tab:orange", lw=1.0)
    axes[3].set_ylabel("(d) GHI [W/m²]")
    locator = mdates.AutoDateLocator(minticks=4, maxticks=10)
    axes[3].xaxis.set_major_locator(locator)
    axes[3].xaxis.set_major_formatter(mdates.ConciseDateFormatter(locator))
    axes[3].set_xlabel("time (UTC)")
    for axis in axes:
        axis.grid(alpha=0.3)
    axes[0].set_title(title)
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
