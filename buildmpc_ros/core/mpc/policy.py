"""The MPC as a controller of the loop: model + comfort schedule + solver + fallback.

:class:`MpcPolicy` turns what the loop knows at a control instant (recent history, the
forecast, the mode) into the model's prediction, the comfort problem over the horizon and one
:class:`~buildmpc_ros.core.mpc.controller.MpcController` step. The ``mpc_node`` and the core
simulation both use it. :class:`OraclePolicy` is the same problem with the plant's own model
and perfect forecasts: the bound on what any data-driven MPC can reach here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.history import DatasetBuilder
from buildmpc_ros.core.mpc.controller import ControlDecision, ControllerConfig, MpcController
from buildmpc_ros.core.mpc.problem import MpcProblem, MpcWeights
from buildmpc_ros.core.time_cache import make_room
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, MODE_OFF, Forecast
from buildmpc_ros.core.units import DAY_S


@dataclass(frozen=True)
class MpcSettings:
    """The MPC's own parameters (``mpc.*`` in the params file).

    Attributes
    ----------
    input_weight : float
        R, weight of the squared duty per step.
    slack_weight : float
        λ, weight of the comfort slack in K per step.
    time_limit_s : float
        Wall-time limit of one solve, s; past it the fallback acts.
    max_input_age_s : float
        Oldest accepted measurement, forecast or energy estimate, s.
    """

    input_weight: float = 1.0
    slack_weight: float = 100.0
    time_limit_s: float = 10.0
    max_input_age_s: float = 600.0

    @classmethod
    def from_dict(cls, params: dict[str, Any]) -> MpcSettings:
        known = {"input_weight", "slack_weight", "time_limit_s", "max_input_age_s"}
        return cls(**{k: float(v) for k, v in params.items() if k in known})


# Comfort bounds by (schedule, season) and exact instant. ``ComfortSchedule.bounds`` is
# elementwise but converts time zones through pandas (milliseconds per call), so on a miss the
# bounds of the next two days on the control grid are computed at once.
_BOUNDS: dict[tuple[Any, int], dict[float, tuple[float, float]]] = {}
_BOUNDS_MAX = 100_000
_BOUNDS_AHEAD_S = 2 * DAY_S


def _comfort_bounds(
    config: LoopConfig, ends_s: np.ndarray, season: int
) -> tuple[np.ndarray, np.ndarray]:
    cache = _BOUNDS.setdefault((config.comfort, season), {})
    keys = ends_s.tolist()
    if any(t not in cache for t in keys):
        count = max(int(_BOUNDS_AHEAD_S // config.step_s), len(keys))
        query = ends_s[0] + config.step_s * np.arange(count)
        query = np.unique(np.concatenate([ends_s, query]))
        make_room(cache, float(query[0]), query.size, _BOUNDS_MAX)
        lower, upper = config.comfort.bounds(query, season)
        values = zip(
            np.asarray(lower, float).tolist(), np.asarray(upper, float).tolist(), strict=True
        )
        cache.update(zip(query.tolist(), values, strict=True))
    lower = np.array([cache[t][0] for t in keys])
    upper = np.array([cache[t][1] for t in keys])
    return lower, upper


def comfort_problem(config: LoopConfig, time_s: float, mode: int) -> MpcProblem:
    """Comfort bounds at the end of each horizon step from ``time_s`` (N, R)."""
    n, rooms = config.horizon_steps, len(config.room_names)
    ends = time_s + config.step_s * (np.arange(n) + 1.0)
    season = mode if mode in (MODE_HEATING, MODE_COOLING) else MODE_HEATING
    lower, upper = _comfort_bounds(config, ends, season)
    return MpcProblem(
        lower_c=np.repeat(np.asarray(lower, float)[:, None], rooms, 1),
        upper_c=np.repeat(np.asarray(upper, float)[:, None], rooms, 1),
    )


def forecast_at(
    config: LoopConfig,
    time_s: float,
    ambient_c: np.ndarray,
    ghi_w_m2: np.ndarray,
    supply_c: float,
    mode: int,
) -> Forecast:
    n = config.horizon_steps
    return Forecast(
        time_s=time_s + config.step_s * np.arange(n),
        step_s=config.step_s,
        ambient_c=np.asarray(ambient_c[:n], float),
        ghi_w_m2=np.asarray(ghi_w_m2[:n], float),
        supply_c=float(supply_c),
        mode=int(mode),
    )


def mode_is_metered(recent: Any, mode: int) -> bool:
    """Whether ``mode`` comes from the heat meter rather than from the start-up default.

    Before the first per-room energy estimate (RoomEnergy) the caller has no metered mode and
    passes "off"; the history then holds no energy, supply or metered mode. The node and the
    core loop both decide through this rule, so they flag the same instants.
    """
    if mode != MODE_OFF:
        return True
    try:
        return bool(
            np.any(np.isfinite(recent.energy_j))
            or np.any(np.isfinite(recent.supply_c))
            or np.any(np.asarray(recent.mode) != MODE_OFF)
        )
    except AttributeError:
        return True


def make_controller(config: LoopConfig, settings: MpcSettings, predictor: Any) -> MpcController:
    """The MPC controller of ``config``'s rooms, horizon and step with ``settings``."""
    return MpcController(
        config.room_names,
        ControllerConfig(
            horizon=config.horizon_steps,
            step_s=config.step_s,
            weights=MpcWeights(settings.input_weight, settings.slack_weight),
            time_limit_s=settings.time_limit_s,
            max_input_age_s=settings.max_input_age_s,
        ),
        predictor,
    )


