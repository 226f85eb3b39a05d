"""Fault scenarios: parsing, defaults, and the refusal of bad fields naming the field."""

from __future__ import annotations

import pytest

from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import GATE_ALL, Fault, FaultScenario
from buildmpc_ros.core.sensing import QUALITY_INVALID, QUALITY_OK, QUALITY_STALE
from buildmpc_ros.core.simulation import simulate
from buildmpc_ros.core.units import HOUR_S as H

CONFIG = LoopConfig()
START = parse_time("2025-01-13")


def scenario(*faults: dict, gate: bool = False) -> FaultScenario:
    parsed = FaultScenario.from_dict({"faults": list(faults)})
    return parsed.with_gate() if gate else parsed


def test_scenario_parses_hours_and_iso_starts_with_defaults():
    parsed = FaultScenario.from_yaml(
        "faults:\n"
        "  - {kind: blinds_opened, start: 8, duration_h: 2}\n"
        "  - {kind: sensor_drift, start: '2025-01-13T06:00:00Z', duration_h: 1.5,\n"
        "     room: living, rate_k_per_h: -0.5}\n"
        "  - {kind: controller_restart, start: 3, duration_h: 0}\n"
        "unusable_quality: [stale, invalid]\n"
    )
    blinds, drift, restart = parsed.faults
    assert blinds.params == {"factor": 3.0}
    assert blinds.window_s(START) == (START + 8 * H, START + 10 * H)
    assert drift.window_s(0.0) == (START + 6 * H, START + 7.5 * H)
    assert drift.params == {"rate_k_per_h": -0.5}
    assert restart.duration_h == 0.0
    assert parsed.unusable_quality == (QUALITY_STALE, QUALITY_INVALID)
    assert Fault("solver_time_limit", 1, 1).params == {"time_limit_s": 1e-6}
    assert Fault("clock_jump_back", 1, 1).params == {"seconds": 3600.0}
    assert FaultScenario.from_dict(parsed.to_dict()) == parsed
    assert FaultScenario.from_dict([]) == FaultScenario()


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"kind": "gremlins", "start": 0, "duration_h": 1}, r"faults\[0\]\.kind: unknown.*allowed"),
        ({"start": 0, "duration_h": 1}, r"faults\[0\]\.kind is required"),
        ({"kind": "meter_stopped", "start": 0}, r"faults\[0\]\.duration_h is required"),
        ({"kind": "meter_stopped", "start": 0, "duration_h": 0}, r"duration_h must be > 0"),
        ({"kind": "meter_stopped", "start": 0, "duration_h": -1}, r"duration_h must be > 0"),
        ({"kind": "controller_restart", "start": 0, "duration_h": -1}, r"must be >= 0"),
        ({"kind": "meter_stopped", "start": -2, "duration_h": 1}, r"start must be >= 0"),
        ({"kind": "meter_stopped", "start": "soon", "duration_h": 1}, r"start: 'soon' is neither"),
        ({"kind": "meter_stopped", "start": True, "duration_h": 1}, r"start must be hours"),
        ({"kind": "sensor_nan", "start": 0, "duration_h": 1}, r"room is required for sensor_nan"),
        (
            {"kind": "meter_stopped", "start": 0, "duration_h": 1, "room": "living"},
            r"meter_stopped does not take a room",
        ),
        (
            {"kind": "sensor_drift", "start": 0, "duration_h": 1, "room": "living"},
            r"faults\[0\]\.rate_k_per_h is required",
        ),
        (
            {"kind": "blinds_opened", "start": 0, "duration_h": 1, "factor": -1},
            r"factor must be finite and >= 0",
        ),
        (
            {"kind": "solver_time_limit", "start": 0, "duration_h": 1, "time_limit_s": 0},
            r"time_limit_s must be finite and > 0",
        ),
        (
            {"kind": "forecast_jump", "start": 0, "duration_h": 1, "offset_k": "warm"},
            r"offset_k must be a number",
        ),
        (
            {"kind": "meter_stopped", "start": 0, "duration_h": 1, "factor": 2},
            r"faults\[0\]\.factor: not a parameter of meter_stopped",
        ),
    ],
)
def test_invalid_faults_are_refused_naming_the_field(entry, message):
    with pytest.raises(ValueError, match=message):
        FaultScenario.from_dict({"faults": [entry]})


def test_invalid_scenarios_are_refused():
    with pytest.raises(ValueError, match="unknown scenario key"):
        FaultScenario.from_dict({"fault": []})
    with pytest.raises(ValueError, match="unknown quality 'broken'"):
        FaultScenario.from_dict({"faults": [], "unusable_quality": ["broken"]})
    with pytest.raises(ValueError, match="must not list ok"):
        FaultScenario((), (QUALITY_OK,))
    with pytest.raises(ValueError, match="not valid YAML"):
        FaultScenario.from_yaml("faults: [\n  - {kind: x\n")
    with pytest.raises(ValueError, match="scenario file not found"):
        FaultScenario.from_yaml("no-such-file.yaml")
    unknown_room = scenario({"kind": "sensor_nan", "start": 0, "duration_h": 1, "room": "attic"})
    with pytest.raises(ValueError, match=r"faults\[0\]\.room: 'attic' is not a room"):
        unknown_room.check(CONFIG.room_names, START)
    overlap = scenario(
        {"kind": "sensor_nan", "start": 0, "duration_h": 2, "room": "living"},
        {"kind": "sensor_freeze", "start": 1, "duration_h": 2, "room": "living"},
        {"kind": "sensor_freeze", "start": 1, "duration_h": 2, "room": "bedroom_1"},
    )
    with pytest.raises(ValueError, match=r"faults\[0\] and faults\[1\] act on the same sensor"):
        overlap.check(CONFIG.room_names, START)
    with pytest.raises(ValueError, match="not a room of the building"):
        simulate(CONFIG, BaselineController(CONFIG), START, 0.1, faults=unknown_room)


def test_gate_lists_every_flag_but_ok():
    assert set(GATE_ALL) == {1, 2, 3, 4, 5}
    assert FaultScenario().with_gate().unusable_quality == GATE_ALL
