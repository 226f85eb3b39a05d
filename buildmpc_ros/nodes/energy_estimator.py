"""energy_estimator: per-room energy from the heat meter and the valve states.

Pairs each ``/plant/heat_meter`` sample with the ``/plant/valves/state`` message of the same
stamp (the valve states that held during the meter's period), allocates the metered energy to
the open valves in proportion to their design mass flows (the paper's
Q_i = Q_total m_i b_i / Σ_j m_j b_j) and publishes ``/rooms/energy`` (``RoomEnergy``) at every
control instant, integrated over the control step. A room whose valve stayed closed gets
exactly zero. Samples stamped more than a control step ahead of the node clock are dropped
(they would hold the pairing buffers). When the meter sample of a control instant never
comes (a message of a later raw step arrives first), the step is closed with what it has,
flagged invalid: its energy must not leak into the next step.
"""

from __future__ import annotations

import math

import numpy as np

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.estimator import EnergyEstimator
from buildmpc_ros.msg import HeatMeter, RoomEnergy, ValveStates
from buildmpc_ros.nodes.base import RELIABLE_QOS, BuildmpcNode, ConfigError, run_node, stamp_to_s
from buildmpc_ros.nodes.convert import MessageError, room_energy_msg, valves_from_msg

#: Unmatched samples kept while waiting for their partner; older ones are dropped.
_MAX_PENDING = 120


class EnergyEstimatorNode(BuildmpcNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("energy_estimator", **kwargs)
        try:
            self.config = LoopConfig.from_dict(self.parameters_dict())
            flows = np.array(self.config.building.design_mass_flows_kg_s)
            self.estimator = EnergyEstimator(self.config.room_names, flows, self.config.step_s)
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.rooms = self.config.room_names
        self.publisher = self.create_publisher(RoomEnergy, topics.ROOM_ENERGY, RELIABLE_QOS)
        self.create_subscription(HeatMeter, topics.HEAT_METER, self.on_meter, RELIABLE_QOS)
        self.create_subscription(ValveStates, topics.VALVE_STATES, self.on_valves, RELIABLE_QOS)
        self._meters: dict[float, HeatMeter] = {}
        self._valves: dict[float, np.ndarray] = {}
        self._supply_sum = 0.0
        self._supply_weight = 0.0
        self._mode = HeatMeter.MODE_OFF
        self._valid = True
        self._open_instant: float | None = None  # control instant seen but not yet closed
        self._last_closed_s = -math.inf
        self._first_instant_s: float | None = None

    def on_meter(self, message: HeatMeter) -> None:
        stamp_s = stamp_to_s(message.header.stamp)
        if self.off_clock("HeatMeter", stamp_s, self.config.step_s):
            return
        self.close_overdue(stamp_s)
        self._meters[stamp_s] = message
        self.match()

    def on_valves(self, message: ValveStates) -> None:
        try:
            stamp_s, states = valves_from_msg(message, self.rooms)
        except MessageError as error:
            self.get_logger().warning(f"dropped: {error}", throttle_duration_sec=60.0)
            return
        if self.off_clock("ValveStates", stamp_s, self.config.step_s):
            return
        self.close_overdue(stamp_s)
        self._valves[stamp_s] = states
        self.match()

    def close_overdue(self, stamp_s: float) -> None:
        """Close the step of a control instant whose meter sample did not come."""
        open_s = self._open_instant
        if open_s is not None and stamp_s > open_s:
            self._open_instant = None
            # The first instant ends no metered step: nothing was missed (start-up).
            if open_s > self._last_closed_s and open_s != self._first_instant_s:
                self.episode(
                    "meter",
                    True,
                    f"no heat meter sample for {open_s:.0f} s: steps without RoomEnergy",
                    "heat meter samples again",
                )
                if self.estimator.pending_period_s > 0:
                    self._valid = False
                    self.publish(open_s)
        if self.config.is_control_instant(stamp_s) and stamp_s > self._last_closed_s:
            self._open_instant = stamp_s
            if self._first_instant_s is None:
                self._first_instant_s = stamp_s

    def match(self) -> None:
        for stamp_s in sorted(set(self._meters) & set(self._valves)):
            self.add(stamp_s, self._meters.pop(stamp_s), self._valves.pop(stamp_s))
        for pending in (self._meters, self._valves):
            while len(pending) > _MAX_PENDING:
                pending.pop(min(pending))
                self._valid = False

    def add(self, stamp_s: float, meter: HeatMeter, valves: np.ndarray) -> None:
        self.episode("meter", False, "", "heat meter samples again")
        if meter.valid and meter.period_s > 0 and math.isfinite(meter.thermal_power_w):
            self.estimator.add_sample(meter.thermal_power_w, meter.period_s, valves)
            if math.isfinite(meter.supply_temperature_c):
                self._supply_sum += meter.supply_temperature_c * meter.period_s
                self._supply_weight += meter.period_s
            self._mode = meter.mode
        elif meter.period_s > 0:
            self._valid = False
        if self.config.is_control_instant(stamp_s) and self.estimator.pending_period_s > 0:
            self.publish(stamp_s)

    def publish(self, stamp_s: float) -> None:
        energy = self.estimator.close_step()
        supply = self._supply_sum / self._supply_weight if self._supply_weight else math.nan
        valid = self._valid and energy.period_s >= self.config.step_s - 1e-6
        message = room_energy_msg(
            stamp_s, self.rooms, energy, supply, self._mode, valid, self.config.step_s
        )
        self.publisher.publish(message)
        self._supply_sum = self._supply_weight = 0.0
        self._valid = True
        self._last_closed_s = max(self._last_closed_s, stamp_s)


def main(args=None) -> int:
    return run_node(EnergyEstimatorNode, args)
