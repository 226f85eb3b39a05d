"""What runs on the workers of :mod:`buildmpc_ros.tools.cluster` (a module of its own because
it imports ``distributed``, which the command-line parser should not wait for)."""

from __future__ import annotations

from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from buildmpc_ros.tools.common import limit_worker_threads


class ThreadLimits(WorkerPlugin):
    """Limit torch and BLAS threads in every worker, also in one that replaces a worker that
    died (the scheduler sets its registered plugins up on each new worker)."""

    name = "buildmpc-thread-limits"

    def __init__(self, threads: int, uses_torch: bool) -> None:
        self.threads = int(threads)
        self.uses_torch = bool(uses_torch)

    def setup(self, worker: Any) -> None:
        limit_worker_threads(self.uses_torch, self.threads)
