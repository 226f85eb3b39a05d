"""``buildmpc bench``: the quick run prints every table and writes consistent figures.

Benchmarks print numbers; these tests only check that the command works and that what it
reports hangs together (finite positive times, the controller's solver agreeing with CVXOPT,
counts that add up, the headline figures taken from the sections).
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest

from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools.bench import fitted_slope, parse_sections, relative_difference
from buildmpc_ros.tools.bench.records import ScalingPoint
from buildmpc_ros.tools.cli import main
from buildmpc_ros.tools.common import markdown_table

#: The controller's solvers are exact (DAQP, PIQP at 1e-10), CVXOPT runs at tight tolerances:
#: their plans must cost the same.
OBJECTIVE_TOLERANCE = 1e-6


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
                "--output",
                str(folder / "output"),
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


def test_solver_cases_have_finite_times_and_match_the_references(quick_run):
    _, report, _, _ = quick_run
    solvers = report["sections"]["solvers"]
    pairs = {(c["family"], c["solver"], c["input_weight"]) for c in solvers["cases"]}
    for family in ("armax", "rf"):
        for solver in ("mpc", "cvxopt"):
            assert {(family, solver, 0.0), (family, solver, 1.0)} <= pairs
    assert ("picnn", "ccp", 0.0) in pairs and ("picnn", "cobyla", 0.0) in pairs
    for case in solvers["cases"]:
        assert case["solves"] >= 1
        assert 0 <= case["usable"] <= case["solves"]
        for key in ("median_s", "p99_s", "max_s", "model_median_s", "solve_median_s"):
            assert _positive(case[key]), (case["family"], case["solver"], key)
        assert case["median_s"] <= case["p99_s"] <= case["max_s"]
        assert case["model_median_s"] <= case["max_s"]
        # The solver's own time is part of the step.
        assert all(i["solve_s"] <= i["total_s"] for i in case["instants"])
        assert case["fallbacks"] == sum(case["fallback_reasons"].values())
    compared = [d for d in solvers["objective_differences"] if d["solver"] == "mpc"]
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
    assert by_case[("picnn", "ccp")] > by_case[("armax", "mpc")]
    # An ARMAX controller loads no torch, pandas, pvlib, rclpy or scikit-learn.
    heavy = {(m["family"], m["solver"]): m["heavy_modules"] for m in solvers["memory_mb"]}
    assert heavy[("armax", "mpc")] == []
    assert "torch" in heavy[("picnn", "ccp")]
    for family, built in solvers["message_median_s"].items():
        assert _positive(built), family


def test_scaling_loop_and_bag_sections_report_positive_figures(quick_run):
    _, report, _, _ = quick_run
    section = report["sections"]["scaling"]
    scaling = section["cases"]
    assert [(c["rooms"], c["horizon"]) for c in scaling] == [(3, 12), (12, 12)]
    assert [c["form"] for c in scaling] == ["condensed", "sparse"]
    assert [c["solver"] for c in scaling] == ["daqp", "piqp"]
    for case in scaling:
        assert _positive(case["mpc"]["median_s"])
    assert _positive(scaling[0]["cvxopt"]["median_s"])
    assert scaling[0]["objective_max_abs_rel_diff"] < OBJECTIVE_TOLERANCE
    assert "cap" in scaling[1]["cvxopt"]["skipped"]
    assert section["slope"] is not None and section["figure"] == "scaling.png"

    runs = report["sections"]["loop"]["runs"]
    assert {(r["name"], r["via"]) for r in runs} == {
        ("hysteresis", "ROS graph"),
        ("hysteresis", "ROS graph, SingleThreadedExecutor"),
        ("hysteresis", "core simulate"),
        ("MPC-ARMAX", "ROS graph"),
        ("MPC-ARMAX", "ROS graph, one process per node"),
        ("MPC-ARMAX", "core simulate"),
    }
    for run in runs:
        assert _positive(run["wall_s"]) and _positive(run["speedup"])
        assert run["speedup"] == pytest.approx(run["days"] * DAY_S / run["wall_s"])
        assert run["year_wall_s"] == pytest.approx(run["wall_s"] * 365 / run["days"])
        assert run.get("lost_commands", 0) == 0
    processes = next(r for r in runs if r["via"] == "ROS graph, one process per node")
    # Timed from the plant's first step: a little less than the whole run.
    assert 0 < processes["days"] <= 0.25
    assert 0 < processes["peak_rss_mb"]["mpc_node"] < 1000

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


def test_figures_json_holds_the_headline_figures(quick_run):
    _, report, folder, printed = quick_run
    output = folder / "output"
    figures = json.loads((output / "figures.json").read_text())
    assert (output / "scaling.png").stat().st_size > 0
    assert (output / "report.md").read_text().count("## ") >= 4
    solvers = report["sections"]["solvers"]
    for family, reference in (("armax", "cvxopt"), ("rf", "cvxopt"), ("picnn", "cobyla")):
        entry = figures[family]
        for key in ("solve_median_s", "step_median_s", f"{reference}_median_s"):
            assert _positive(entry[key]), (family, key)
        assert entry["solve_median_s"] < entry["step_median_s"]
        ours = [
            c for c in solvers["cases"] if c["family"] == family and c["solver"] in ("mpc", "ccp")
        ]
        assert entry["instants"] == sum(c["solves"] for c in ours)
        assert entry["fallbacks"] == sum(c["fallbacks"] for c in ours)
        assert figures["rss_mb"][family] == entry["rss_mb"] > 0
    assert "ficnn" not in figures  # not in the quick preset
    assert [(p["rooms"], p["horizon"]) for p in figures["scaling"]] == [(3, 12), (12, 12)]
    assert figures["scaling_slope"] == report["sections"]["scaling"]["slope"]
    runs = {r["via"]: r for r in report["sections"]["loop"]["runs"] if r["name"] == "MPC-ARMAX"}
    assert figures["loop"] == {
        "graph_one_process_year_s": runs["ROS graph"]["year_wall_s"],
        "graph_processes_year_s": runs["ROS graph, one process per node"]["year_wall_s"],
        "core_year_s": runs["core simulate"]["year_wall_s"],
    }
    assert figures["mpc_node_peak_rss_mb"] > 0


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

    # The fitted slope of log time against log N·R: 1 for a linear law, 2 for a square one.
    points = []
    for duties in (10, 100, 1000):
        point = ScalingPoint(duties, 1)
        point.mpc.median_s = 1e-6 * duties**2
        points.append(point)
    assert fitted_slope(points) == pytest.approx(2.0)
    assert fitted_slope(points[:1]) is None
    assert np.isfinite(fitted_slope(points[1:]))
