"""The engine of the studies (``buildmpc_ros.tools.cluster``): a two-worker local cluster gives
the serial result, a killed worker loses no unit, an interrupted run resumes with only the
missing units, a scheduler that does not answer is one line and exit 2."""

from __future__ import annotations

import os
import signal
import socket

import numpy as np
import pytest
from study_datasets import synthetic_dataset

from buildmpc_ros.bags.dataset import save_dataset_csv
from buildmpc_ros.tools.cli import main
from buildmpc_ros.tools.cluster import Engine, UnitStore
from buildmpc_ros.tools.progress import UnitProgress
from buildmpc_ros.tools.study.data import training_weeks, week_index
from buildmpc_ros.tools.study.models import paper_models
from buildmpc_ros.tools.study.tasks import Task, fit_store, run_tasks, task_seed

SEED = 3
WEEKS = 5
SIZES = (1, 2)
REPETITIONS = 12  # 24 ARMAX fits of a few hundredths of a second each


@pytest.fixture(scope="module")
def study():
    """The data, week index and ARMAX tasks of a tiny study, and its serial result."""
    data = synthetic_dataset(WEEKS, seed=SEED)
    week = week_index(data)
    weeks = np.unique(week[week >= 0])
    model = paper_models(quick=True)["armax"]
    tasks = [
        Task(
            model,
            size,
            repetition,
            tuple(int(w) for w in training_weeks(weeks, size, repetition, SEED)),
            task_seed(SEED, repetition, size, model.name),
        )
        for repetition in range(REPETITIONS)
        for size in SIZES
    ]
    serial = run_tasks(tasks, data, week, Engine(jobs=1, progress=False))
    return data, week, tasks, serial


@pytest.fixture(scope="module")
def cluster():
    """A local cluster of two worker processes, shared by the tests (the one that kills a
    worker runs last; its nanny starts a new one). ``--jobs 2`` starts its own cluster in the
    tests of the commands."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as local:
        yield local


def _rows(records):
    """The records as fits.csv writes them (floats by repr: exact comparison), without the
    fit's wall time."""
    return [{k: repr(v) for k, v in r.csv_row().items() if k != "fit_time_s"} for r in records]


def test_serial_fits_are_real_and_all_computed(study):
    _, _, tasks, serial = study
    assert serial.computed_count == len(tasks)
    assert all(not r.failed and 0 < r.mse_c2 < 1 for r in serial.results)
    assert [r.key for r in serial.results] == [t.key for t in tasks]


def test_two_local_workers_give_exactly_the_serial_result(study, cluster):
    data, week, tasks, serial = study
    engine = Engine(scheduler=cluster.scheduler_address, progress=False)
    two = run_tasks(tasks, data, week, engine)
    assert two.computed_count == len(tasks)
    assert _rows(two.results) == _rows(serial.results)
    assert all(w > 0 for w in two.walls_s) and all(0 < c < 60 for c in two.cpu_s)


class InterruptedRunError(Exception):
    pass


def test_resume_after_an_interrupted_run_computes_only_the_missing_units(study, cluster, tmp_path):
    data, week, tasks, serial = study
    store = fit_store(tmp_path / "cache")
    stop_after = 5

    def interrupt(done: int) -> None:
        if done == stop_after:
            raise InterruptedRunError

    engine = Engine(scheduler=cluster.scheduler_address, progress=False)
    with pytest.raises(InterruptedRunError):
        run_tasks(tasks, data, week, engine, store, interrupt)
    assert len(list(store.folder.glob("*.json"))) == stop_after
    resumed = run_tasks(tasks, data, week, engine, store)
    assert resumed.computed_count == len(tasks) - stop_after
    assert _rows(resumed.results) == _rows(serial.results)
    again = run_tasks(tasks, data, week, Engine(jobs=1, progress=False), store)
    assert again.computed_count == 0 and _rows(again.results) == _rows(serial.results)
    fresh = run_tasks(tasks, data, week, Engine(jobs=1, resume=False, progress=False), store)
    assert fresh.computed_count == len(tasks)


def test_more_repetitions_compute_only_the_new_ones(study, tmp_path):
    data, week, tasks, serial = study
    store = fit_store(tmp_path / "cache")
    first = [t for t in tasks if t.repetition < REPETITIONS // 2]
    run_tasks(first, data, week, Engine(jobs=1, progress=False), store)
    extended = run_tasks(tasks, data, week, Engine(jobs=1, progress=False), store)
    assert extended.computed_count == len(tasks) - len(first)
    assert _rows(extended.results) == _rows(serial.results)


def test_a_unit_stored_with_other_data_is_not_reused(study, tmp_path):
    data, week, tasks, _ = study
    store = fit_store(tmp_path / "cache")
    run_tasks(tasks[:2], data, week, Engine(jobs=1, progress=False), store)
    other = synthetic_dataset(WEEKS, seed=SEED + 1)
    run = run_tasks(tasks[:2], other, week_index(other), Engine(jobs=1, progress=False), store)
    assert run.computed_count == 2


def test_unreadable_stored_unit_is_computed_again(tmp_path):
    store = UnitStore(tmp_path)
    store.save("k", {"x": float("nan")}, 1.5, 1.25)
    result, wall_s, cpu_s = store.load("k")
    assert np.isnan(result["x"]) and (wall_s, cpu_s) == (1.5, 1.25)
    store.path("k").write_text("{not json")
    assert store.load("k") is None


def test_a_scheduler_that_does_not_answer_is_one_line_and_exit_2(tmp_path, capsys):
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    data = tmp_path / "data.csv"
    save_dataset_csv(synthetic_dataset(3), data)
    argv = ["study", "--data", str(data), "--families", "armax", "--sizes", "1"]
    argv += ["--repetitions", "1", "--no-progress", "--output", str(tmp_path / "out")]
    assert main([*argv, "--scheduler", address]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert address in err and "no scheduler answers" in err


def test_progress_lines_without_a_terminal(capsys):
    with UnitProgress(4, "fits", line_every_s=0.0) as progress:
        progress.update()
        progress.update(3)
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith("fits 1/4 (25 %)") and "left" in lines[0]
    assert lines[-1].startswith("fits 4/4 (100 %)") and "done in" in lines[-1]


def test_a_worker_killed_mid_study_loses_no_unit(study, cluster):
    from distributed import default_client

    data, week, tasks, serial = study
    killed: list[int] = []

    def kill_a_busy_worker(done: int) -> None:
        if killed:
            return
        client = default_client()  # the engine's, while the study runs
        pids = client.run(os.getpid)
        # A worker that holds work at this moment (either one if neither does).
        busy = [address for address, keys in client.processing().items() if keys]
        address = (busy or sorted(pids))[0]
        os.kill(pids[address], signal.SIGKILL)
        killed.append(pids[address])

    engine = Engine(scheduler=cluster.scheduler_address, progress=False)
    run = run_tasks(tasks, data, week, engine, on_result=kill_a_busy_worker)
    assert killed, "no worker was killed"
    assert run.computed_count == len(tasks)
    assert _rows(run.results) == _rows(serial.results)
    survivors = engine_pids(cluster)
    assert killed[0] not in survivors and len(survivors) == 2


def engine_pids(cluster) -> set[int]:
    """Process ids of the cluster's workers now (a new one replaces a killed one)."""
    from distributed import Client

    with Client(cluster.scheduler_address, timeout=10) as client:
        client.wait_for_workers(2, timeout=60)
        return set(client.run(os.getpid).values())
