"""Figures of ``buildmpc compare``, like the paper's: trajectories, energy against degree solar
days, and summary bars."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig, format_time
from buildmpc_ros.core.types import Dataset
from buildmpc_ros.core.units import DAY_S, WEEK_S
from buildmpc_ros.tools.compare.analysis import DailySamples, DegreeDayAnalysis
from buildmpc_ros.tools.compare.options import BASELINE_YEAR, FIGURE_ROOM, PERIODS
from buildmpc_ros.tools.compare.summary import Summaries

_COLOURS = {
    BASELINE_YEAR: "lightsteelblue",
    "hysteresis": "tab:blue",
    "hysteresis_schedule": "tab:cyan",
    "armax": "tab:orange",
    "rf": "tab:green",
    "picnn": "tab:purple",
    "ficnn": "tab:pink",
    "oracle": "black",
}
_MARKERS = {
    BASELINE_YEAR: ".",
    "hysteresis": "o",
    "hysteresis_schedule": "s",
    "armax": "^",
    "rf": "v",
    "picnn": "D",
    "ficnn": "P",
    "oracle": "*",
}


@dataclass
class Figures:
    """The figure files of a comparison, for the report's links.

    Attributes
    ----------
    energy, bedroom : dict period -> Path
        Energy against degree solar days; :data:`FIGURE_ROOM` under every controller.
    runs : dict period -> controller -> Path
        Every room under one controller.
    window : dict period -> str
        The representative window of the trajectory figures, as text.
    summary : Path or None
        Bars of energy and violation.
    """

    energy: dict[str, Path] = field(default_factory=dict)
    bedroom: dict[str, Path] = field(default_factory=dict)
    runs: dict[str, dict[str, Path]] = field(default_factory=dict)
    window: dict[str, str] = field(default_factory=dict)
    summary: Path | None = None


def representative_window(start_s: float, days: float) -> tuple[float, float]:
    """The week shown in the trajectory figures: the second week of the period (the first
    holds the start-up from the plant's initial state), or the whole period if shorter than
    two weeks."""
    if days * DAY_S >= 2 * WEEK_S:
        return start_s + WEEK_S, start_s + 2 * WEEK_S
    return start_s, start_s + days * DAY_S


def window_text(window: tuple[float, float]) -> str:
    """The window as the figures' titles and the report write it (UTC, to the minute)."""
    return f"{format_time(window[0])[:16]} to {format_time(window[1])[:16]} UTC"


def rows_in_window(data: Dataset, start_s: float, end_s: float) -> Dataset:
    """The rows of ``data`` with ``start_s <= time_s < end_s``."""
    rows = (data.time_s >= start_s) & (data.time_s < end_s)
    return data.select(rows)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(figure: Any, path: Path) -> Path:
    plt = _pyplot()
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def plot_bedroom(
    runs: dict[str, Dataset],
    config: LoopConfig,
    room: str,
    window: tuple[float, float],
    path: Path,
    title: str,
) -> Path:
    """One room under every controller over ``window``: temperature with the comfort bounds,
    relative input, ambient temperature and GHI (the paper's experiment figures)."""
    import matplotlib.dates as mdates

    from buildmpc_ros.tools.report import comfort_bounds

    plt = _pyplot()
    figure, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True, height_ratios=[3, 2, 1.3, 1.3])
    weather = None
    for controller, data in runs.items():
        part = rows_in_window(data, *window)
        if len(part) == 0:
            continue
        when = (part.time_s * 1e3).astype("datetime64[ms]")
        index = part.room_index(room)
        colour = _COLOURS.get(controller)
        axes[0].plot(when, part.temperature_c[:, index], lw=1.1, color=colour, label=controller)
        axes[1].step(when, part.duty[:, index], where="post", lw=0.9, color=colour)
        if weather is None:
            weather = part
    if weather is not None:
        when = (weather.time_s * 1e3).astype("datetime64[ms]")
        lower, upper = comfort_bounds(weather, config.comfort)
        axes[0].step(when, lower[:, 0], "k--", where="post", lw=0.9, label="bounds")
        axes[0].step(when, upper[:, 0], "k--", where="post", lw=0.9)
        axes[2].plot(when, weather.ambient_c, color="tab:red", lw=1.0)
        axes[3].plot(when, weather.ghi_w_m2, color="tab:orange", lw=1.0)
    axes[0].set_ylabel(f"(a) {room} [°C]")
    axes[0].legend(loc="best", ncol=4, fontsize=8, framealpha=0.6)
    axes[1].set_ylabel("(b) relative input [-]")
    axes[1].set_ylim(-0.05, 1.05)
    axes[2].set_ylabel("(c) ambient [°C]")
    axes[3].set_ylabel("(d) GHI [W/m²]")
    locator = mdates.AutoDateLocator()
    axes[3].xaxis.set_major_locator(locator)
    axes[3].xaxis.set_major_formatter(mdates.ConciseDateFormatter(locator))
    for axis in axes:
        axis.grid(alpha=0.3)
    axes[0].set_title(title)
    return _save(figure, path)


