"""hysteresis_controller: the building's baseline controller.

Heating keeps each room between its set point and ``band_k`` (1 K) below, cooling between the
set point and ``band_k`` above; the valve is fully open (duty 1) or closed (duty 0) for the
whole control step. Subscribes ``/rooms/state`` and ``/plant/heat_meter`` (for the heating or
cooling mode), publishes ``/control/duty_cycles``, the topic the MPC uses too.

Parameters (``hysteresis.*``): ``band_k`` (1.0), ``setpoint_source`` ("occupant": the fixed
occupant set points ``setpoint.heating_c`` / ``setpoint.cooling_c``; "schedule": follow the
MPC's comfort schedule), ``mode`` ("auto": follow the heat meter, or "heating"/"cooling").
The band, the set points and the comfort schedule can change while the node runs (``ros2
param set``) and take effect from the next control step; the valves' latched states are kept.
"""

from __future__ import annotations

from collections.abc import Callable

from buildmpc_ros.bags import topics
from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.msg import DutyCycles, HeatMeter, RoomStates
from buildmpc_ros.nodes.base import (
    RELIABLE_QOS,
    BuildmpcNode,
    ConfigError,
    run_node,
    stamp_to_s,
)
from buildmpc_ros.nodes.convert import MessageError, duty_msg, room_states_from_msg


class HysteresisControllerNode(BuildmpcNode):
    LIVE_PARAMETERS = ("hysteresis.band_k", "setpoint.", "comfort.")

    def __init__(self, **kwargs) -> None:
        super().__init__("hysteresis_controller", **kwargs)
        try:
            params = self.parameters_dict()
            self.config = LoopConfig.from_dict(params)
            self.controller = BaselineController.from_dict(
                self.config, params.get("hysteresis", {})
            )
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.rooms = self.config.room_names
        # (stamp, mode) of the two latest meter samples: the decision at t uses the latest one
        # stamped before t, which lock step guarantees has been received.
        self.meter_modes: list[tuple[float, int]] = []
        self.publisher = self.create_publisher(DutyCycles, topics.DUTY_CYCLES, RELIABLE_QOS)
        self.create_subscription(RoomStates, topics.ROOM_STATES, self.on_states, RELIABLE_QOS)
        self.create_subscription(HeatMeter, topics.HEAT_METER, self.on_meter, RELIABLE_QOS)
        self.declare_live_defaults({"hysteresis.band_k": self.controller.band_k})

    def live_update(self, params: dict) -> Callable[[], None]:
        config = LoopConfig.from_dict(params)
        controller = BaselineController.from_dict(config, params.get("hysteresis", {}))
        controller.hysteresis.state = self.controller.hysteresis.state

        def apply() -> None:
            self.config, self.controller = config, controller

        return apply

    def on_meter(self, message: HeatMeter) -> None:
        stamp = stamp_to_s(message.header.stamp)
        self.meter_modes = sorted([*self.meter_modes, (stamp, int(message.mode))])[-2:]

    def mode_before(self, time_s: float) -> int:
        earlier = [mode for stamp, mode in self.meter_modes if stamp < time_s - 1e-6]
        return earlier[-1] if earlier else HeatMeter.MODE_OFF

    def on_states(self, message: RoomStates) -> None:
        try:
            time_s, temperature = room_states_from_msg(message, self.rooms)
        except MessageError as error:
            self.get_logger().warning(f"dropped: {error}", throttle_duration_sec=60.0)
            return
        duty = self.controller.update(time_s, temperature, self.mode_before(time_s))
        self.publisher.publish(
            duty_msg(time_s, self.rooms, duty, self.config.step_s, self.controller.name)
        )


def main(args=None) -> int:
    return run_node(HysteresisControllerNode, args)
