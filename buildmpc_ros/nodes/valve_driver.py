"""valve_driver: pulse-width modulation of duty cycles onto on/off valves.

Subscribes ``/control/duty_cycles`` and publishes ``/valves/command`` (``ValveStates``) once per
raw step: within each control period a valve is open first for duty × period (rounded to
whole raw steps, with ``pwm.min_on_s`` / ``pwm.min_off_s``), then closed.

The raw step is driven by the plant's ``/plant/valves/state`` messages (``tick_source:
plant``, for lock-step simulation: the driver answers each plant step, and at a control
instant it waits for that step's duty cycles) or by a timer on the node clock
(``tick_source: timer``, for hardware). Without a duty cycle for the current period the
valves are commanded closed.
"""

from __future__ import annotations

import math

from rclpy.clock import Clock, ClockType

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.pwm import PwmConfig, PwmDriver
from buildmpc_ros.msg import DutyCycles, ValveStates
from buildmpc_ros.nodes.base import (
    RELIABLE_QOS,
    BuildmpcNode,
    ConfigError,
    run_node,
    s_to_stamp,
    stamp_to_s,
)
from buildmpc_ros.nodes.convert import MessageError, duty_from_msg

TICK_SOURCES = ("plant", "timer")


class ValveDriverNode(BuildmpcNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("valve_driver", **kwargs)
        try:
            params = self.parameters_dict()
            self.config = LoopConfig.from_dict(params)
            pwm = params.get("pwm", {})
            self.driver = PwmDriver(
                self.config.room_names,
                PwmConfig(
                    period_s=self.config.step_s,
                    raw_step_s=self.config.raw_step_s,
                    min_on_s=float(pwm.get("min_on_s", 0.0)),
                    min_off_s=float(pwm.get("min_off_s", 0.0)),
                ),
            )
            self.tick_source = pwm.get("tick_source", "plant")
            self.duty_timeout_s = float(pwm.get("duty_timeout_s", 15.0))
            if self.tick_source not in TICK_SOURCES:
                raise ValueError(f"pwm.tick_source must be one of {TICK_SOURCES}")
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.rooms = self.config.room_names
        self.publisher = self.create_publisher(ValveStates, topics.VALVE_COMMAND, RELIABLE_QOS)
        # Refilled for every command (publishing serialises it at once and keeps nothing):
        # one command per raw step.
        self._command_msg = ValveStates(room_names=list(self.rooms))
        self.create_subscription(DutyCycles, topics.DUTY_CYCLES, self.on_duty, RELIABLE_QOS)
        self._waiting_tick: float | None = None
        self._latest_period_s: float | None = None
        self._waiting_since_s = 0.0
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        if self.tick_source == "plant":
            self.create_subscription(
                ValveStates, topics.VALVE_STATES, self.on_plant_step, RELIABLE_QOS
            )
            self.create_timer(0.05, self.on_watchdog, clock=self._wall)
        else:
            self.create_timer(self.config.raw_step_s, self.on_timer)

    def on_duty(self, message: DutyCycles) -> None:
        try:
            start_s, duty = duty_from_msg(message, self.rooms)
            self.driver.set_duty(duty, start_s)
            self._latest_period_s = start_s
            self.episode("duty", False, "", "duty cycles again")
        except (MessageError, ValueError) as error:
            self.get_logger().warning(f"dropped: {error}", throttle_duration_sec=60.0)
            return
        if self._waiting_tick is not None and self.driver.active(self._waiting_tick):
            self.command(self._waiting_tick)

    def on_plant_step(self, message: ValveStates) -> None:
        tick_s = stamp_to_s(message.header.stamp)
        if self.config.is_control_instant(tick_s) and not self._has_period(tick_s):
            self._waiting_tick = tick_s  # answer once the controller has spoken
            self._waiting_since_s = self._wall.now().nanoseconds * 1e-9
            return
        self.command(tick_s)

    def on_watchdog(self) -> None:
        if self._waiting_tick is None:
            return
        waited = self._wall.now().nanoseconds * 1e-9 - self._waiting_since_s
        if waited > self.duty_timeout_s:
            self.episode(
                "duty",
                True,
                f"no duty cycles for the period at {self._waiting_tick:.0f} s after "
                f"{waited:.1f} s; valves closed",
                "duty cycles again",
            )
            self.command(self._waiting_tick)

    def on_timer(self) -> None:
        now_s = self.now_s()
        self.command(math.floor(now_s / self.config.raw_step_s) * self.config.raw_step_s)

    def _has_period(self, tick_s: float) -> bool:
        return self._latest_period_s is not None and abs(self._latest_period_s - tick_s) < 1e-3

    def command(self, tick_s: float) -> None:
        self._waiting_tick = None
        message = self._command_msg
        message.header.stamp = s_to_stamp(tick_s)
        message.open = [bool(v) for v in self.driver.valve_states(tick_s)]
        self.publisher.publish(message)


def main(args=None) -> int:
    return run_node(ValveDriverNode, args)
