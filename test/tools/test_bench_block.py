"""``buildmpc bench --only block``: a small block through the whole loop and the ROS graph."""

import contextlib
import io
import json

from buildmpc_ros.tools.cli import main


def test_quick_block_section_reports_the_real_step_times(tmp_path):
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(
            [
                "bench",
                "--quick",
                "--only",
                "block",
                "--no-progress",
                "--work-dir",
                str(tmp_path / "work"),
                "--json",
                str(tmp_path / "out.json"),
                "--output",
                str(tmp_path / "output"),
            ]
        )
    assert code == 0
    assert "## block" in printed.getvalue()
    section = json.loads((tmp_path / "out.json").read_text())["sections"]["block"]
    block = json.loads((tmp_path / "output" / "figures.json").read_text())["block"]
    # 2 floors x 2 units of the 3-room apartment, 6 h of 30-min control steps.
    assert (block["rooms"], block["floors"], block["units"]) == (12, 2, 2)
    assert block["horizon"] == 12
    assert 11 <= block["plans"] <= 13
    # At the start the node has no heat meter sample (1 plan) and fewer rows of history than
    # the model's lags (2 plans): the fallback law, flagged; every later plan is solved.
    assert section["solved"] == block["plans"] - section["fallbacks"]
    assert section["fallbacks"] <= 3
    assert set(section["fallback_reasons"]) <= {"mode unknown", "predictor raised ValueError"}
    assert 0.0 < block["step_median_s"] <= block["step_p95_s"] <= block["step_max_s"] < 10.0
    assert section["lost_commands"] == 0
    assert set(section["solvers"]) <= {"daqp", "piqp", "clarabel"}
    # The data set and the model are kept for the next run.
    folder = tmp_path / "work" / "block_2x2"
    assert (folder / "armax.npz").exists() and (folder / "block_2x2_params.yaml").exists()
