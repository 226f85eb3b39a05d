"""``buildmpc bench``'s parts: the timing helper, the records' JSON and the lean worker."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from buildmpc_ros.tools.bench.records import (
    LoopRun,
    ObjectiveDifference,
    ScalingPoint,
)
from buildmpc_ros.tools.bench.timing import median, percentile, time_calls


def test_time_calls_times_only_the_call_and_keeps_results():
    prepared = []

    def prepare(index):
        time.sleep(0.02)  # untimed
        prepared.append(index)
        return index * 10

    timing = time_calls(lambda x: x + 1, 4, prepare=prepare)
    assert prepared == [0, 1, 2, 3]
    assert timing.results == (1, 11, 21, 31)
    assert timing.calls == 4
    assert all(0 <= s < 0.01 for s in timing.samples_s)
    assert timing.median_s <= timing.p90_s <= timing.p99_s <= timing.max_s


def test_time_calls_stops_at_the_deadline_after_min_calls():
    timing = time_calls(lambda _: time.sleep(0.01), 50, deadline=time.perf_counter(), min_calls=2)
    assert timing.calls == 2
    assert time_calls(lambda _: None, 0).median_s is None


def test_statistics_skip_missing_values():
    assert median([3.0, None, float("nan"), 1.0]) == 2.0
    assert percentile([0.0, 10.0], 90) == pytest.approx(9.0)
    assert percentile([], 50) is None


def test_records_keep_the_json_keys():
    assert set(
        ObjectiveDifference("a", "osqp", "cvxopt", 0.0, 1, 0.0, 0.0, 1.0, -1.0).to_json()
    ) == {
        "family",
        "solver",
        "reference",
        "input_weight",
        "pairs",
        "reference_objective_median",
        "median_abs",
        "max",
        "min",
    }
    skipped = ScalingPoint(100, 48)
    skipped.cvxopt.skipped = "too big"
    assert skipped.to_json()["cvxopt"] == {"skipped": "too big"}
    assert skipped.to_json()["duties"] == 4800
    assert "objective_max_abs_rel_diff" not in skipped.to_json()
    core = LoopRun("hysteresis", "core simulate", 1.0, 1.0, [1.0], 86400.0, 365.0, True)
    assert "lost_commands" not in core.to_json() and "solve_median_s" not in core.to_json()
    mpc = LoopRun("MPC", "core simulate", 1.0, 1.0, [1.0], 1.0, 1.0, True, fallbacks=0)
    assert mpc.to_json()["solve_median_s"] is None and mpc.to_json()["fallbacks"] == 0


def test_worker_module_imports_no_numpy_or_rclpy():
    # Its baseline memory is the interpreter's: importing it must not pull the libraries in.
    code = (
        "import sys, buildmpc_ros.tools.bench.worker\n"
        "heavy = [m for m in ('numpy', 'rclpy', 'torch', 'scipy', 'osqp') if m in sys.modules]\n"
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_worker_without_arguments_prints_usage():
    done = subprocess.run(
        [sys.executable, "-m", "buildmpc_ros.tools.bench.worker"], capture_output=True, text=True
    )
    assert done.returncode == 2
    assert "usage" in done.stderr and "Traceback" not in done.stderr
