"""Held-out evaluation of ``buildmpc compare``: training chunks without the evaluation's weather.

The weather is a typical year read periodically, so a training year and an evaluation
fortnight of another year still share weather hours (the same days of the year). The training
span is therefore cut where its typical-year hours meet those of an evaluation period (plus
its margin), and what is left is simulated chunk by chunk.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from buildmpc_ros.core.config import format_time
from buildmpc_ros.core.units import DAY_S, HOUR_S

if TYPE_CHECKING:
    from buildmpc_ros.tools.compare.options import CompareOptions


def weather_hours(start_s: float, end_s: float) -> np.ndarray:
    """Typical-year hours (index of the hourly sample, 0..8759) whose samples the weather of
    ``[start_s, end_s]`` is interpolated from: every hour the span touches and the next one.

    Returns
    -------
    (H,) int array, sorted, unique.
    """
    from buildmpc_ros.core.weather import typical_year_phase

    first = math.floor(start_s / HOUR_S) * HOUR_S
    grid = np.arange(first, end_s + HOUR_S + 1e-6, HOUR_S)
    return np.unique(np.floor(typical_year_phase(grid) / HOUR_S + 1e-9).astype(np.int64))


def held_out_chunks(
    span: Sequence[tuple[float, float]],
    evaluation: Sequence[tuple[float, float]],
    min_days: float,
) -> list[tuple[float, float]]:
    """The pieces of the training ``span`` whose weather hours are none of ``evaluation``'s.

    Parameters
    ----------
    span : sequence of (start_s, days)
        Training runs before the cut.
    evaluation : sequence of (start_s, end_s)
        Evaluation periods with their margin, UNIX s.
    min_days : float
        Pieces shorter than this are dropped, days.

    Returns
    -------
    list of (start_s, days), in time order.
    """
    excluded = np.unique(np.concatenate([weather_hours(a, b) for a, b in evaluation]))
    chunks: list[tuple[float, float]] = []
    for start_s, days in span:
        hours = start_s + HOUR_S * np.arange(math.ceil(days * DAY_S / HOUR_S))
        # An hour is usable when the samples at both of its ends are not held out.
        usable = ~np.isin(_hour_index(hours), excluded)
        usable &= ~np.isin(_hour_index(hours + HOUR_S), excluded)
        end_s = start_s + days * DAY_S
        for first, last in _runs(usable):
            begin = float(hours[first])
            length = min(float(hours[last]) + HOUR_S, end_s) - begin
            if length >= min_days * DAY_S - 1e-6:
                chunks.append((begin, length / DAY_S))
    if not chunks:
        raise ValueError(
            "no training data is left once the evaluation periods are held out; "
            "give a longer --train-days or another --train-start"
        )
    return chunks


def held_out_text(options: CompareOptions) -> str:
    """What the training data leaves out, in one sentence (report and ``results.json``)."""
    if options.train_weather:
        return (
            f"trained on another weather file ({Path(options.train_weather).name}), so no "
            "evaluation weather is in the training data"
        )
    spans = ", ".join(
        f"{format_time(a)[:10]} to {format_time(b)[:10]}" for a, b in options.evaluation_spans()
    )
    from buildmpc_ros.tools.compare.options import HOLDOUT_MARGIN_DAYS

    return (
        f"the typical-year days of the evaluation periods with {HOLDOUT_MARGIN_DAYS:g} days "
        f"either side ({spans}) are not in the training data"
    )


def _hour_index(time_s: np.ndarray) -> np.ndarray:
    from buildmpc_ros.core.weather import typical_year_phase

    return np.floor(typical_year_phase(time_s) / HOUR_S + 1e-9).astype(np.int64)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) indices of each run of True in ``mask``."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]
