"""The engine of the studies: independent units of work on ``dask.distributed``, each result
stored under its key so that a rerun computes only what is missing.

``study``, ``compare``, ``faults`` and ``validate`` describe their work as units, each a pure
function of its inputs (configuration, seed, data digest) with a key made from them
(:func:`buildmpc_ros.tools.common.digest`). :func:`run_units` runs the units that are not
stored yet: in this process (``--jobs 1``), on a local cluster of ``--jobs`` worker
processes, or on an existing cluster (``--scheduler ADDRESS``). ``faults`` stores none: each
run's fault record holds every raw step, so an interrupted fault study runs again from the
start. The data the units share are sent to the workers once (scatter), a worker that dies
has its units run elsewhere, and every worker runs torch and BLAS on ``--worker-threads``
threads (1: the same numbers on any number of workers).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from buildmpc_ros.tools.common import torch_threads
from buildmpc_ros.tools.progress import UnitProgress

#: Seconds to wait for a ``--scheduler`` to answer before giving up.
CONNECT_TIMEOUT_S = 5.0
#: Times a unit that raised is tried again (a unit on a worker that died is rescheduled by
#: the scheduler itself, without counting against this).
RETRIES = 2


@dataclass(frozen=True)
class Engine:
    """Where the units run and what is reused.

    Attributes
    ----------
    jobs : int
        Worker processes of the local cluster (1: this process, no cluster).
    scheduler : str or None
        Address of an existing scheduler (``tcp://host:8786``); ``jobs`` is ignored then.
    resume : bool
        Reuse the stored results of units (False: compute every unit again).
    progress : bool
        Report progress on stderr.
    worker_threads : int
        torch and BLAS threads per worker (1 makes the results independent of the workers).
    """

    jobs: int = 1
    scheduler: str | None = None
    resume: bool = True
    progress: bool = True
    worker_threads: int = 1

    @classmethod
    def from_args(cls, args: argparse.Namespace, jobs: int, progress: bool = True) -> Engine:
        """The engine of a command's parsed options (see :func:`add_engine_arguments`)."""
        threads = int(getattr(args, "worker_threads", 1) or 1)
        if threads < 1:
            raise ValueError(f"--worker-threads must be >= 1, got {threads}")
        return cls(
            jobs=int(jobs),
            scheduler=getattr(args, "scheduler", None),
            resume=bool(getattr(args, "resume", True)),
            progress=progress,
            worker_threads=threads,
        )

    @property
    def local_serial(self) -> bool:
        """Whether the units run in this process (``--jobs 1``, no scheduler)."""
        return self.scheduler is None and self.jobs <= 1

    def describe(self) -> str:
        """ "scheduler tcp://…", "2 local workers" or "this process", for the logs."""
        if self.scheduler is not None:
            return f"scheduler {self.scheduler}"
        return "this process" if self.jobs <= 1 else f"{self.jobs} local workers"


def add_engine_arguments(parser: argparse.ArgumentParser, resume_help: str | None) -> None:
    """``--scheduler``, ``--worker-threads`` and, with a ``resume_help``, ``--resume`` /
    ``--no-resume`` (each command declares its own ``--jobs``)."""
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the units on this dask.distributed scheduler (e.g. tcp://host:8786) instead "
        "of local worker processes; workers need this package and the cache folder",
    )
    if resume_help is not None:
        parser.add_argument(
            "--resume",
            action=argparse.BooleanOptionalAction,
            default=True,
            help=resume_help + " (default: on; --no-resume computes every unit again)",
        )
    parser.add_argument(
        "--worker-threads",
        type=int,
        default=1,
        help="torch and BLAS threads per worker (default 1: results independent of --jobs)",
    )


@contextmanager
def open_client(engine: Engine, uses_torch: bool = False) -> Iterator[Any]:
    """A ``dask.distributed`` client: of a local cluster of ``engine.jobs`` worker processes
    (one thread each), or of the existing cluster at ``engine.scheduler``.

    Raises
    ------
    ValueError
        When the scheduler does not answer within :data:`CONNECT_TIMEOUT_S`.
    """
    from distributed import Client, LocalCluster

    from buildmpc_ros.tools.cluster_worker import ThreadLimits

    with ExitStack() as stack:
        if engine.scheduler is not None:
            try:
                client = Client(engine.scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as error:
                reason = str(error).splitlines()[0] if str(error) else type(error).__name__
                raise ValueError(
                    f"--scheduler {engine.scheduler}: no scheduler answers "
                    f"within {CONNECT_TIMEOUT_S:g} s ({reason})"
                ) from None
            stack.callback(client.close)
        else:
            cluster = LocalCluster(
                n_workers=engine.jobs,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
                # Workers start with the limits already set: BLAS reads these at import.
                env={"OMP_NUM_THREADS": str(engine.worker_threads)},
            )
            stack.callback(cluster.close)
            client = Client(cluster)
            stack.callback(client.close)
        client.register_plugin(ThreadLimits(engine.worker_threads, uses_torch))
        yield client


class UnitStore:
    """The stored results of one kind of unit: one JSON file per key in ``folder``.

    ``encode`` turns a result into JSON types and ``decode`` back; JSON (not pickle) so that
    a stored file can only ever give data. Files are written whole (to a temporary name, then
    renamed) so that an interrupted run leaves no half-written result.
    """

    def __init__(
        self,
        folder: Path,
        encode: Callable[[Any], Any] = lambda result: result,
        decode: Callable[[Any], Any] = lambda stored: stored,
    ) -> None:
        self.folder = Path(folder)
        self.encode = encode
        self.decode = decode

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def load(self, key: str) -> tuple[Any, float, float] | None:
        """(result, wall seconds, CPU seconds of its unit) stored under ``key``, None if there
        is none (CPU NaN if it was not recorded)."""
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
            cpu_s = stored.get("cpu_s")
            return (
                self.decode(stored["result"]),
                float(stored["wall_s"]),
                math.nan if cpu_s is None else float(cpu_s),
            )
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            return None  # unreadable (another version of the unit): computed again

    def save(self, key: str, result: Any, wall_s: float, cpu_s: float = math.nan) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.path(key)
        partial = path.with_name(f".{path.name}.{os.getpid()}")
        # NaN stays NaN (Python's JSON reads it back), so a stored result is the computed one.
        payload = {
            "key": key,
            "wall_s": float(wall_s),
            "cpu_s": float(cpu_s),
            "result": self.encode(result),
        }
        partial.write_text(json.dumps(payload), encoding="utf-8")
        partial.replace(path)


@dataclass
class UnitRun:
    """What :func:`run_units` did.

    Attributes
    ----------
    results : list
        The result of each unit, in the order of the units.
    walls_s : list of float
        Wall time of each unit where it ran (also for a stored one: when it was computed), s.
    cpu_s : list of float
        CPU time of the thread that ran each unit, s (with one torch and BLAS thread, the
        time on a core of its own; NaN where not recorded).
    computed : list of bool
        Whether each unit was computed by this run (False: taken from the store).
    """

    results: list[Any]
    walls_s: list[float]
    computed: list[bool] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)

    @property
    def computed_count(self) -> int:
        return sum(self.computed)


def timed_unit(function: Callable[..., Any], unit: Any, **shared: Any) -> tuple[Any, float, float]:
    """``function(unit, **shared)``, its wall time and its thread's CPU time in seconds (runs
    on a worker; on a machine with other work the CPU time is the fairer measure)."""
    started_s, started_cpu_s = time.perf_counter(), time.thread_time()
    result = function(unit, **shared)
    return result, time.perf_counter() - started_s, time.thread_time() - started_cpu_s


def run_units(
    function: Callable[..., Any],
    units: Sequence[Any],
    keys: Sequence[str],
    engine: Engine,
    *,
    shared: dict[str, Any] | None = None,
    store: UnitStore | None = None,
    desc: str = "units",
    uses_torch: bool = False,
    on_result: Callable[[int], None] | None = None,
) -> UnitRun:
    """``[function(u, **shared) for u in units]`` on the engine, each unit once.

    Units whose key is in ``store`` are not run (with ``engine.resume``); every computed
    result is stored as soon as it arrives, so an interrupted run keeps what it finished.
    The units are submitted in their order (put the longest first); ``shared`` (e.g. the data
    set) goes to every worker once. ``on_result(done)`` is called after each stored result.

    ``function`` must be a module-level function of the package (workers import it) and give
    the same result for the same unit wherever it runs.
    """
    if len(set(keys)) != len(keys):
        raise ValueError("run_units: two units have the same key")
    shared = dict(shared or {})
    results: list[Any] = [None] * len(units)
    walls_s = [0.0] * len(units)
    cpu_s = [math.nan] * len(units)
    computed = [False] * len(units)
    todo = []
    for index, key in enumerate(keys):
        stored = store.load(key) if (store is not None and engine.resume) else None
        if stored is None:
            todo.append(index)
        else:
            results[index], walls_s[index], cpu_s[index] = stored
    run = UnitRun(results, walls_s, computed, cpu_s)
    if not todo:
        return run

    def accept(index: int, result: Any, wall_s: float, unit_cpu_s: float, done: int) -> None:
        results[index], walls_s[index], computed[index] = result, wall_s, True
        cpu_s[index] = unit_cpu_s
        if store is not None:
            store.save(keys[index], result, wall_s, unit_cpu_s)
        progress.update()
        if on_result is not None:
            on_result(done)

    with UnitProgress(len(todo), desc, engine.progress) as progress:
        if engine.local_serial:
            # The workers' thread limits, here; the contexts restore this process's threads.
            from threadpoolctl import threadpool_limits

            with (
                threadpool_limits(limits=engine.worker_threads),
                torch_threads(engine.worker_threads, needed=uses_torch),
            ):
                for done, index in enumerate(todo, start=1):
                    accept(index, *timed_unit(function, units[index], **shared), done)
            return run
        with open_client(engine, uses_torch) as client:
            _run_on_cluster(client, function, units, keys, todo, shared, desc, accept)
    return run


def _run_on_cluster(
    client: Any,
    function: Callable[..., Any],
    units: Sequence[Any],
    keys: Sequence[str],
    todo: Sequence[int],
    shared: dict[str, Any],
    desc: str,
    accept: Callable[[int, Any, float, float, int], None],
) -> None:
    from distributed import as_completed

    # Replicated on every worker: one that dies takes no copy of the data with it.
    scattered = client.scatter(shared, broadcast=True) if shared else {}
    futures, index_of = [], {}
    for rank, index in enumerate(todo):
        future = client.submit(
            timed_unit,
            function,
            units[index],
            **scattered,
            key=f"{desc}-{keys[index]}",
            retries=RETRIES,
            # The scheduler otherwise prefers the newest; these keep the order given.
            priority=len(todo) - rank,
        )
        futures.append(future)
        index_of[future.key] = index
    try:
        for done, future in enumerate(as_completed(futures), start=1):
            result, wall_s, unit_cpu_s = future.result()
            accept(index_of[future.key], result, wall_s, unit_cpu_s, done)
    except BaseException:
        client.cancel(futures)
        raise


__all__ = [
    "CONNECT_TIMEOUT_S",
    "Engine",
    "UnitRun",
    "UnitStore",
    "add_engine_arguments",
    "open_client",
    "run_units",
]
