"""hysteresis_controller: the building's baseline controller.

Heating keeps each room between its set point and ``band_k`` (1 K) below, cooling between the
set point and ``band_k`` above; the valve is fully open (duty 1) or closed (duty 0) for the
whole control step. Subscribes ``/rooms/state`` and ``/plant/heat_meter`` (for the heating or
cooling mode), publishes ``/control/duty_cycles``, the topic the MPC uses too.

Parameters (``hysteresis.*``): ``band_k`` (1.0), ``setpoint_source`` ("occupant": the fixed
occupant set points ``setpoint.heating_c`` / ``setpoint.cooling_c``; "schedule": follow the
MPC's comfort schedule), ``mode`` ("auto": follow the heat meter, or "heating"/"cooling").
"""

from __future__ import annotations

from buildmpc_ros.bags import topics
from buildmpc_ros.core.baseline import BaselineController
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.msg import DutyCycles, HeatMeter, RoomStates
from buildmpc_ros.nodes.base import RELIABLE_QOS, BuildmpcNode, ConfigError, run_node
from buildmpc_ros.nodes.convert import MessageError, duty_msg, room_states_from_msg


class HysteresisControllerNode(BuildmpcNode):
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
        self.meter_mode = HeatMeter.MODE_OFF
        self.publisher = self.create_publisher(DutyCycles, topics.DUTY_CYCLES, RELIABLE_QOS)
        self.create_subscription(RoomStates, topics.ROOM_STATES, self.on_states, RELIABLE_QOS)
        self.create_subscription(HeatMeter, topics.HEAT_METER, self.on_meter, RELIABLE_QOS)

    def on_meter(self, message: HeatMeter) -> None:
        self.meter_mode = int(message.mode)

    def on_states(self, message: RoomStates) -> None:
        try:
            time_s, temperature = room_states_from_msg(message, self.rooms)
        except MessageError as error:
            self.get_logger().warning(f"dropped: {error}", throttle_duration_sec=60.0)
            return
        duty = self.controller.update(time_s, temperature, self.meter_mode)
        self.publisher.publish(
            duty_msg(time_s, self.rooms, duty, self.config.step_s, self.controller.name)
        )


def main(args=None) -> int:
    return run_node(HysteresisControllerNode, args)
