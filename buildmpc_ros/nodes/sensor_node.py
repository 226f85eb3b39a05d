"""sensor_node: raw 1-min room readings → one checked room state per control step.

Subscribes ``/plant/rooms/<room>/temperature`` (``sensor_msgs/Temperature``) for each room of
the building and publishes ``/rooms/state`` (``RoomStates``) at every control instant: the mean
of the valid readings of the step, with a quality flag per room (NaN/inf, out of range, stale,
frozen, missing). A step closes as soon as every room has reported for the control instant;
if a room stays silent, it closes ``completion_timeout_s`` of wall time after the instant
began (the node clock reached it, or the first reading stamped at it arrived), with the
silent room flagged. So a step closes even when no reading of the instant comes at all
(every sensor silent, or readings stamped in the past after a clock jump).
"""

from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import Temperature

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.sensing import RoomStateAggregator
from buildmpc_ros.core.units import HOUR_S
from buildmpc_ros.msg import RoomStates
from buildmpc_ros.nodes.base import RELIABLE_QOS, BuildmpcNode, ConfigError, run_node, stamp_to_s
from buildmpc_ros.nodes.convert import room_states_msg


class SensorNode(BuildmpcNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("sensor_node", **kwargs)
        try:
            params = self.parameters_dict()
            self.config = LoopConfig.from_dict(params)
            sensor = params.get("sensor", {})
            self.aggregator = RoomStateAggregator(
                self.config.room_names,
                self.config.step_s,
                min_c=float(sensor.get("min_c", -10.0)),
                max_c=float(sensor.get("max_c", 50.0)),
                stale_after_s=float(sensor.get("stale_after_s", 600.0)),
                freeze_after_s=float(sensor.get("freeze_after_s", 6 * HOUR_S)),
            )
            self.completion_timeout_s = float(sensor.get("completion_timeout_s", 0.5))
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.rooms = self.config.room_names
        self.publisher = self.create_publisher(RoomStates, topics.ROOM_STATES, RELIABLE_QOS)
        for room in self.rooms:
            self.create_subscription(
                Temperature,
                topics.room_temperature_topic(room),
                lambda message, room=room: self.on_reading(room, message),
                RELIABLE_QOS,
            )
        self._pending_instant: float | None = None
        self._reported: set[str] = set()
        self._first_reading_wall = 0.0
        self._last_closed = -float("inf")
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self.on_watchdog, clock=wall)

    def on_tick(self, now_s: float) -> None:
        if self.config.is_control_instant(now_s):
            self.begin_instant(now_s)

    def begin_instant(self, instant_s: float) -> None:
        if self._pending_instant is None and instant_s > self._last_closed:
            self._pending_instant = instant_s
            self._reported = set()
            self._first_reading_wall = time.monotonic()

    def on_reading(self, room: str, message: Temperature) -> None:
        stamp_s = stamp_to_s(message.header.stamp)
        if self.off_clock(f"{room}: reading", stamp_s, self.config.step_s):
            return
        if stamp_s <= self._last_closed:
            self.get_logger().warning(
                f"{room}: reading stamped {stamp_s:.0f} s is before the last closed step",
                throttle_duration_sec=60.0,
            )
            return
        if self._pending_instant is not None and stamp_s > self._pending_instant:
            self.close(self._pending_instant)  # the step ended without this room
        reason = self.aggregator.add_reading(room, stamp_s, message.temperature, now_s=stamp_s)
        if reason is not None:
            self.get_logger().warning(
                f"{room}: reading dropped: {reason}", throttle_duration_sec=60.0
            )
        if self.config.is_control_instant(stamp_s):
            self.begin_instant(stamp_s)
            if self._pending_instant == stamp_s:
                self._reported.add(room)
                if self._reported == set(self.rooms):
                    self.close(stamp_s)

    def on_watchdog(self) -> None:
        if self._pending_instant is None:
            return
        if time.monotonic() - self._first_reading_wall > self.completion_timeout_s:
            missing = sorted(set(self.rooms) - self._reported)
            self.get_logger().warning(
                f"no reading from {missing} for {self._pending_instant:.0f} s; closing the step",
                throttle_duration_sec=600.0,
            )
            self.close(self._pending_instant)

    def close(self, instant_s: float) -> None:
        sample = self.aggregator.close_step(instant_s)
        self.publisher.publish(room_states_msg(sample, self.rooms, self.config.step_s))
        self._pending_instant = None
        self._last_closed = instant_s


def main(args=None) -> int:
    return run_node(SensorNode, args)
