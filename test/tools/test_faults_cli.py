"""``buildmpc faults`` end to end (quick) and its refusals of bad input."""

from __future__ import annotations

import json

import pytest

from buildmpc_ros.tools.cli import main
from buildmpc_ros.tools.fault_report.analysis import RECOVERY_TOLERANCE_K


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    folder = tmp_path_factory.mktemp("faults")
    code = main(["faults", "--quick", "--output", str(folder), "--no-progress"])
    return code, folder


def test_quick_run_writes_report_figure_and_numbers(quick):
    code, folder = quick
    assert code == 0
    report = (folder / "report.md").read_text()
    assert "buildmpc faults --controller armax" in report and "--quick" in report
    for label in ("valve_link_lost", "sensor_nan(living)", "solver_time_limit"):
        assert f"| {label}" in report
    assert f"no more than {RECOVERY_TOLERANCE_K:g} K further out" in report
    assert (folder / "faults.png").stat().st_size > 10_000
    numbers = json.loads((folder / "faults.json").read_text())
    assert numbers["reference"]["passed"]
    assert list(numbers) == [
        "command", "controller", "start", "days", "seed", "training", "reference", "faults",
        "wall_s",
    ]  # fmt: skip
    faults = {entry["fault"]["kind"]: entry for entry in numbers["faults"]}
    assert set(faults) == {"valve_link_lost", "sensor_nan", "solver_time_limit"}
    for entry in faults.values():
        assert all(check["passed"] for check in entry["checks"]), entry["checks"]
        assert len(entry["checks"]) == 4
    # 3 h of tiny solver time limit: 6 control steps in fallback, logged once each way
    solver = faults["solver_time_limit"]
    assert solver["fallback_steps"] == 6
    assert solver["fallback_onsets"] == 1 and solver["recoveries"] == 1
    assert solver["reasons"][0][0].startswith("solver status time_limit")
    assert faults["valve_link_lost"]["lost_commands"] == 6 * 60
    assert faults["sensor_nan"]["qualities"].get("invalid", 0) > 0


def test_bad_scenarios_exit_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("faults:\n  - {kind: gremlins, start: 1, duration_h: 2}\n")
    assert main(["faults", "--scenario", str(bad), "--output", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("buildmpc: error: faults[0].kind: unknown fault kind 'gremlins'")
    assert "\n" not in error
    late = tmp_path / "late.yaml"
    late.write_text("faults:\n  - {kind: meter_stopped, start: 100, duration_h: 2}\n")
    code = main(["faults", "--scenario", str(late), "--days", "2", "--output", str(tmp_path)])
    assert code == 2
    assert "outside the run" in capsys.readouterr().err
    missing = main(["faults", "--scenario", str(tmp_path / "none.yaml")])
    assert missing == 2
    assert "scenario file not found" in capsys.readouterr().err
    assert main(["faults", "--days", "1", "--output", str(tmp_path / "x")]) == 2
    assert "needs --days >= 2" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
