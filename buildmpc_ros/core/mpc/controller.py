"""One MPC control step with a safe fallback.

:class:`MpcController` turns the latest inputs into one duty cycle per room: it checks the
inputs, asks the model for a prediction, solves the MPC problem and applies the first step of
the plan. Whenever that chain cannot be trusted it returns the *fallback* command instead,
flagged with a reason, so the plant is never left without a sensible command:

- a measurement, forecast or energy estimate older than ``max_input_age_s``, a missing
  (NaN) room temperature, a non-finite forecast, inputs that cannot be found;
- any exception raised by the predictor or the solver;
- a prediction that does not match the rooms or the horizon;
- a solver status other than ``"optimal"`` / ``"inaccurate"`` (``"failed"``,
  ``"time_limit"``) or a non-finite plan;
- a mode that is only the caller's start-up default (``mode_known=False``: no heat meter
  sample yet), so that such a decision is never silent.

The fallback law is the building's hysteresis controller on the latest measurement, with the
comfort bound at the end of the first step as the switching point and ``band_k`` as the width:

- heating: valve on (``duty_max``) when ``T < lower``, off when ``T >= lower + band_k``,
  unchanged in between;
- cooling: on when ``T > upper``, off when ``T <= upper - band_k``, unchanged in between.

The first fallback step of an episode has no previous state to keep; it switches on when the
temperature is in the half of the band nearest to the bound (heating: ``T < lower + band_k/2``;
cooling: ``T > upper - band_k/2``). A room without a measurement (NaN) or without a finite
bound gets 0: without a measurement no heat or cold is sent on a guess (frost and overheat
protection belong to the plant's own safety layer). With ``MODE_OFF`` every duty is 0 and
that is not a fallback.

The controller logs nothing; :class:`ControlDecision` carries ``fallback_started`` (first
fallback step after normal operation) and ``recovered`` (first normal step after a fallback)
so the caller can log once at each transition. The returned duties are always finite and
within ``[0, duty_max]``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from buildmpc_ros.core.mpc.problem import MpcProblem, MpcSolution, MpcWeights
from buildmpc_ros.core.mpc.recursion import RecursivePrediction
from buildmpc_ros.core.mpc.solvers import MpcQpSolver
from buildmpc_ros.core.types import (
    MODE_COOLING,
    MODE_HEATING,
    MODE_NAMES,
    MODE_OFF,
    AffinePrediction,
    Forecast,
)

__all__ = [
    "ControlDecision",
    "ControlInputs",
    "ControllerConfig",
    "MpcController",
    "Predictor",
    "hysteresis_duty",
]

#: ``predictor(history, forecast)`` returns an affine prediction (ARMAX, RF, oracle) or a
#: torch function ``duty (N, R) -> temperature (N, R)`` convex in the duty (ICNN).
Predictor = Callable[[Any, Any], Any]


class _Solver(Protocol):
    def solve(self, prediction: Any, problem: MpcProblem, warm_start: bool = True) -> Any: ...


@dataclass(frozen=True)
class ControllerConfig:
    """Configuration of the MPC controller.

    Attributes
    ----------
    horizon : int
        N, control steps in the horizon.
    step_s : float
        Control step Δt, s.
    weights : MpcWeights
        Default cost weights (R, λ).
    time_limit_s : float or None
        Wall-time limit of one solve, s; None for none.
    max_input_age_s : float
        Oldest acceptable measurement / forecast / energy estimate, s.
    band_k : float
        Width of the fallback hysteresis, K.
    """

    horizon: int
    step_s: float = 1800.0
    weights: MpcWeights = field(default_factory=MpcWeights)
    time_limit_s: float | None = 10.0
    max_input_age_s: float = 3600.0
    band_k: float = 1.0

    def __post_init__(self) -> None:
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if not self.step_s > 0:
            raise ValueError(f"step_s must be positive, got {self.step_s}")
        if self.time_limit_s is not None and not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be positive or None, got {self.time_limit_s}")
        if not self.max_input_age_s > 0:
            raise ValueError(f"max_input_age_s must be positive, got {self.max_input_age_s}")
        if not (math.isfinite(self.band_k) and self.band_k > 0):
            raise ValueError(f"band_k must be finite and positive, got {self.band_k}")
        if not isinstance(self.weights, MpcWeights):
            raise ValueError(f"weights must be MpcWeights, got {type(self.weights)}")


@dataclass
class ControlInputs:
    """Freshness and latest values of the inputs of one control step.

    Attributes
    ----------
    temperature_c : (R,) array, °C
        Latest measured room temperatures; NaN where a room has no valid measurement.
    measurement_time_s : float
        Time of that measurement, UNIX s.
    forecast_time_s : float
        Start of the forecast's horizon (``Forecast.time_s[0]``), UNIX s.
    energy_time_s : float or None
        Time of the latest per-room energy estimate, UNIX s; None when the model needs none.
    """

    temperature_c: np.ndarray
    measurement_time_s: float
    forecast_time_s: float
    energy_time_s: float | None = None

    def __post_init__(self) -> None:
        self.temperature_c = np.asarray(self.temperature_c, dtype=float)
        if self.temperature_c.ndim != 1:
            raise ValueError(
                f"temperature_c must be 1-D (R,), got shape {self.temperature_c.shape}"
            )


@dataclass
class ControlDecision:
    """Result of one control step.

    Attributes
    ----------
    duty : (R,) array
        Duty cycle to apply to each room during the coming step, in ``[0, duty_max]``.
    solution : MpcSolution or None
        The solver's plan (also when it was rejected); None when no solve happened.
    fallback : bool
        True when ``duty`` is the fallback command.
    fallback_reason : str
        Why the fallback was used ("" otherwise).
    fallback_started : bool
        True on the first fallback step after a normal step (or at start-up).
    recovered : bool
        True on the first normal step after a fallback.
    mode : int
        The mode the decision was made for.
    """

    duty: np.ndarray
    solution: MpcSolution | None
    fallback: bool
    fallback_reason: str
    fallback_started: bool
    recovered: bool
    mode: int


def hysteresis_duty(
    temperature_c: np.ndarray,
    lower_c: np.ndarray,
    upper_c: np.ndarray,
    mode: int,
    band_k: float,
    previous_on: np.ndarray | None,
    duty_max: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Apply the fallback hysteresis law (see the module documentation).

    Parameters
    ----------
    temperature_c : (R,) array, °C
        Latest measurement; NaN where missing.
    lower_c, upper_c : (R,) arrays, °C
        Comfort bounds at the end of the coming step.
    mode : int
        ``MODE_HEATING``, ``MODE_COOLING`` or ``MODE_OFF``.
    band_k : float
        Hysteresis width, K.
    previous_on : (R,) bool array or None
        Valve states of the previous fallback step; None at the start of an episode.
    duty_max : (R,) array
        Duty of an open valve.

    Returns
    -------
    duty : (R,) array
        0 or ``duty_max`` per room.
    on : (R,) bool array
        The new valve states, to pass back as ``previous_on``.
    """
    t = np.asarray(temperature_c, dtype=float)
    lower = np.asarray(lower_c, dtype=float)
    upper = np.asarray(upper_c, dtype=float)
    rooms = t.shape[0]
    if lower.shape != (rooms,) or upper.shape != (rooms,) or np.shape(duty_max) != (rooms,):
        raise ValueError(f"bounds and duty_max must have shape ({rooms},)")
    if mode == MODE_HEATING:
        bound = lower
        below_on = t < bound
        above_off = t >= bound + band_k
        first = t < bound + band_k / 2.0
    elif mode == MODE_COOLING:
        bound = upper
        below_on = t > bound
        above_off = t <= bound - band_k
        first = t > bound - band_k / 2.0
    else:
        on = np.zeros(rooms, dtype=bool)
        return np.zeros(rooms), on
    held = np.zeros(rooms, dtype=bool) if previous_on is None else np.asarray(previous_on, bool)
    on = np.where(
        below_on, True, np.where(above_off, False, first if previous_on is None else held)
    )
    valid = np.isfinite(t) & np.isfinite(bound)
    on = on & valid
    return np.where(on, np.asarray(duty_max, dtype=float), 0.0), on


