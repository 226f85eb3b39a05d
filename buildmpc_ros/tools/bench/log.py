"""Progress lines on stderr and tables on stdout: the benchmark's one output channel."""

from __future__ import annotations

import sys
import time


class Log:
    """Progress lines on stderr (timestamped), tables on stdout."""

    def __init__(self, progress: bool = True) -> None:
        self.progress = progress
        self.start = time.monotonic()

    def info(self, text: str) -> None:
        print(f"[{time.monotonic() - self.start:7.1f} s] {text}", file=sys.stderr, flush=True)

    @staticmethod
    def out(text: str = "") -> None:
        print(text, flush=True)


__all__ = ["Log"]
