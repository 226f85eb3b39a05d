"""``buildmpc validate``: report, charts, JSON figures, one-line errors."""

import json

from buildmpc_ros.tools.cli import main


def test_validate_writes_report_charts_and_json(tmp_path, capsys):
    out = tmp_path / "validation"
    figures = tmp_path / "figures.json"
    cache = ["--cache-dir", str(tmp_path / "cache"), "--no-progress"]
    argv = ["validate", "--cases", "600FF", "--output", str(out), "--json", str(figures)]
    assert main([*argv, *cache]) == 0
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


def test_validate_reuses_the_stored_cases(tmp_path):
    cache = tmp_path / "cache"
    argv = ["validate", "--cases", "600FF", "--no-charts", "--cache-dir", str(cache)]
    argv += ["--no-progress"]
    assert main([*argv, "--output", str(tmp_path / "a"), "--json", str(tmp_path / "a.json")]) == 0
    stored = list((cache / "cases").glob("600FF-*.json"))
    assert len(stored) == 4  # the case and its three sensitivity variants
    first = json.loads((tmp_path / "a.json").read_text())["600FF"]
    # Mark the case's own stored figures: a run that reuses them reports the mark.
    for path in stored:
        unit = json.loads(path.read_text())
        if unit["result"] == first:
            unit["result"]["max_zone_temp_hourly_integrated"] = 99.5
            path.write_text(json.dumps(unit))
    assert main([*argv, "--output", str(tmp_path / "b"), "--json", str(tmp_path / "b.json")]) == 0
    second = json.loads((tmp_path / "b.json").read_text())["600FF"]
    assert second == {**first, "max_zone_temp_hourly_integrated": 99.5}
