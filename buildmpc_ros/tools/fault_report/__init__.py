"""``buildmpc faults``: faults and hostile input in the closed loop, and how the loop copes.

Protocol:

1. Model: an ARMAX (the paper's configuration: δ = 3, τ = 9, energy input, NNLS) identified
   on ``--training-days`` of the hysteresis baseline just before ``--start`` (core
   simulation, same seed). ``--controller hysteresis`` runs the baseline instead.
2. The fault-free reference and one run per fault (the standard set of
   :func:`~.options.standard_scenario`, or each fault of ``--scenario FILE.yaml``), all from
   ``--start`` for ``--days`` with the same seed and weather, through
   :func:`~buildmpc_ros.core.simulation.simulate` with the fault injected
   (:mod:`buildmpc_ros.core.faults`). With ``--quality-gate both`` the sensor faults run a
   second time with the controller handed NaN for flagged room states.
3. Per fault, against the reference: comfort violation (K·h, true temperatures) and energy
   (kWh, true hydronic energy), the time to recover, the fallback steps and reasons, what an
   operator sees, and the checks every run must pass (:func:`~buildmpc_ros.core.faults.
   run_checks`). A failed check makes the command exit with 1.

Outputs in ``--output``: ``report.md`` (with the command), ``faults.png`` (violation and energy
deltas per fault) and ``faults.json`` (every number).

Modules: :mod:`.options` (parser, options, standard scenario), :mod:`.runs` (the runs in worker
processes, the ARMAX), :mod:`.analysis` (typed reference and fault rows), :mod:`.report` (the
figure, ``report.md``, ``faults.json``) and :mod:`.command` (the run).
"""

from buildmpc_ros.tools.fault_report.command import handle, run
from buildmpc_ros.tools.fault_report.options import FaultOptions, add_parser, standard_scenario

__all__ = ["FaultOptions", "add_parser", "handle", "run", "standard_scenario"]
