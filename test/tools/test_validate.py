"""``buildmpc validate``: report, charts, JSON figures, one-line errors."""

import json

from buildmpc_ros.tools.cli import main


def test_validate_writes_report_charts_and_json(tmp_path, capsys):
    out = tmp_path / "validation"
    figures = tmp_path / "figures.json"
    assert main(["validate", "--cases", "600FF", "--output", str(out), "--json", str(figures)]) == 0
    report = (out / "report.md").read_text()
    assert "600FF" in report and "EnergyPlus" in report and "vs range" in report
    assert (out / "free_float.png").stat().st_size > 1000
    data = json.loads(figures.read_text())
    assert set(data) == {"600FF"}
    assert set(data["600FF"]) == {
        "max_zone_temp_hourly_integrated",
        "min_zone_temp_hourly_integrated",
        "mean_zone_temp_hourly_integrated",
    }
    assert "600FF:" in capsys.readouterr().out


def test_validate_bad_case_is_one_line(tmp_path, capsys):
    assert main(["validate", "--cases", "601", "--output", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("buildmpc: error:") and "601" in err and "\n" not in err
