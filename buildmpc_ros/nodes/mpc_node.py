"""mpc_node: model predictive control of the rooms' valves.

Loads a model file (``mpc.model_file``: ARMAX, RF, PICNN or FICNN, trained with ``buildmpc
train``; checked against the building's rooms and control step) and, at every control
instant t, once it has the room states, the per-room energy of the step that ended, the
forecast and the weather of t (or ``mpc.input_timeout_s`` of wall time has passed), solves the
MPC problem (stage cost u R u + λ ε, soft comfort bounds from the schedule, 0 ≤ u ≤ 1):
a QP for ARMAX/RF (DAQP on the condensed form for small problems, PIQP on the sparse form
for large ones), a convex problem with exact gradients for the ICNN. It publishes
the first duty cycles on ``/control/duty_cycles`` and the plan on ``/mpc/plan``. When the
solver fails, hits ``mpc.time_limit_s``, the inputs are stale or missing, or the model does not
fit, it publishes the hysteresis law on the latest measurement instead, flagged as fallback;
it logs once at the onset and once at recovery. Without a heat meter sample (no RoomEnergy)
it keeps the last metered mode; before the first one it has none, and its decision is a
flagged fallback (valves closed) rather than a silent "off"; without a fresh forecast it holds
the last one (stale, so it falls back). Once its clock runs, inputs stamped more than a
control step ahead of it, or older than the history it keeps, are dropped (logged): its inputs
must be stamped on its own clock (sim time from ``/clock``, or wall time on hardware).

Faults (``faults.scenario_file``, starts in hours from ``faults.run_start``): it plays
``solver_time_limit`` (the solver gets the fault's time limit inside the window).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from rclpy.clock import Clock, ClockType

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.faults import SolverTimeLimit
from buildmpc_ros.core.history import DatasetBuilder
from buildmpc_ros.core.models.files import load_model_for
from buildmpc_ros.core.mpc.policy import MpcPolicy, MpcSettings, forecast_at
from buildmpc_ros.core.types import MODE_NAMES
from buildmpc_ros.core.units import HOUR_S
from buildmpc_ros.msg import (
    DutyCycles,
    MpcPlan,
    RoomEnergy,
    RoomStates,
    WeatherForecast,
    WeatherObservation,
)
from buildmpc_ros.nodes.base import (
    RELIABLE_QOS,
    BuildmpcNode,
    ConfigError,
    fault_schedule,
    run_node,
    stamp_to_s,
)
from buildmpc_ros.nodes.convert import (
    MessageError,
    duty_msg,
    header,
    room_order,
    room_states_from_msg,
    vector,
)

_STATUS = {
    "optimal": MpcPlan.STATUS_OPTIMAL,
    "inaccurate": MpcPlan.STATUS_INACCURATE,
    "failed": MpcPlan.STATUS_FAILED,
    "time_limit": MpcPlan.STATUS_TIME_LIMIT,
}

#: Forecasts and energy estimates kept by stamp: a few steps' worth, so that stamps that never
#: come due (far apart or out of order) cannot pile up.
_MAX_KEPT = 8


class MpcNode(BuildmpcNode):
    #: R, λ, the comfort schedule and the set points of the fallback law.
    LIVE_PARAMETERS = ("mpc.input_weight", "mpc.slack_weight", "comfort.", "setpoint.")

    def __init__(self, **kwargs) -> None:
        super().__init__("mpc_node", **kwargs)
        try:
            params = self.parameters_dict()
            self.config = LoopConfig.from_dict(params)
            mpc = params.get("mpc", {})
            model_file = mpc.get("model_file", "")
            if not model_file:
                raise ValueError("mpc.model_file must name a model file (buildmpc train)")
            model = load_model_for(model_file, self.config)
            self.policy = MpcPolicy(self.config, model, MpcSettings.from_dict(mpc))
            self.input_timeout_s = float(mpc.get("input_timeout_s", 2.0))
        except (ValueError, OSError) as error:
            raise ConfigError(f"mpc_node: {error}") from None
        building = self.config.building
        self.rooms = self.config.room_names
        self.faults = fault_schedule(self, params, self.rooms)
        self._solver_limit = SolverTimeLimit()
        self.history = DatasetBuilder(
            self.rooms,
            self.config.step_s,
            building.neighbours(),
            building.latitude_deg,
            building.longitude_deg,
            building.altitude_m,
            max_rows=self.policy.history_rows + 2,
        )
        self.duty_pub = self.create_publisher(DutyCycles, topics.DUTY_CYCLES, RELIABLE_QOS)
        self.plan_pub = self.create_publisher(MpcPlan, topics.MPC_PLAN, RELIABLE_QOS)
        self.create_subscription(RoomStates, topics.ROOM_STATES, self.on_states, RELIABLE_QOS)
        self.create_subscription(RoomEnergy, topics.ROOM_ENERGY, self.on_energy, RELIABLE_QOS)
        self.create_subscription(
            WeatherForecast, topics.WEATHER_FORECAST, self.on_forecast, RELIABLE_QOS
        )
        self.create_subscription(
            WeatherObservation, topics.WEATHER_OBSERVATION, self.on_weather, RELIABLE_QOS
        )
        self._forecasts: dict[float, WeatherForecast] = {}
        self._energy: dict[float, RoomEnergy] = {}
        self._weather_seen_s = -math.inf
        # The last RoomEnergy's mode and supply hold while the heat meter is silent.
        self._last_energy_s = -math.inf
        self._last_mode = 0
        self._last_supply_c = math.nan
        self._pending: tuple[float, np.ndarray] | None = None
        self._pending_since = 0.0
        self._first_instant: float | None = None
        self.create_timer(0.05, self.on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        settings = self.policy.settings
        self.declare_live_defaults(
            {"mpc.input_weight": settings.input_weight, "mpc.slack_weight": settings.slack_weight}
        )

    def live_update(self, params: dict) -> Callable[[], None]:
        config = LoopConfig.from_dict(params)
        policy = MpcPolicy(config, self.policy.model, MpcSettings.from_dict(params.get("mpc", {})))

        def apply() -> None:
            self.config, self.policy = config, policy

        return apply

    # -- inputs -------------------------------------------------------------------------
    def stale_or_ahead(self, what: str, *stamps_s: float) -> bool:
        """Whether a stamp lies more than a control step ahead of the node clock or before the
        history kept (it would hold a history row or weather sum of its own, or make a decision
        for a long gone instant)."""
        behind_s = (self.history.max_rows + 1) * self.config.step_s
        return any(self.off_clock(what, t, self.config.step_s, behind_s) for t in stamps_s)

    def on_states(self, message: RoomStates) -> None:
        try:
            time_s, temperature = room_states_from_msg(message, self.rooms)
        except MessageError as error:
            self.get_logger().warning(f"dropped: {error}", throttle_duration_sec=60.0)
            return
        if self.stale_or_ahead("RoomStates", time_s):
            return
        if self._first_instant is None:
            self._first_instant = time_s
        if self._pending is not None and self._pending[0] < time_s:
            self.decide()  # the next step began: decide the pending one with what there is
        self.history.add_room_states(time_s, temperature)
        self._pending = (time_s, temperature)
        self._pending_since = time.monotonic()
        self.try_decide()

    def on_energy(self, message: RoomEnergy) -> None:
        try:
            order = room_order(message.room_names, self.rooms, "RoomEnergy")
            count = len(message.room_names)
            energy = vector(message.energy_j, count, "RoomEnergy.energy_j")[order]
            duty = vector(message.valve_duty, count, "RoomEnergy.valve_duty", finite=False)[order]
            if message.mode not in MODE_NAMES:  # the controller would raise on it
                raise MessageError(f"RoomEnergy.mode: unknown mode {message.mode}")
        except MessageError as error:
            self.get_logger().warning(f"dropped: {error}", throttle_duration_sec=60.0)
            return
        stamp_s = stamp_to_s(message.header.stamp)
        if self.stale_or_ahead("RoomEnergy", stamp_s, stamp_to_s(message.period_start)):
            return
        nan = np.full(len(self.rooms), math.nan)
        self.history.add_energy(
            stamp_to_s(message.period_start),
            energy if message.valid else nan,
            duty if message.valid else nan,
            message.supply_temperature_c if message.valid else math.nan,
            int(message.mode),
        )
        self._energy = {k: v for k, v in self._energy.items() if k > stamp_s - HOUR_S}
        self._energy[stamp_s] = message
        while len(self._energy) > _MAX_KEPT:  # the earliest received goes
            del self._energy[next(iter(self._energy))]
        if stamp_s >= self._last_energy_s:
            self._last_energy_s = stamp_s
            self._last_mode = int(message.mode)
            self._last_supply_c = float(message.supply_temperature_c)
        self.try_decide()

    def on_forecast(self, message: WeatherForecast) -> None:
        start_s = stamp_to_s(message.start)
        count = len(message.ambient_temperature_c)
        if (
            count < self.config.horizon_steps
            or len(message.global_horizontal_irradiance_w_m2) != count
            or not abs(message.step_s - self.config.step_s) <= 1e-6  # NaN too
        ):
            self.get_logger().warning(
                "dropped a forecast that does not cover the horizon at the control step",
                throttle_duration_sec=60.0,
            )
            return
        if self.stale_or_ahead("WeatherForecast", start_s):
            return
        self._forecasts = {k: v for k, v in self._forecasts.items() if k > start_s - HOUR_S}
        self._forecasts[start_s] = message
        while len(self._forecasts) > _MAX_KEPT:  # the earliest received goes
            del self._forecasts[next(iter(self._forecasts))]
        self.try_decide()

    def on_weather(self, message: WeatherObservation) -> None:
        stamp_s = stamp_to_s(message.header.stamp)
        if self.stale_or_ahead("WeatherObservation", stamp_s):
            return
        self.history.add_weather(
            stamp_s, message.ambient_temperature_c, message.global_horizontal_irradiance_w_m2
        )
        self._weather_seen_s = max(self._weather_seen_s, stamp_s)
        self.try_decide()

    # -- decision -----------------------------------------------------------------------
    def ready(self, time_s: float) -> bool:
        energy_expected = self._first_instant is not None and time_s > self._first_instant
        return (
            time_s in self._forecasts
            and self._weather_seen_s >= time_s
            and (time_s in self._energy or not energy_expected)
        )

    def try_decide(self) -> None:
        if self._pending is not None and self.ready(self._pending[0]):
            self.decide()

    def on_watchdog(self) -> None:
        if self._pending is not None and time.monotonic() - self._pending_since > (
            self.input_timeout_s
        ):
            self.decide()

    def decide(self) -> None:
        time_s, _ = self._pending
        self._pending = None
        # Without a forecast of t the controller gets the last one, stamped when it was
        # issued: too old, it falls back (``max_input_age_s``).
        issued = [start_s for start_s in self._forecasts if start_s <= time_s]
        forecast_msg = self._forecasts[max(issued)] if issued else None
        energy_msg = self._energy.get(time_s)
        if energy_msg is not None:
            supply, mode = energy_msg.supply_temperature_c, int(energy_msg.mode)
        else:  # heat meter silent: its last mode; the missing energy makes the MPC fall back
            supply, mode = self._last_supply_c, self._last_mode
        if forecast_msg is not None:
            forecast = forecast_at(
                self.config,
                stamp_to_s(forecast_msg.start),
                np.array(forecast_msg.ambient_temperature_c),
                np.array(forecast_msg.global_horizontal_irradiance_w_m2),
                supply,
                mode,
            )
        else:  # never had a forecast: the controller sees a stale one and falls back
            nan = np.full(self.config.horizon_steps, math.nan)
            forecast = forecast_at(self.config, time_s - 1e9, nan, nan, supply, mode)
        if self.faults is not None:
            limit_s = self.faults.solver_time_limit_s(time_s)
            self._solver_limit.apply(self.policy.controller, limit_s)
            self.episode(
                "solver",
                limit_s is not None,
                f"fault: solver time limit {limit_s} s",
                "fault over: solver time limit restored",
            )
        decision = self.policy.step(time_s, self.history, forecast, mode)
        self.episode(
            "fallback",
            decision.fallback,
            f"fallback to hysteresis: {decision.fallback_reason}",
            "MPC recovered from fallback",
        )
        self.duty_pub.publish(
            duty_msg(
                time_s,
                self.rooms,
                decision.duty,
                self.config.step_s,
                self.policy.name,
                fallback=decision.fallback,
            )
        )
        self.plan_pub.publish(self.plan_message(time_s, decision))

    def plan_message(self, time_s: float, decision) -> MpcPlan:
        problem = self.policy.last_problem
        solution = decision.solution
        n = self.config.horizon_steps

        def flat(array) -> list[float]:
            return [float(v) for v in np.asarray(array, float).reshape(-1)]

        message = MpcPlan(
            header=header(time_s),
            room_names=list(self.rooms),
            horizon=n,
            step_s=self.config.step_s,
            lower_bound_c=flat(problem.lower_c),
            upper_bound_c=flat(problem.upper_c),
            model_family=self.policy.model.family,
            fallback=decision.fallback,
            fallback_reason=decision.fallback_reason,
            status=MpcPlan.STATUS_SKIPPED,
        )
        if solution is not None:
            message.predicted_temperature_c = flat(solution.temperature_c)
            message.planned_duty = flat(solution.duty)
            message.slack_k = flat(solution.slack_k)
            message.objective = float(solution.objective)
            message.solver = solution.solver
            message.status = _STATUS.get(solution.status, MpcPlan.STATUS_FAILED)
            message.status_text = solution.status_text
            message.iterations = int(solution.iterations)
            message.solve_time_s = float(solution.solve_time_s)
        return message


def main(args=None) -> int:
    return run_node(MpcNode, args)
