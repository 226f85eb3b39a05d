"""``buildmpc bench``: the quick run prints every table and writes consistent figures.

Benchmarks print numbers; these tests only check that the command works and that what it
reports hangs together (finite positive times, OSQP agreeing with CVXOPT, counts that add up).
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest

from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools.bench import (
    impulse_gains,
    parse_sections,
    random_building,
    relative_difference,
)
from buildmpc_ros.tools.cli import main
from buildmpc_ros.tools.common import markdown_table

#: OSQP runs at 1e-7 with polishing, CVXOPT at its defaults: their plans must cost the same.
OBJECTIVE_TOLERANCE = 1e-3


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench")
    out = folder / "out.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(
            [
                "bench",
                "--quick",
                "--no-progress",
                "--work-dir",
                str(folder / "work"),
                "--json",
                str(out),
            ]
        )
    return code, json.loads(out.read_text()), folder, printed.getvalue()


def _positive(value) -> bool:
    return value is not None and math.isfinite(value) and value > 0


def test_quick_run_succeeds_and_prints_every_table(quick_run):
    code, report, _, printed = quick_run
    assert code == 0
    for heading in ("## solvers", "## scaling", "## loop", "## bags"):
        assert heading in printed
    # The paper's figures beside the run of its solvers.
    assert "| armax | 0 | cvxopt (paper's) |" in printed
    assert "| 0.2 " in printed and "| 158 " in printed
    assert set(report["sections"]) == {"solvers", "scaling", "loop", "bags"}
    assert report["machine"]["nproc"] >= 1
    assert report["command"].startswith("buildmpc bench --quick")


def test_solver_cases_have_finite_times_and_osqp_matches_cvxopt(quick_run):
    _, report, _, _ = quick_run
    solvers = report["sections"]["solvers"]
    pairs = {(c["family"], c["solver"], c["input_weight"]) for c in solvers["cases"]}
    for family in ("armax", "rf"):
        for solver in ("osqp", "cvxopt"):
            assert {(family, solver, 0.0), (family, solver, 1.0)} <= pairs
    assert ("picnn", "ccp", 0.0) in pairs and ("picnn", "cobyla", 0.0) in pairs
    for case in solvers["cases"]:
        assert case["solves"] >= 1
        assert 0 <= case["usable"] <= case["solves"]
        for key in ("median_s", "p99_s", "max_s", "model_median_s"):
            assert _positive(case[key]), (case["family"], case["solver"], key)
        assert case["median_s"] <= case["p99_s"] <= case["max_s"]
        assert case["model_median_s"] <= case["max_s"]
    compared = [d for d in solvers["objective_differences"] if d["solver"] == "osqp"]
    assert len(compared) == 4
    for item in compared:
        assert item["pairs"] >= 1
        assert abs(item["max"]) < OBJECTIVE_TOLERANCE
        assert abs(item["min"]) < OBJECTIVE_TOLERANCE
    for memory in solvers["memory_mb"]:
        assert 0 < memory["baseline_rss"] <= memory["after_imports_rss"]
        assert memory["after_imports_rss"] <= memory["after_loading_rss"] <= memory["peak_rss"]
        assert memory["solve_traced_peak"] > 0
    # Torch makes the network processes larger than the affine ones.
    by_case = {(m["family"], m["solver"]): m["after_imports_rss"] for m in solvers["memory_mb"]}
    assert by_case[("picnn", "ccp")] > by_case[("armax", "osqp")]


def test_scaling_loop_and_bag_sections_report_positive_figures(quick_run):
    _, report, _, _ = quick_run
    scaling = report["sections"]["scaling"]["cases"]
    assert [(c["rooms"], c["horizon"]) for c in scaling] == [(2, 14)]
    case = scaling[0]
    assert _positive(case["osqp"]["median_s"]) and _positive(case["cvxopt"]["median_s"])
    assert case["objective_max_abs_rel_diff"] < OBJECTIVE_TOLERANCE

    runs = report["sections"]["loop"]["runs"]
    assert {(r["name"], r["via"]) for r in runs} == {
        ("hysteresis", "ROS graph"),
        ("hysteresis", "ROS graph, SingleThreadedExecutor"),
        ("hysteresis", "core simulate"),
        ("MPC-ARMAX", "ROS graph"),
        ("MPC-ARMAX", "core simulate"),
    }
    for run in runs:
        assert _positive(run["wall_s"]) and _positive(run["speedup"])
        assert run["speedup"] == pytest.approx(run["days"] * DAY_S / run["wall_s"])
        assert run["year_wall_s"] == pytest.approx(run["wall_s"] * 365 / run["days"])
        assert run.get("lost_commands", 0) == 0

    bags = report["sections"]["bags"]
    write, read = bags["write"], bags["read"]
    assert write["messages"] >= 20_000
    assert read["messages"] == write["messages"]
    for figure in (write["messages_per_s"], write["file_mb"], read["messages_per_s"]):
        assert _positive(figure)
    assert write["file_mb"] < write["payload_mb"]  # zstd chunks
    for replay in bags["replay"]:
        assert 0 < replay["received"] <= replay["published"]
        assert _positive(replay["messages_per_s"])
    # A keep-all subscriber in its own executor loses nothing.
    lossless = bags["replay"][0]
    assert lossless["subscriber_history"] == "keep-all" and lossless["own_executor"]
    if lossless["finished"]:
        assert lossless["lost"] == 0
    assert not bags["kept"]


def test_quick_run_leaves_no_bag_and_keeps_the_fitted_models(quick_run):
    _, _, folder, _ = quick_run
    work = folder / "work"
    assert not (work / "bag_quick").exists()
    assert sorted(p.name.split("_")[0] for p in work.glob("*.npz")) == ["armax", "picnn", "rf"]


def test_bad_options_fail_with_a_message(capsys):
    assert main(["bench", "--only", "solvers,nothing"]) == 2
    assert "--only" in capsys.readouterr().err
    assert main(["bench", "--repeat", "0", "--only", "scaling"]) == 2
    with pytest.raises(ValueError):
        parse_sections("")
    assert parse_sections("bags,solvers") == ["solvers", "bags"]


def test_helpers():
    table = markdown_table(["a", "long name"], [[1.0, None], [0.000012, "x"]]).splitlines()
    assert table[0] == "| a       | long name |"
    assert table[2] == "| 1       | –         |"
    assert table[3] == "| 1.2e-05 | x         |"
    assert relative_difference(101.0, 100.0) == pytest.approx(0.01)
    assert relative_difference(0.5, 0.0) == pytest.approx(0.5)  # floor of 1

    rng = np.random.default_rng(3)
    a, b, c_amb = random_building(rng, 5)
    assert np.max(np.abs(np.linalg.eigvals(a))) < 1.0
    assert np.all((b >= 0.05) & (b <= 0.5)) and np.all(c_amb > 0)
    gain = impulse_gains(a, b, 6)
    # Causal, and the same as simulating a unit pulse of room 2's duty in step 1.
    assert np.all(gain[0, :, 1:, :] == 0)
    x = np.zeros(5)
    for k in range(6):
        x = a @ x + (b * np.eye(5)[2] if k == 1 else 0.0)
        np.testing.assert_allclose(gain[k, :, 1, 2], x, atol=1e-15)
