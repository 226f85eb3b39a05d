"""Progress bars for long runs (tqdm on stderr), counted in sim days."""

from __future__ import annotations

import sys

from buildmpc_ros.core.units import DAY_S


class SimProgress:
    """A tqdm bar advanced with ``update(done_s, total_s)``; silent if disabled or not a TTY."""

    def __init__(self, enabled: bool = True, desc: str = "") -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.desc = desc
        self._bar = None

    def __enter__(self) -> SimProgress:
        return self

    def update(self, done_s: float, total_s: float) -> None:
        if not self.enabled:
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=round(total_s / DAY_S, 2), unit="day", desc=self.desc)
        self._bar.n = round(done_s / DAY_S, 2)
        self._bar.refresh()

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.close()
