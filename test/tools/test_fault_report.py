"""The fault report's typed records and the settings its text quotes."""

from __future__ import annotations

from buildmpc_ros.core.faults import Check
from buildmpc_ros.tools.fault_report import analysis, report
from buildmpc_ros.tools.fault_report.analysis import ReferenceRun


def _reference(passed=True):
    check = Check("duty_finite", passed, "all finite")
    return ReferenceRun(1.5, 1.0, 0.5, 20.0, 2, ["solver | N"], passed, [check], 0, 3.0)


def test_reference_json_has_the_keys_of_faults_json():
    payload = _reference().to_json()
    assert list(payload) == [
        "violation_kh", "below_kh", "above_kh", "energy_kwh", "fallback_steps",
        "fallback_reasons", "passed", "checks", "flagged_room_steps", "wall_s",
    ]  # fmt: skip
    assert payload["checks"] == [{"name": "duty_finite", "passed": True, "detail": "all finite"}]


def test_reference_text_escapes_cells_and_quotes_the_recovery_tolerance(monkeypatch):
    text = "\n".join(report._reference_text(_reference(passed=False)))
    assert "(solver \\| N), checks FAIL." in text
    assert f"no more than {analysis.RECOVERY_TOLERANCE_K:g} K further out" in text
    monkeypatch.setattr(report, "RECOVERY_TOLERANCE_K", 0.25)
    assert "no more than 0.25 K further out" in "\n".join(report._reference_text(_reference()))
