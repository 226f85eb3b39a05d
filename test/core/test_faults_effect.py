"""The numbers of one fault against the fault-free run."""

from __future__ import annotations

import pytest

from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import FaultScenario, fault_effect
from buildmpc_ros.core.simulation import simulate

CONFIG = LoopConfig()
START = parse_time("2025-01-13")
FAULTS = (
    {"kind": "valve_link_lost", "start": 4, "duration_h": 2},
    {"kind": "blinds_opened", "start": 8, "duration_h": 4, "factor": 3},
)


@pytest.fixture(scope="module")
def hysteresis_runs():
    def run(faults):
        return simulate(CONFIG, BaselineController(CONFIG), START, 1.0, faults=faults)

    return run(FaultScenario()), run(FaultScenario.from_dict({"faults": list(FAULTS)}))


def test_fault_effect_against_the_reference(hysteresis_runs):
    reference, faulted = hysteresis_runs
    effect = fault_effect(0, faulted, reference, CONFIG)
    assert effect.label == "valve_link_lost"
    assert effect.window == ("2025-01-13T04:00:00Z", "2025-01-13T06:00:00Z")
    assert effect.lost_commands == 120
    assert effect.fallback_steps == 0 and effect.episodes == 0  # the hysteresis has none
    assert any("valves hold" in line for line in effect.log)
    same = fault_effect(0, faulted, faulted, CONFIG)
    assert same.violation_delta_kh == 0.0 and same.energy_delta_kwh == 0.0
    assert same.recovery_h == 0.0  # no worse than itself at the end of the fault
    blinds = fault_effect(1, faulted, reference, CONFIG)
    assert blinds.energy_delta_kwh < 0.0  # the sun did part of the heating
