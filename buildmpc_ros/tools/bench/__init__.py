"""``buildmpc bench``: benchmarks that print their figures beside references from the same run.

Machines that run the benchmarks are shared and noisy, so every figure is printed next to a
reference measured in the same run (the paper's solvers, the core simulation), never against
numbers from another day. Sections (``--only``):

``solvers`` (:mod:`.solvers`, :mod:`.worker`)
    The paper's computation table (section "Computational performance": N = 6 h at
    Δt = 30 min, λ = 100, R = 0 as in the table and R = 1). Models are identified on a
    baseline data set simulated with the hysteresis controller (:mod:`.datasets`); the
    control instants come from another simulated period (history and perfect forecasts from
    its data set). Each (model, solver) pair runs in a fresh Python process
    (``python -m buildmpc_ros.tools.bench.worker``). Our solvers are timed through the
    controller as the ``mpc_node`` calls it (:meth:`~buildmpc_ros.core.mpc.policy.MpcPolicy.step`:
    features, prediction, comfort bounds, QP or NLP build, solve, fallback checks), with the
    solver's own time apart (``MpcSolution.solve_time_s``): ARMAX and RF through
    :class:`~buildmpc_ros.core.mpc.solvers.MpcQpSolver` (DAQP / PIQP with the retry chain),
    every one of ``instants`` consecutive heating instants (1,000 in the full preset, at R = 0
    and R = 1) counting towards the fallbacks; PICNN and FICNN through the convex-concave
    procedure. References on the same problems from the same prediction: CVXOPT at the tight
    tolerances of :mod:`~buildmpc_ros.core.mpc.reference` (the first ``reference_instants``)
    and SciPy's COBYLA (the paper's solvers). Building the step's two messages is timed in
    the parent process (ROS messages would weigh on the worker's memory) and added to the
    step in ``figures.json``. Memory: peak resident set size of the worker (its own
    high-water mark ``VmHWM``) at start, after imports and model loading, and after the
    solves, the heavy libraries it loaded (an ARMAX controller: none of torch, pandas,
    pvlib, rclpy), and the Python-level peak (``tracemalloc``) of one instant.
``scaling`` (:mod:`.scaling`)
    The controller's solver time per step against N·R, 3 to 1000 rooms and N = 12 to 48, on
    random ARMAX-like recursions of buildings of 3-room apartments
    (:func:`~buildmpc_ros.core.mpc.recursion.random_recursion_problem`), beside CVXOPT where
    it is affordable; the fitted slope of log time against log N·R, and a log-log figure
    with ``--output``.
``loop`` (:mod:`.loop`)
    Sim-time speed-up of the closed loop: the hysteresis loop through ROS topics
    (:func:`~buildmpc_ros.tools.loop.run_loop`) beside the core simulation of the same days,
    and MPC-ARMAX through ROS with every node in one process, with one process per node (as
    ``buildmpc soak`` starts them, timed from the plant's first step) and in the core; the
    wall time of a year is extrapolated from these shorter runs and checked against the
    target of ten minutes.
``bags`` (:mod:`.bags`, :mod:`.bag_templates`)
    Record and replay throughput on a year of the graph's topics (the 1-min topics and the
    30-min topics, ~3.7 M messages): BagWriter from serialized messages (messages/s, MB/s,
    file size, resident memory while writing), BagReader, and the bag_player node at rate 0
    into a subscriber node in the same process for a bounded slice.

With ``--output DIR`` the run writes ``figures.json`` (the headline figures:
:class:`~.records.Figures`, built by :mod:`.figures`), ``report.md`` (the printed report)
and ``scaling.png`` there.

``--quick`` runs tiny versions of each (for the tests). Intermediate files (simulated data
sets, fitted models, the bag) go to ``--work-dir`` (default ``results/tmp/bench``); data sets
and models are reused by later runs with the same settings unless ``--fresh``.

Figures are typed records (:mod:`.records`) timed by one helper (:mod:`.timing`), printed by
:mod:`.report`; options and the run are in :mod:`.command`.
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public names and their modules. Resolved on first use, not at import: the solver worker
#: (``python -m buildmpc_ros.tools.bench.worker``) imports this package first, and its
#: baseline memory must not include NumPy, rclpy or the solvers.
_EXPORTS = {
    "add_parser": "command",
    "handle": "command",
    "command_line": "command",
    "parse_sections": "command",
    "BenchSettings": "settings",
    "SECTIONS": "settings",
    "relative_difference": "settings",
    "control_rows": "datasets",
    "prepare": "datasets",
    "fitted_slope": "scaling",
    "plot_scaling": "scaling",
    "machine_info": "report",
    "solver_worker": "worker",
    "BenchReport": "records",
    "Timing": "timing",
    "time_calls": "timing",
}


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


__all__ = sorted(_EXPORTS)
