"""Resident memory of this process, from Linux ``/proc`` (standard library only: the solver
worker reads its baseline through this module)."""

from __future__ import annotations

import resource
import sys
from pathlib import Path


def _status_mb(key: str) -> float | None:
    """The ``key`` line of ``/proc/self/status`` (kB) in MB, None where unavailable."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, MB.

    Linux's ``VmHWM`` where available: ``ru_maxrss`` survives ``fork`` and ``exec``, so in a
    worker started by a large parent it would report the parent's peak, not the worker's.
    Elsewhere ``ru_maxrss`` (KiB on Linux, bytes on macOS).
    """
    peak = _status_mb("VmHWM:")
    if peak is not None:
        return peak
    scale = 1024.0**2 if sys.platform == "darwin" else 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / scale


def current_rss_mb() -> float | None:
    """Current resident set size, MB (Linux ``/proc``), None where unavailable."""
    return _status_mb("VmRSS:")


__all__ = ["current_rss_mb", "peak_rss_mb"]