def plot_energy(
    samples: dict[str, DailySamples],
    analyses: dict[str, DegreeDayAnalysis],
    period: str,
    path: Path,
) -> Path:
    """Daily energy against the degree solar days with each controller's regression line, one
    panel per scope (the paper's energy figures)."""
    plt = _pyplot()
    scopes = list(analyses)
    figure, axes = plt.subplots(1, len(scopes), figsize=(6.0 * len(scopes), 4.8), squeeze=False)
    label = "HDSD" if period == "heating" else "CDSD"
    for axis, scope in zip(axes[0], scopes, strict=True):
        analysis = analyses[scope]
        for controller in samples:
            dsd = analysis.dsd.get(controller, np.zeros(0))
            energy = samples[controller].energy_kwh[scope]
            if dsd.size == 0:
                continue
            colour, marker = _COLOURS.get(controller), _MARKERS.get(controller, "o")
            size = 8 if controller == BASELINE_YEAR else 22
            axis.scatter(dsd, energy, s=size, color=colour, marker=marker, label=controller)
            line = analysis.line_of(controller)
            if line is not None:
                xs = np.array([line.dsd_min, line.dsd_max])
                axis.plot(xs, line.energy_kwh(xs), color=colour)
        axis.set_xlabel(f"{label} [K·d] (solar ratio of {analysis.reference or 'none'})")
        axis.set_ylabel(f"daily {period} energy, {scope} [kWh]")
        axis.set_title(f"{period}: {scope}")
        axis.grid(alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(fontsize=8)
        else:
            axis.text(0.5, 0.5, "no complete day", ha="center", transform=axis.transAxes)
    return _save(figure, path)


def plot_summary(summaries: Summaries, controllers: Sequence[str], path: Path) -> Path:
    """Bars of period energy and comfort violation per controller and period."""
    plt = _pyplot()
    figure, axes = plt.subplots(2, 2, figsize=(11, 6.5), squeeze=False)
    for column, period in enumerate(PERIODS):
        names = [c for c in controllers if (c, period) in summaries]
        energy = [summaries[(c, period)].period_energy_kwh() for c in names]
        violation = [summaries[(c, period)].violation_kh for c in names]
        colours = [_COLOURS.get(c) for c in names]
        axes[0][column].bar(names, energy, color=colours)
        axes[0][column].set_ylabel(f"{period} energy [kWh]")
        axes[1][column].bar(names, violation, color=colours)
        axes[1][column].set_ylabel("comfort violation [K·h]")
        for axis in (axes[0][column], axes[1][column]):
            axis.tick_params(axis="x", rotation=30, labelsize=8)
            axis.grid(alpha=0.3, axis="y")
        axes[0][column].set_title(period)
    return _save(figure, path)


def plot_period(
    figures: Figures,
    period: str,
    runs: dict[str, Dataset],
    samples: dict[str, DailySamples],
    analyses: dict[str, DegreeDayAnalysis],
    config: LoopConfig,
    window: tuple[float, float],
    folder: Path,
) -> None:
    """Every figure of one period (energy, the figure room under every controller, every
    room under each controller), recorded in ``figures``."""
    from buildmpc_ros.tools.report import plot_run

    figures.energy[period] = plot_energy(samples, analyses, period, folder / f"energy_{period}.png")
    figures.window[period] = window_text(window)
    figures.bedroom[period] = plot_bedroom(
        runs,
        config,
        FIGURE_ROOM,
        window,
        folder / f"{FIGURE_ROOM}_{period}.png",
        f"{FIGURE_ROOM}, {period}, every controller",
    )
    figures.runs[period] = {}
    for controller, data in runs.items():
        part = rows_in_window(data, *window)
        if len(part) == 0:
            continue
        figures.runs[period][controller] = plot_run(
            part,
            config.comfort,
            folder / f"run_{period}_{controller}.png",
            title=f"{controller}, {period}, {figures.window[period]}",
        )


def remove_stale(folder: Path) -> None:
    """Figures of an earlier run with other controllers must not linger beside the new ones."""
    for pattern in ("run_*.png", f"{FIGURE_ROOM}_*.png", "energy_*.png", "summary.png"):
        for stale in folder.glob(pattern):
            stale.unlink()
