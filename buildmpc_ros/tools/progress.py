"""Progress of long runs on stderr: sim days of a simulation, units of work of a study."""

from __future__ import annotations

import sys
import time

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


class UnitProgress:
    """Progress of independent units of work: done / total, rate and time left.

    On a terminal a tqdm bar (which shows the rate and the estimate); elsewhere (a log file, a
    batch job) a plain line on stderr every ``line_every_s`` seconds and one at the end, since
    a bar's carriage returns make a log unreadable.
    """

    def __init__(
        self, total: int, desc: str = "", enabled: bool = True, line_every_s: float = 30.0
    ) -> None:
        self.total = int(total)
        self.desc = desc
        self.done = 0
        self.enabled = enabled and self.total > 0
        self.line_every_s = float(line_every_s)
        self._started_s = time.monotonic()
        self._last_line_s = self._started_s
        self._bar = None
        if self.enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=desc, unit="unit")

    def __enter__(self) -> UnitProgress:
        return self

    def update(self, count: int = 1) -> None:
        """``count`` more units are done."""
        self.done += count
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(count)
            return
        now = time.monotonic()
        if now - self._last_line_s >= self.line_every_s:
            self._last_line_s = now
            print(self.line(now), file=sys.stderr, flush=True)

    def line(self, now_s: float | None = None) -> str:
        """The plain progress line: "fits 12/40 (30 %), 5.2/min, about 5 min left"."""
        elapsed_s = (time.monotonic() if now_s is None else now_s) - self._started_s
        rate_per_s = self.done / elapsed_s if elapsed_s > 0 else 0.0
        text = f"{self.desc} {self.done}/{self.total} ({100 * self.done / self.total:.0f} %)"
        if rate_per_s > 0:
            text += f", {60 * rate_per_s:.3g}/min"
            if self.done < self.total:
                text += f", about {_duration((self.total - self.done) / rate_per_s)} left"
            else:
                text += f", done in {_duration(elapsed_s)}"
        return text.strip()

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self.enabled and self.done:
            print(self.line(), file=sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    """A duration as people say it: "40 s", "12 min", "3.5 h"."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
