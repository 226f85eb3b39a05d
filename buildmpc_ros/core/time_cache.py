"""Caches keyed by exact instants, kept small for a loop that moves forward in time.

The controller looks up the sun's elevation and the comfort bounds of every control instant
of its horizon, and computes them two days ahead on a miss. Kept whole, such a cache grows by
every instant of a deployment; :func:`make_room` drops what lies behind the instants asked
for, so that a node's memory stays flat over years.
"""

from __future__ import annotations

from typing import Any

from buildmpc_ros.core.units import DAY_S

#: How far behind the earliest instant asked for entries are kept, s (a day: the history
#: windows of the models reach a few hours back).
KEEP_BEHIND_S = DAY_S


def make_room(cache: dict[float, Any], earliest_s: float, incoming: int, max_entries: int) -> bool:
    """Before ``incoming`` new entries: drop the entries more than :data:`KEEP_BEHIND_S`
    before ``earliest_s``, and all of them if the cache would still exceed ``max_entries``.
    Returns whether the cache was emptied."""
    horizon_s = earliest_s - KEEP_BEHIND_S
    for time_s in [t for t in cache if t < horizon_s]:
        del cache[time_s]
    if len(cache) + incoming > max_entries:
        cache.clear()
        return True
    return False
