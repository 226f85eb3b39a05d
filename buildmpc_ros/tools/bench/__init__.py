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
    (``python -m buildmpc_ros.tools.bench.worker``), timed per instant as model evaluation +
    solve (as in the paper): ARMAX and RF give an affine map solved by OSQP
    (:class:`~buildmpc_ros.core.mpc.qp.AffineMpcSolver`, warm-started over consecutive
    instants as in the controller) and, for reference, by CVXOPT at its default tolerances
    (the paper's solver); PICNN and FICNN are solved by the convex-concave procedure with
    exact gradients (:class:`~buildmpc_ros.core.mpc.convex.ConvexMpcSolver`) and, for
    reference, by SciPy's COBYLA (the paper's solver). Memory: peak resident set size of the
    worker (its own high-water mark ``VmHWM``) at start, after imports and model loading,
    and after the solves, and the Python-level peak (``tracemalloc``: NumPy and Python
    objects, not torch's, OSQP's or CVXOPT's C allocations) of one instant's model evaluation
    and solve.
``scaling`` (:mod:`.scaling`)
    QP solve time per step for 2, 20 and 100 rooms and N = 14 and 48 on random stable affine
    predictions with the block-lower-triangular shape of an ARMAX model, solved along a closed
    loop of that model (consecutive, similar problems: OSQP warm-starts), OSQP against CVXOPT;
    cases above a size cap are skipped with a note.
``loop`` (:mod:`.loop`)
    Sim-time speed-up of the closed loop: the hysteresis loop through ROS topics
    (:func:`~buildmpc_ros.tools.loop.run_loop`) beside the core simulation of the same days,
    and the MPC-ARMAX loop through ROS beside the core; wall time of a year extrapolated and
    checked against the target of ten minutes.
``bags`` (:mod:`.bags`, :mod:`.bag_templates`)
    Record and replay throughput on a year of the graph's topics (the 1-min topics and the
    30-min topics, ~3.7 M messages): BagWriter from serialized messages (messages/s, MB/s,
    file size, resident memory while writing), BagReader, and the bag_player node at rate 0
    into a subscriber node in the same process for a bounded slice.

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
