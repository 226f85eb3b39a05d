"""CVXOPT reference solver of the affine MPC problem (the paper's QP solver).

Used as the high-accuracy reference in the tests and as the paper's solver in the benchmark;
the controller itself uses :class:`buildmpc_ros.core.mpc.solvers.MpcQpSolver` (DAQP, PIQP).

The formulation here is deliberately *not* the condensed one of ``qp.py``: it keeps the
predicted temperatures as variables, written as deviations ``z = y - offset_c`` from the
free response, tied to the duties by equality constraints ``z = G u``. Two different
formulations solved by two different algorithms (interior point here, ADMM there) that agree
are a stronger check than one formulation solved twice.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.mpc.problem import (
    STATUS_FAILED,
    STATUS_INACCURATE,
    STATUS_OPTIMAL,
    MpcProblem,
    MpcSolution,
    MpcWeights,
    clip_duty,
    evaluate_plan,
    resolve_weights,
)
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, AffinePrediction

#: Tolerances of the reference solves (CVXOPT's defaults are 1e-7). An interior point leaves
#: duties whose bound is weakly active at ~sqrt(gap) from it, so the gap must be tiny for
#: duties exact to 1e-5; at 1e-11 some were still 1e-4 off.
REFERENCE_TOLERANCES = {"abstol": 1e-14, "reltol": 1e-14, "feastol": 1e-12, "maxiters": 300}
#: CVXOPT's default Cholesky KKT solver stops on a "singular KKT matrix" for most of these
#: problems (P is zero on the temperature and slack blocks); the LDL solver does not.
KKT_SOLVER = "ldl"


def solve_with_cvxopt(
    prediction: AffinePrediction,
    problem: MpcProblem,
    weights: MpcWeights,
    *,
    tolerances: dict[str, float] | None = None,
) -> MpcSolution:
    """Solve the affine MPC problem with ``cvxopt.solvers.qp``.

    Parameters
    ----------
    prediction : AffinePrediction
        ``offset_c`` (N, R) °C and ``gain_c`` (N, R, N, R) °C per unit duty.
    problem : MpcProblem
        Comfort bounds (N, R) °C and duty limits (R,); its weights override ``weights``.
    weights : MpcWeights
    tolerances : dict, optional
        CVXOPT options (``abstol``, ``reltol``, ``feastol``, ``maxiters``); default
        :data:`REFERENCE_TOLERANCES`.

    Returns
    -------
    MpcSolution
        ``status`` is ``"optimal"`` when CVXOPT reports ``optimal``, ``"inaccurate"`` when it
        stops with ``unknown`` but a finite point, ``"failed"`` otherwise.
    """
    import cvxopt
    from cvxopt import solvers

    n, r = _check(prediction, problem)
    weights = resolve_weights(problem, weights)
    qp = _reference_qp(prediction, problem, weights)
    options = dict(REFERENCE_TOLERANCES if tolerances is None else tolerances)
    options["show_progress"] = False
    start = time.perf_counter()
    result = solvers.qp(
        cvxopt.matrix(qp.p),
        cvxopt.matrix(qp.q),
        cvxopt.matrix(qp.g),
        cvxopt.matrix(qp.h),
        cvxopt.matrix(qp.a),
        cvxopt.matrix(qp.b),
        kktsolver=KKT_SOLVER,
        options=options,
    )
    elapsed = time.perf_counter() - start
    text = str(result["status"])
    nx = qp.q.size
    x = np.asarray(result["x"]).ravel() if result["x"] is not None else np.full(nx, np.nan)
    if text == "optimal":
        status = STATUS_OPTIMAL
    elif np.isfinite(x).all():
        status = STATUS_INACCURATE
    else:
        status = STATUS_FAILED
    if status != STATUS_FAILED:
        duty = clip_duty(x[: n * r].reshape(n, r), problem)
    else:
        duty = np.zeros((n, r))
    temperature = prediction.temperatures(duty)
    slack, objective = evaluate_plan(duty, temperature, problem, weights)
    return MpcSolution(
        duty=duty,
        temperature_c=temperature,
        slack_k=slack,
        objective=objective if status != STATUS_FAILED else float("nan"),
        status=status,
        status_text=text,
        iterations=int(result.get("iterations", 0)),
        solve_time_s=elapsed,
        solver="cvxopt",
    )


@dataclass(frozen=True)
class _ReferenceQp:
    """``minimize x'Px/2 + q'x  subject to  G x <= h,  A x = b``, dense.

    The variables are ``x = [u (N*R), z (N*R), eps (N*R)]``: duties, temperature deviations
    ``z = y - offset_c`` (K) and slacks (K), each row-major in (step k, room i).
    """

    p: np.ndarray  # (3NR, 3NR)
    q: np.ndarray  # (3NR,)
    g: np.ndarray  # (rows, 3NR)
    h: np.ndarray  # (rows,)
    a: np.ndarray  # (NR, 3NR)
    b: np.ndarray  # (NR,)


def _reference_qp(
    prediction: AffinePrediction, problem: MpcProblem, weights: MpcWeights
) -> _ReferenceQp:
    """The reference formulation of one MPC step (``weights`` already resolved)."""
    n, r = prediction.horizon, prediction.rooms
    nr = n * r
    lam = weights.slack_weight
    rw = np.tile(weights.input_weight_per_room(r), n)
    # The cost is divided by lambda, as in qp.py: CVXOPT's absolute tolerance then means the
    # same.
    nx = 3 * nr
    iu, iz, ie = slice(0, nr), slice(nr, 2 * nr), slice(2 * nr, 3 * nr)
    p = np.zeros((nx, nx))
    p[iu, iu] = np.diag(2.0 * rw / lam)
    q = np.zeros(nx)
    q[ie] = 1.0
    gm, h = _inequalities(prediction, problem)
    # z - G u = 0
    a = np.zeros((nr, nx))
    a[:, iz], a[:, iu] = np.eye(nr), -prediction.gain_c.reshape(nr, nr)
    return _ReferenceQp(p=p, q=q, g=gm, h=h, a=a, b=np.zeros(nr))


def _inequalities(
    prediction: AffinePrediction, problem: MpcProblem
) -> tuple[np.ndarray, np.ndarray]:
    """``G x <= h`` of the reference formulation: relaxed comfort bounds, duty box, slack >= 0.

    Returns
    -------
    g : (rows, 3 N R) array
    h : (rows,) array
        Rows only for the finite comfort bounds.
    """
    n, r = prediction.horizon, prediction.rooms
    nr = n * r
    nx = 3 * nr
    iu, iz, ie = slice(0, nr), slice(nr, 2 * nr), slice(2 * nr, 3 * nr)
    eye = np.eye(nr)
    rows, rhs = [], []
    lower = (problem.lower_c - prediction.offset_c).ravel()
    upper = (problem.upper_c - prediction.offset_c).ravel()
    has_lower, has_upper = np.isfinite(lower), np.isfinite(upper)
    # lower - eps <= z  <=>  -z - eps <= -lower
    block = np.zeros((nr, nx))
    block[:, iz], block[:, ie] = -eye, -eye
    rows.append(block[has_lower])
    rhs.append(-lower[has_lower])
    # z <= upper + eps  <=>  z - eps <= upper
    block = np.zeros((nr, nx))
    block[:, iz], block[:, ie] = eye, -eye
    rows.append(block[has_upper])
    rhs.append(upper[has_upper])
    # 0 <= u <= duty_max, eps >= 0
    block = np.zeros((nr, nx))
    block[:, iu] = -eye
    rows.append(block)
    rhs.append(np.zeros(nr))
    block = np.zeros((nr, nx))
    block[:, iu] = eye
    rows.append(block)
    rhs.append(np.tile(problem.duty_max, n))
    block = np.zeros((nr, nx))
    block[:, ie] = -eye
    rows.append(block)
    rhs.append(np.zeros(nr))
    return np.vstack(rows), np.concatenate(rhs)


def _check(prediction: AffinePrediction, problem: MpcProblem) -> tuple[int, int]:
    if (prediction.horizon, prediction.rooms) != (problem.horizon, problem.rooms):
        raise ValueError(
            f"prediction is for (N, R) = ({prediction.horizon}, {prediction.rooms}) but the "
            f"problem is ({problem.horizon}, {problem.rooms})"
        )
    if not (np.isfinite(prediction.offset_c).all() and np.isfinite(prediction.gain_c).all()):
        raise ValueError("prediction contains non-finite values")
    return prediction.horizon, prediction.rooms


def synthetic_prediction(
    rng: np.random.Generator,
    horizon: int,
    rooms: int,
    mode: int,
    *,
    step_s: float = 1800.0,
    start_c: float | np.ndarray | None = None,
    start_hour: float | None = None,
) -> AffinePrediction:
    """Return the affine prediction of a small random thermal network, for tests and benchmarks.

    Each room has an air node and a ceiling-panel node; the panel is driven by the duty cycle
    (heating raises it, cooling lowers it), the air exchanges heat with the panel, with the
    ambient (a daily sine) and with the other rooms, and gains solar heat during the day. The
    prediction is the exact free response (``offset_c``) and impulse responses (``gain_c``) of
    that linear system, so it is causal and stable, with the delayed, growing gains of a radiant
    system.

    Parameters
    ----------
    rng : numpy.random.Generator
    horizon, rooms : int
        N and R.
    mode : int
        ``MODE_HEATING`` (duty heats, winter weather) or ``MODE_COOLING`` (duty cools, summer).
    step_s : float
        Control step, s.
    start_c : float or (R,) array, optional
        Initial air temperatures, °C; default drawn around 21.5 °C (heating) or 24.5 °C.
    start_hour : float, optional
        Hour of the day at the start of the horizon; default drawn. The network itself is
        drawn first, so the same seed gives the same network whatever the start.
    """
    if mode not in (MODE_HEATING, MODE_COOLING):
        raise ValueError(f"mode must be MODE_HEATING or MODE_COOLING, got {mode}")
    n, r = int(horizon), int(rooms)
    dt_h = step_s / 3600.0
    heating = mode == MODE_HEATING
    network = _SyntheticNetwork.draw(rng, r, heating)
    if dt_h / np.min(network.tau_panel_h) > 0.5 or dt_h / np.min(network.tau_air_h) > 0.5:
        raise ValueError(f"step_s {step_s} too long for the synthetic network")
    mean_amb = rng.uniform(-5.0, 8.0) if heating else rng.uniform(24.0, 30.0)
    drawn_hour = rng.uniform(0, 24)
    hours = np.arange(n) * dt_h + (drawn_hour if start_hour is None else start_hour)
    ambient = mean_amb + 5.0 * np.sin(2 * np.pi * (hours - 9.0) / 24.0)
    ghi = np.clip(800.0 * np.sin(2 * np.pi * (hours - 6.0) / 24.0), 0.0, None)
    a, b = network.state_space(dt_h)
    e = np.zeros((n, 2 * r))
    e[:, :r] = dt_h * (
        ambient[:, None] / network.tau_amb_h[None, :] + network.solar_gain * ghi[:, None] / 1000.0
    )

    if start_c is None:
        start_c = (21.5 if heating else 24.5) + rng.uniform(-1.0, 1.0, r)
    x0 = np.zeros(2 * r)
    x0[:r] = start_c
    x0[r:] = x0[:r] + rng.uniform(0.0, 2.0, r) * (1.0 if heating else -1.0)
    return AffinePrediction(
        offset_c=_free_response(a, e, x0, r), gain_c=_impulse_responses(a, b, n, r)
    )


@dataclass(frozen=True)
class _SyntheticNetwork:
    """The drawn parameters of :func:`synthetic_prediction`'s thermal network (R rooms).

    Attributes
    ----------
    panel_rate_k_h : (R,) array
        Panel temperature rate at full duty, K/h (negative when cooling).
    tau_panel_h, tau_air_h, tau_amb_h : (R,) arrays
        Time constants of panel <- air, air <- panel and air <- ambient, h.
    tau_nb_h : (R, R) array
        Symmetric time constants between rooms, h.
    solar_gain : (R,) array
        Air temperature rate at 1000 W/m2, K/h.
    """

    panel_rate_k_h: np.ndarray
    tau_panel_h: np.ndarray
    tau_air_h: np.ndarray
    tau_amb_h: np.ndarray
    tau_nb_h: np.ndarray
    solar_gain: np.ndarray

    @classmethod
    def draw(cls, rng: np.random.Generator, rooms: int, heating: bool) -> _SyntheticNetwork:
        """Draw a network (the order of the draws fixes what a seed gives)."""
        r = rooms
        panel_rate = rng.uniform(1.5, 3.0, r) * (1.0 if heating else -0.8)
        tau_panel = rng.uniform(1.5, 3.0, r)
        tau_air = rng.uniform(1.5, 3.0, r)
        tau_amb = rng.uniform(20.0, 60.0, r)
        tau_nb = rng.uniform(10.0, 30.0, (r, r))
        tau_nb = (tau_nb + tau_nb.T) / 2.0
        solar_gain = rng.uniform(0.2, 1.0, r)
        return cls(panel_rate, tau_panel, tau_air, tau_amb, tau_nb, solar_gain)

    def state_space(self, dt_h: float) -> tuple[np.ndarray, np.ndarray]:
        """The discrete model ``x' = A x + B u (+ e_k)`` of state ``x = [air (R), panel (R)]``.

        Returns
        -------
        a : (2R, 2R) array
        b : (2R, R) array
            K per unit duty over one step of ``dt_h`` hours.
        """
        tau_air, tau_amb, tau_nb = self.tau_air_h, self.tau_amb_h, self.tau_nb_h
        tau_panel, panel_rate = self.tau_panel_h, self.panel_rate_k_h
        r = tau_air.size
        a = np.zeros((2 * r, 2 * r))
        for i in range(r):
            a[i, i] = 1.0 - dt_h * (1 / tau_air[i] + 1 / tau_amb[i])
            a[i, r + i] = dt_h / tau_air[i]
            for j in range(r):
                if j != i:
                    a[i, i] -= dt_h / tau_nb[i, j]
                    a[i, j] = dt_h / tau_nb[i, j]
            a[r + i, r + i] = 1.0 - dt_h / tau_panel[i]
            a[r + i, i] = dt_h / tau_panel[i]
        b = np.zeros((2 * r, r))
        # Most of the panel's heat reaches the air after a delay; a part acts within the step.
        b[r + np.arange(r), np.arange(r)] = 0.8 * dt_h * panel_rate
        b[np.arange(r), np.arange(r)] = 0.2 * dt_h * panel_rate * dt_h / tau_air
        return a, b


def _free_response(a: np.ndarray, e: np.ndarray, x0: np.ndarray, rooms: int) -> np.ndarray:
    """Air temperatures (N, R) °C from ``x0`` with zero duty, under the drives ``e`` (N, 2R)."""
    offset = np.zeros((e.shape[0], rooms))
    x = x0.copy()
    for k in range(e.shape[0]):
        x = a @ x + e[k]
        offset[k] = x[:rooms]
    return offset


def _impulse_responses(a: np.ndarray, b: np.ndarray, horizon: int, rooms: int) -> np.ndarray:
    """Gains (N, R, N, R), K per unit duty: air temperature at step k per duty in step j."""
    n, r = horizon, rooms
    gain = np.zeros((n, r, n, r))
    # The response at step k to a unit duty in step j depends on k - j only.
    for m in range(r):
        x = b[:, m].copy()
        for lag in range(n):
            for j in range(n - lag):
                gain[j + lag, :, j, m] = x[:r]
            x = a @ x
    return gain
