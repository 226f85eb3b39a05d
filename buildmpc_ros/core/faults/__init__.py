"""Faults injected into the core closed loop, and what the loop does about each of them.

A :class:`FaultScenario` is a list of :class:`Fault` objects. Each fault has a ``kind``, a
``start`` (ISO 8601 UTC, or hours after the start of the run), a ``duration_h``, a ``room``
for the faults of one sensor, and the parameters of its kind.
:func:`~buildmpc_ros.core.simulation.simulate` takes a scenario (``faults=``) and injects each
fault where it happens in the node graph, through a :class:`FaultInjector`; with an empty
scenario the run is bit for bit the run without one. The injector also records what the nodes
would show an operator (:class:`FaultRecord`: quality flags, fallback onsets and recoveries,
the nodes' log lines, the valve states really applied, the true temperatures and energies),
and :func:`run_checks` / :func:`fault_effect` turn a run into the checks and numbers of
``buildmpc faults``.

Where each kind is injected and what the nodes do, as they are written ("gate": the optional
:attr:`FaultScenario.unusable_quality`, which hands the controller NaN instead of the value
the sensor aggregation holds for the listed qualities):

================== ============================= ============================================
kind               injected at                   the nodes, and what the operator sees
================== ============================= ============================================
valve_link_lost    plant input: the plant keeps  plant_simulator counts a lost command per
                   the valves it last applied    raw step and holds the valves (warning "no
                                                 valve command ... valves hold"); valve_driver
                                                 and controller carry on unaware; the energy
                                                 estimator allocates with the held (reported)
                                                 states. No flag in DutyCycles / MpcPlan.
sensor_freeze      reading of ``room``: the      accepted; after ``freeze_after_s`` (6 h)
                   value of the first reading    RoomStates.quality FROZEN. The controller
                   in the window                 gets the frozen value (gate: NaN, fallback
                                                 "missing temperature").
sensor_drift       reading + ``rate_k_per_h``    nothing detects it: quality OK, the loop
                   · (t − start)                 regulates a wrong temperature.
sensor_nan         reading NaN                   dropped ("temperature not finite", warning),
                                                 last good value held; quality INVALID once
                                                 it is older than ``stale_after_s``. The
                                                 controller gets the held value (gate: NaN,
                                                 fallback until the model's lags are valid).
sensor_silent      no reading from ``room``      sensor_node closes the steps without the
                                                 room (warning "no reading from"), STALE,
                                                 value held; controller as for sensor_nan.
meter_stopped      no heat meter sample          no RoomEnergy (after more than 2 h the first
                                                 one after the meter returns is invalid: the
                                                 unmatched valve states overflowed). mpc_node
                                                 keeps the mode of the last RoomEnergy; the
                                                 missing energy rows make the ARMAX fall back
                                                 ("predictor raised ... actuator data") to
                                                 the hysteresis law in that mode until the
                                                 lags are valid again; log at onset and
                                                 recovery. The hysteresis node keeps the
                                                 last metered mode.
forecast_stopped   no new forecast; the          stale → MPC fallback "stale forecast" at the
                   controller keeps the last,    first instant without a fresh one
                   stamped when issued           (``max_input_age_s`` 600 s < step 1800 s);
                                                 log at onset and recovery, DutyCycles.
                                                 fallback, MpcPlan.fallback_reason (mpc_node
                                                 keeps the last forecast it got).
forecast_jump      ambient forecast              nothing detects it; the MPC plans on it.
                   + ``offset_k``
blinds_opened      plant: solar gains            nothing detects it; rooms warmer than the
                   × ``factor`` (``room`` or     model predicts, feedback corrects.
                   all rooms)
solver_time_limit  the MPC's solver gets         OSQP stops at the limit → fallback "solver
                   ``time_limit_s`` (1 µs)       status time_limit", MpcPlan.status
                                                 TIME_LIMIT; log at onset and recovery.
controller_restart controller down for           while down no DutyCycles: valve_driver waits
                   ``duration_h`` (0: instant),  ``duty_timeout_s`` and closes the valves
                   then rebuilt new: state and   (warning). Then: history empty, the ARMAX
                   history lost                  needs ``lags_required`` rows → fallback
                                                 "predictor raised ... history needs".
clock_jump_back    stamps of the readings        sensor_node drops readings stamped before
                   ``seconds`` in the past       its last closed step (warning); rooms STALE,
                                                 values held, no crash; gate as sensor_nan.
================== ============================= ============================================

The nodes play the same faults themselves (``faults.scenario_file``, through
:class:`FaultSchedule`): plant_simulator the valve link, sensors, reading stamps, heat meter
and blinds; forecast_node the forecasts; mpc_node the solver time limit. A
``controller_restart`` is a restart of the mpc_node process. ``test/tools/test_faults_graph.py``
shows the node graph under a scenario giving this loop's run, bit for bit.

The MPC's fallback is logged once at onset ("fallback to hysteresis: <reason>") and once at
recovery ("MPC recovered from fallback") from ``ControlDecision.fallback_started`` /
``recovered``; :attr:`FaultRecord.log` holds those lines and the other nodes' warnings (once
per episode; the nodes throttle theirs in wall time).

The modules: :mod:`.kinds` (the kinds, their parameters and :data:`NODE_BEHAVIOUR`),
:mod:`.scenario` (:class:`Fault`, :class:`FaultScenario`: parsing and validation),
:mod:`.schedule` (:class:`FaultSchedule`, what each fault does at a sim time, for the nodes
and the core loop; :class:`SolverTimeLimit`), :mod:`.injector` (:class:`FaultInjector`, the
core loop's hooks), :mod:`.record` (:class:`FaultRecord`), :mod:`.checks`
(:func:`run_checks`) and :mod:`.effect` (:func:`truth_kpis`, :func:`fault_effect`).
"""

from buildmpc_ros.core.faults.checks import Check, control_instants, expected_valves, run_checks
from buildmpc_ros.core.faults.effect import (
    FaultEffect,
    TruthKpis,
    fallback_flags,
    fault_effect,
    truth_kpis,
)
from buildmpc_ros.core.faults.injector import ESTIMATOR_MAX_PENDING, FaultInjector
from buildmpc_ros.core.faults.kinds import FAULT_KINDS, GATE_ALL, NODE_BEHAVIOUR, SENSOR_KINDS
from buildmpc_ros.core.faults.record import FaultRecord
from buildmpc_ros.core.faults.scenario import Fault, FaultScenario
from buildmpc_ros.core.faults.schedule import FaultSchedule, SolverTimeLimit

__all__ = [
    "ESTIMATOR_MAX_PENDING",
    "FAULT_KINDS",
    "GATE_ALL",
    "NODE_BEHAVIOUR",
    "Check",
    "Fault",
    "FaultEffect",
    "FaultInjector",
    "FaultRecord",
    "FaultScenario",
    "FaultSchedule",
    "SENSOR_KINDS",
    "SolverTimeLimit",
    "TruthKpis",
    "control_instants",
    "expected_valves",
    "fault_effect",
    "fallback_flags",
    "run_checks",
    "truth_kpis",
]
