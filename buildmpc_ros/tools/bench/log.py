"""Progress lines on stderr and tables on stdout: the benchmark's one output channel."""

from __future__ import annotations

import sys
import time


class Log:
    """Progress lines on stderr (timestamped), tables on stdout (also kept in ``lines``:
    the printed report, for ``--output``)."""

    def __init__(self, progress: bool = True) -> None:
        self.progress = progress
        self.start = time.monotonic()
        self.lines: list[str] = []

    def info(self, text: str) -> None:
        print(f"[{time.monotonic() - self.start:7.1f} s] {text}", file=sys.stderr, flush=True)

    def out(self, text: str = "") -> None:
        self.lines.append(text)
        print(text, flush=True)


__all__ = ["Log"]
