"""The benchmark's one timing loop and its statistics.

Every figure of wall time per call (scaling solves, loop runs, bag reads) comes from
:func:`time_calls`; the solver worker's per-instant records pool through :func:`median` and
:func:`percentile`, so every table uses the same definitions.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any


def _finite(values: Sequence[float | None]) -> list[float]:
    return [v for v in values if v is not None and math.isfinite(v)]


def median(values: Sequence[float | None]) -> float | None:
    """Median of the finite values, None if there are none."""
    finite = _finite(values)
    return statistics.median(finite) if finite else None


def percentile(values: Sequence[float | None], q: float) -> float | None:
    """``q``-th percentile (0-100, linear interpolation) of the finite values, or None."""
    finite = sorted(_finite(values))
    if not finite:
        return None
    position = (len(finite) - 1) * q / 100.0
    low, high = math.floor(position), math.ceil(position)
    return finite[low] + (finite[high] - finite[low]) * (position - low)


@dataclass(frozen=True)
class Timing:
    """Wall times of repeated calls and what the calls returned.

    Attributes
    ----------
    samples_s : tuple of float
        Wall time of each call, s, in call order.
    results : tuple
        The calls' return values, in call order.
    """

    samples_s: tuple[float, ...]
    results: tuple[Any, ...] = field(default=(), repr=False)

    @property
    def calls(self) -> int:
        return len(self.samples_s)

    @property
    def median_s(self) -> float | None:
        return median(self.samples_s)

    @property
    def p90_s(self) -> float | None:
        return percentile(self.samples_s, 90)

    @property
    def p99_s(self) -> float | None:
        return percentile(self.samples_s, 99)

    @property
    def max_s(self) -> float | None:
        return max(self.samples_s) if self.samples_s else None


def time_calls(
    fn: Callable[[Any], Any],
    repeat: int,
    *,
    prepare: Callable[[int], Any] | None = None,
    deadline: float | None = None,
    min_calls: int = 1,
) -> Timing:
    """Call ``fn`` up to ``repeat`` times, timing each call (and only it) with ``perf_counter``.

    Parameters
    ----------
    fn : callable (argument) -> result
        The timed call; its argument is ``prepare(index)``, or the call's index (0, 1, ...).
    repeat : int
        Most calls made.
    prepare : callable (index) -> argument, optional
        Untimed work before each call (building the next problem of a closed loop, say).
    deadline : float, optional
        ``time.perf_counter()`` value after which no further call starts, once ``min_calls``
        calls are made (a wall-time budget that still yields a usable sample).
    min_calls : int
        Calls made whatever the deadline.
    """
    samples: list[float] = []
    results: list[Any] = []
    for index in range(repeat):
        argument = index if prepare is None else prepare(index)
        start = time.perf_counter()
        results.append(fn(argument))
        samples.append(time.perf_counter() - start)
        if deadline is not None and index + 1 >= min_calls and time.perf_counter() > deadline:
            break
    return Timing(tuple(samples), tuple(results))


__all__ = ["Timing", "median", "percentile", "time_calls"]