class MpcController:
    """One MPC step per call, with the fallback of the module documentation.

    Parameters
    ----------
    room_names : sequence of str
        The R rooms, in the order of every per-room array.
    config : ControllerConfig
    predictor : callable
        ``predictor(history, forecast)`` -> :class:`AffinePrediction` or
        :class:`~buildmpc_ros.core.mpc.recursion.RecursivePrediction` (solved as a QP by
        :class:`~buildmpc_ros.core.mpc.solvers.MpcQpSolver`) or a torch function
        ``duty (N, R) -> temperature (N, R)`` convex in the duty (solved with
        :class:`ConvexMpcSolver`). ``history`` and ``forecast`` are passed
        through untouched.
    affine_solver, convex_solver : optional
        Solvers to use instead of the default ones (objects with
        ``solve(prediction, problem, warm_start)`` returning an :class:`MpcSolution`).
    """

    def __init__(
        self,
        room_names: Sequence[str],
        config: ControllerConfig,
        predictor: Predictor,
        *,
        affine_solver: _Solver | None = None,
        convex_solver: _Solver | None = None,
    ) -> None:
        names = list(room_names)
        if not names or len(set(names)) != len(names):
            raise ValueError(f"room_names must be non-empty and unique, got {names}")
        if not isinstance(config, ControllerConfig):
            raise ValueError(f"config must be ControllerConfig, got {type(config)}")
        if not callable(predictor):
            raise ValueError("predictor must be callable")
        self.room_names = names
        self.config = config
        self.predictor = predictor
        self._affine_solver = affine_solver
        self._convex_solver = convex_solver
        self._in_fallback = False
        self._fallback_on: np.ndarray | None = None
        self._fallback_mode: int | None = None

    @property
    def rooms(self) -> int:
        return len(self.room_names)

    @property
    def in_fallback(self) -> bool:
        """Whether the last step returned the fallback command."""
        return self._in_fallback

    def _affine(self) -> _Solver:
        if self._affine_solver is None:
            self._affine_solver = MpcQpSolver(
                self.config.horizon,
                self.rooms,
                self.config.weights,
                time_limit_s=self.config.time_limit_s,
            )
        return self._affine_solver

    def _convex(self) -> _Solver:
        if self._convex_solver is None:
            # Imported here so that controllers of affine models never load torch.
            from buildmpc_ros.core.mpc.convex import ConvexMpcSolver

            self._convex_solver = ConvexMpcSolver(
                self.config.horizon,
                self.rooms,
                self.config.weights,
                time_limit_s=self.config.time_limit_s,
            )
        return self._convex_solver

    def step(
        self,
        now_s: float,
        history: Any,
        forecast: Any,
        problem: MpcProblem,
        mode: int,
        inputs: ControlInputs | None = None,
        *,
        mode_known: bool = True,
    ) -> ControlDecision:
        """Compute the duty cycles for the step starting at ``now_s``.

        Parameters
        ----------
        now_s : float
            Current time, UNIX s.
        history : any
            Model input history, passed to the predictor (typically a
            :class:`~buildmpc_ros.core.types.Dataset` of the recent steps).
        forecast : any
            Disturbance forecast, passed to the predictor (typically a
            :class:`~buildmpc_ros.core.types.Forecast` starting at ``now_s``).
        problem : MpcProblem
            Comfort bounds (N, R) for this step.
        mode : int
            ``MODE_HEATING``, ``MODE_COOLING`` or ``MODE_OFF``.
        inputs : ControlInputs, optional
            Latest temperatures and the times of the inputs. When omitted they are read
            from ``history`` (``time_s[-1]``, ``temperature_c[-1]``) and ``forecast``
            (``time_s[0]``); if that is impossible the step falls back.
        mode_known : bool
            False when ``mode`` is only the caller's start-up default (no heat meter sample
            yet): the step then returns the fallback for that mode, flagged, instead of a
            silent decision.

        Returns
        -------
        ControlDecision

        Raises
        ------
        ValueError
            When ``problem`` does not have the controller's (N, R) shape or ``mode`` is
            unknown (configuration errors, not run-time faults).
        """
        self._check_call(problem, mode)
        r = self.rooms
        if not mode_known:
            return self._fallback(
                _latest_temperature(inputs, r),
                problem,
                mode,
                "mode unknown: no heat meter sample yet",
                None,
            )
        if mode == MODE_OFF:
            return self._normal(np.zeros(r), None, mode)

        if inputs is None:
            inputs = _inputs_from(history, forecast)
        reason = self._check_inputs(now_s, inputs, forecast)
        temperature = _latest_temperature(inputs, r)
        if reason:
            return self._fallback(temperature, problem, mode, reason, None)
        solution, reason = self._predict_and_solve(history, forecast, problem)
        if not reason:
            reason = self._plan_fault(solution, problem)
        if reason:
            returned = solution if isinstance(solution, MpcSolution) else None
            return self._fallback(temperature, problem, mode, reason, returned)
        first = np.asarray(solution.duty, dtype=float)[0]
        return self._normal(np.clip(first, 0.0, problem.duty_max), solution, mode)

    # -- internals -----------------------------------------------------------------------
    def _check_call(self, problem: MpcProblem, mode: int) -> None:
        """Refuse a configuration error; forget the fallback's state when the mode changes.

        Raises
        ------
        ValueError
            When ``problem`` is not an :class:`MpcProblem` of shape (N, R) or ``mode`` is
            unknown.
        """
        n, r = self.config.horizon, self.rooms
        if not isinstance(problem, MpcProblem) or (problem.horizon, problem.rooms) != (n, r):
            raise ValueError(f"problem must be an MpcProblem of shape ({n}, {r})")
        if mode not in MODE_NAMES:
            raise ValueError(f"mode must be one of {sorted(MODE_NAMES)}, got {mode}")
        if mode != self._fallback_mode:
            self._fallback_on = None
            self._fallback_mode = mode

    def _predict_and_solve(
        self, history: Any, forecast: Any, problem: MpcProblem
    ) -> tuple[Any, str]:
        """Run the predictor and the solver that fits its prediction.

        Returns
        -------
        solution : MpcSolution or any
            What the solver returned (None when it was not reached or raised).
        reason : str
            Why the step must fall back, or "" when the solver ran. Any exception of the
            model or the solver becomes a reason: a run-time fault must not stop control.
        """
        n, r = self.config.horizon, self.rooms
        try:
            prediction = self.predictor(history, forecast)
        except Exception as error:  # any model fault must not stop control
            return None, f"predictor raised {_describe(error)}"
        try:
            if isinstance(prediction, (AffinePrediction, RecursivePrediction)):
                if (prediction.horizon, prediction.rooms) != (n, r):
                    return None, (
                        f"model does not match: prediction is (N, R) = "
                        f"({prediction.horizon}, {prediction.rooms}), expected ({n}, {r})"
                    )
                return self._affine().solve(prediction, problem, warm_start=True), ""
            if callable(prediction):
                return self._convex().solve(prediction, problem, warm_start=True), ""
            return None, f"predictor returned {type(prediction).__name__}, not a prediction"
        except Exception as error:  # any solver fault must not stop control
            return None, f"solver raised {_describe(error)}"

    def _plan_fault(self, solution: Any, problem: MpcProblem) -> str:
        """Return why the solver's plan cannot be applied, or "" when it can."""
        if not isinstance(solution, MpcSolution):
            return "solver returned no solution"
        duty = np.asarray(solution.duty, dtype=float)
        if duty.shape != (problem.horizon, problem.rooms):
            return f"solver returned a plan of shape {duty.shape}"
        if not solution.usable:
            return f"solver status {solution.status} ({solution.status_text})"
        if not np.isfinite(duty[0]).all():
            return "solver returned NaN"
        return ""

    def _check_inputs(self, now_s: float, inputs: ControlInputs | None, forecast: Any) -> str:
        """Return why the inputs cannot be used, or "" when they can."""
        if inputs is None:
            return "missing inputs: no measurement or forecast times"
        if not math.isfinite(now_s):
            return f"invalid current time {now_s}"
        r, max_age = self.rooms, self.config.max_input_age_s
        if inputs.temperature_c.shape != (r,):
            return (
                f"measurement is for {inputs.temperature_c.shape[0]} rooms, the controller has {r}"
            )
        missing = [self.room_names[i] for i in np.flatnonzero(~np.isfinite(inputs.temperature_c))]
        if missing:
            return f"missing temperature in {', '.join(missing)}"
        for name, stamp in (
            ("measurement", inputs.measurement_time_s),
            ("forecast", inputs.forecast_time_s),
            ("energy estimate", inputs.energy_time_s),
        ):
            if stamp is None and name == "energy estimate":
                continue
            if stamp is None or not math.isfinite(stamp):
                return f"missing {name} time"
            age = now_s - stamp
            if abs(age) > max_age:
                return f"stale {name}: age {age:.0f} s exceeds {max_age:.0f} s"
        if isinstance(forecast, Forecast):
            if forecast.horizon < self.config.horizon:
                return (
                    f"forecast covers {forecast.horizon} steps, the horizon is "
                    f"{self.config.horizon}"
                )
            if not (np.isfinite(forecast.ambient_c).all() and np.isfinite(forecast.ghi_w_m2).all()):
                return "forecast contains non-finite values"
        return ""

    def _normal(self, duty: np.ndarray, solution: MpcSolution | None, mode: int) -> ControlDecision:
        recovered = self._in_fallback
        self._in_fallback = False
        self._fallback_on = None
        return ControlDecision(
            duty=np.asarray(duty, dtype=float),
            solution=solution,
            fallback=False,
            fallback_reason="",
            fallback_started=False,
            recovered=recovered,
            mode=mode,
        )

    def _fallback(
        self,
        temperature_c: np.ndarray,
        problem: MpcProblem,
        mode: int,
        reason: str,
        solution: MpcSolution | None,
    ) -> ControlDecision:
        started = not self._in_fallback
        self._in_fallback = True
        duty, self._fallback_on = hysteresis_duty(
            temperature_c,
            problem.lower_c[0],
            problem.upper_c[0],
            mode,
            self.config.band_k,
            self._fallback_on,
            problem.duty_max,
        )
        return ControlDecision(
            duty=duty,
            solution=solution,
            fallback=True,
            fallback_reason=reason,
            fallback_started=started,
            recovered=False,
            mode=mode,
        )


def _inputs_from(history: Any, forecast: Any) -> ControlInputs | None:
    """Read the latest temperatures and input times from a Dataset-like history."""
    try:
        times = np.asarray(history.time_s, dtype=float)
        temps = np.asarray(history.temperature_c, dtype=float)
        forecast_times = np.asarray(forecast.time_s, dtype=float)
        if times.size == 0 or temps.ndim != 2 or forecast_times.size == 0:
            return None
        return ControlInputs(
            temperature_c=temps[-1],
            measurement_time_s=float(times[-1]),
            forecast_time_s=float(forecast_times[0]),
        )
    except (AttributeError, TypeError, ValueError):
        return None


def _latest_temperature(inputs: ControlInputs | None, rooms: int) -> np.ndarray:
    """The latest room temperatures (R,), °C, or NaN when the inputs do not have them."""
    if inputs is not None and inputs.temperature_c.shape == (rooms,):
        return inputs.temperature_c
    return np.full(rooms, np.nan)


def _describe(error: BaseException) -> str:
    text = str(error)
    return f"{type(error).__name__}: {text}" if text else type(error).__name__