class MpcPolicy:
    """MPC with a data-driven model (ARMAX, RF → QP; ICNN → convex NLP).

    Parameters
    ----------
    config : LoopConfig
    model : DynamicsModel
        A fitted model for the building's rooms and control step.
    settings : MpcSettings
    """

    def __init__(self, config: LoopConfig, model: Any, settings: MpcSettings) -> None:
        if list(model.room_names) != config.room_names:
            raise ValueError(
                f"the model is for rooms {list(model.room_names)}, the building has "
                f"{config.room_names}"
            )
        if abs(model.step_s - config.step_s) > 1e-6:
            raise ValueError(
                f"the model's step is {model.step_s} s, the control step is {config.step_s} s"
            )
        self.config = config
        self.model = model
        self.settings = settings
        self.name = f"mpc_{model.family}"
        self.controller = make_controller(config, settings, self.predict)
        self.last_decision: ControlDecision | None = None
        self.last_problem: MpcProblem | None = None

    @property
    def history_rows(self) -> int:
        return int(self.model.lags_required)

    def predict(self, history: Any, forecast: Forecast) -> Any:
        # A model that keeps its recursion (ARMAX) hands it over: the solver condenses it
        # for small problems and keeps the sparse form for large ones.
        if hasattr(self.model, "recursion"):
            return self.model.recursion(history, forecast)
        if self.model.is_affine:
            return self.model.affine(history, forecast)
        # ICNN: the network in NumPy with its exact Jacobian (callable on tensors too).
        return self.model.plan_model(self.model.timeline(history, forecast))

    def step(
        self, time_s: float, history: DatasetBuilder, forecast: Forecast, mode: int
    ) -> ControlDecision:
        """Decide the duty cycles for the step starting at ``time_s``."""
        recent = history.dataset(until_s=time_s, rows=self.history_rows)
        problem = comfort_problem(self.config, time_s, mode)
        decision = self.controller.step(
            time_s, recent, forecast, problem, mode, mode_known=mode_is_metered(recent, mode)
        )
        self.last_decision, self.last_problem = decision, problem
        return decision

    def decide(self, context: Any) -> np.ndarray:
        """The core simulation's controller interface."""
        forecast = forecast_at(
            self.config,
            context.time_s,
            context.forecast_ambient_c,
            context.forecast_ghi_w_m2,
            context.step_supply_c,
            context.step_mode,
        )
        return self.step(context.time_s, context.history, forecast, context.step_mode).duty

    @property
    def last_report(self) -> dict:
        return decision_report(self.last_decision)


class OraclePolicy:
    """The same MPC problem solved with the plant's own model from its true state.

    Only the core simulation can run it (it reads the plant); forecasts are perfect (the
    simulation passes the true weather when its forecast error model is "none").
    """

    name = "oracle"

    def __init__(self, config: LoopConfig, settings: MpcSettings) -> None:
        self.config = config
        self.controller = make_controller(config, settings, self._predict)
        self._plant = None
        self.last_decision: ControlDecision | None = None

    def _predict(self, history: Any, forecast: Forecast) -> Any:
        return self._plant.linear_prediction(forecast)

    def decide(self, context: Any) -> np.ndarray:
        self._plant = context.plant
        forecast = forecast_at(
            self.config,
            context.time_s,
            context.forecast_ambient_c,
            context.forecast_ghi_w_m2,
            context.step_supply_c,
            context.step_mode,
        )
        recent = context.history.dataset(until_s=context.time_s, rows=1)
        problem = comfort_problem(self.config, context.time_s, context.step_mode)
        self.last_decision = self.controller.step(
            context.time_s, recent, forecast, problem, context.step_mode
        )
        return self.last_decision.duty

    @property
    def last_report(self) -> dict:
        return decision_report(self.last_decision)


def decision_report(decision: ControlDecision | None) -> dict:
    """The numbers of one decision that studies keep (solve time, status, fallback)."""
    if decision is None:
        return {}
    solution = decision.solution
    return {
        "fallback": decision.fallback,
        "fallback_reason": decision.fallback_reason,
        "status": solution.status if solution is not None else "",
        "solve_time_s": solution.solve_time_s if solution is not None else float("nan"),
        "objective": solution.objective if solution is not None else float("nan"),
    }
