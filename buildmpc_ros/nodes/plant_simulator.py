"""plant_simulator: the simulated apartment in place of the hardware.

Publishes, every raw step (1 min): ``/clock`` (sim mode), the raw room temperatures
``/plant/rooms/<room>/temperature`` (``sensor_msgs/Temperature``, with sensor noise and
quantisation), ``/plant/heat_meter`` (the unit's heat meter over the step), ``/plant/valves/state``
(the valve states that held during the step) and ``/plant/weather`` (the site's weather
station). Subscribes ``/valves/command``.

Time (``plant.time_mode``): ``sim`` runs in lock step: after publishing step t the plant waits
for the valve command stamped t, then advances; if none arrives within
``plant.command_timeout_s`` of wall time, the command counts as lost and the valves hold their
state. ``wall`` advances on a wall-time timer, ``plant.wall_rate`` sim seconds per second.

Faults (``faults.scenario_file``, see :mod:`buildmpc_ros.core.faults`): the plant plays the
lost valve link (commands ignored and counted lost, valves hold), the sensors (frozen,
drifting, NaN or silent readings), readings stamped in the past (clock jump), the stopped
heat meter (no ``/plant/heat_meter``) and opened blinds (solar gains multiplied); starts in
hours count from ``plant.start_time``. It logs each at onset and at its end.
The run ends after ``plant.duration_days`` (0: never); with ``plant.exit_when_finished`` the
process then exits (once every subscriber has acknowledged its last messages).

Start-up: in sim mode the first step is published once every output topic has a subscriber,
``/valves/command`` a publisher, and no new endpoint has appeared on the graph's topics for
0.5 s, or after ``plant.startup_wait_s`` of wall time (0: at once): nodes started as separate
processes need a moment to discover each other, and what is published before they have is
lost.
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Temperature
from std_msgs.msg import Header

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.faults import SENSOR_KINDS
from buildmpc_ros.core.plant import PlantStep, ThermalPlant
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.msg import HeatMeter, ValveStates, WeatherObservation
from buildmpc_ros.nodes.base import (
    RELIABLE_QOS,
    BuildmpcNode,
    ConfigError,
    fault_schedule,
    run_node,
    s_to_stamp,
)
from buildmpc_ros.nodes.convert import MessageError, header, valves_from_msg

TIME_MODES = ("sim", "wall")
#: Start-up: how long the graph's endpoints must stay unchanged before the first step, s.
STARTUP_SETTLE_S = 0.5


class PlantSimulatorNode(BuildmpcNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("plant_simulator", **kwargs)
        try:
            params = self.parameters_dict()
            self.config = LoopConfig.from_dict(params)
            plant = params.get("plant", {})
            self.time_mode = plant.get("time_mode", "sim")
            if self.time_mode not in TIME_MODES:
                raise ValueError(f"plant.time_mode must be one of {TIME_MODES}")
            self.command_timeout_s = float(plant.get("command_timeout_s", 20.0))
            if not self.command_timeout_s > 0:
                raise ValueError("plant.command_timeout_s must be > 0")
            self.startup_wait_s = float(plant.get("startup_wait_s", 0.0))
            if not self.startup_wait_s >= 0:
                raise ValueError("plant.startup_wait_s must be >= 0")
            self.exit_when_finished = bool(plant.get("exit_when_finished", False))
            start_s = parse_time(plant.get("start_time", "2025-01-10T00:00:00Z"))
            duration_s = float(plant.get("duration_days", 0.0)) * DAY_S
            if duration_s < 0:
                raise ValueError("plant.duration_days must be >= 0")
            self.end_s = start_s + duration_s if duration_s > 0 else math.inf
            weather = self.config.weather(plant.get("weather_file", ""))
            self.plant = ThermalPlant(
                self.config.building, weather, start_s, seed=int(plant.get("seed", 0))
            )
        except (ValueError, OSError) as error:
            raise ConfigError(f"plant_simulator: {error}") from None
        self.rooms = self.config.room_names
        self.faults = fault_schedule(
            self, params, self.rooms, plant.get("start_time", "2025-01-10T00:00:00Z")
        )
        self.valves = np.zeros(len(self.rooms), dtype=bool)
        self.lost_commands = 0
        self.steps = 0
        self.finished = False
        self.done = False  # finished, acknowledged, and asked to exit
        self._last_step: PlantStep | None = None
        self._waiting = False
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._waiting_since_s = 0.0
        self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, RELIABLE_QOS)
        self.temperature_pubs = [
            self.create_publisher(Temperature, topics.room_temperature_topic(room), RELIABLE_QOS)
            for room in self.rooms
        ]
        self.meter_pub = self.create_publisher(HeatMeter, topics.HEAT_METER, RELIABLE_QOS)
        self.valve_pub = self.create_publisher(ValveStates, topics.VALVE_STATES, RELIABLE_QOS)
        self.weather_pub = self.create_publisher(
            WeatherObservation, topics.WEATHER_OBSERVATION, RELIABLE_QOS
        )
        # One message per raw-step topic, refilled every step: publishing serialises it at
        # once and keeps nothing, and building them (each with its header) anew every raw step
        # was a measurable part of the lock-step loop.
        self._clock_msg = ClockMsg()
        self._temperature_msgs = [Temperature(header=Header(frame_id=room)) for room in self.rooms]
        self._valves_msg = ValveStates(room_names=list(self.rooms))
        self._weather_msg = WeatherObservation()
        self.create_subscription(ValveStates, topics.VALVE_COMMAND, self.on_command, RELIABLE_QOS)
        if self.time_mode == "sim":
            self._started_wall_s = self._wall.now().nanoseconds * 1e-9
            self._endpoints, self._endpoints_since_s = -1, self._started_wall_s
            self._announced = False
            self._kickoff = self.create_timer(0.2, self.on_kickoff, clock=self._wall)
            self.create_timer(0.05, self.on_watchdog, clock=self._wall)
        else:
            rate = float(plant.get("wall_rate", 1.0))
            self.create_timer(self.config.raw_step_s / rate, self.advance, clock=self._wall)
            self.publish_outputs()

    @property
    def time_s(self) -> float:
        return self.plant.time_s

    @property
    def _outputs(self) -> list:
        return [
            self.clock_pub,
            *self.temperature_pubs,
            self.meter_pub,
            self.valve_pub,
            self.weather_pub,
        ]

    def _graph_ready(self) -> bool:
        return self.count_publishers(topics.VALVE_COMMAND) > 0 and all(
            publisher.get_subscription_count() > 0 for publisher in self._outputs
        )

    def _graph_endpoints(self) -> int:
        return sum(
            self.count_publishers(topic) + self.count_subscribers(topic)
            for topic in topics.graph_topics(self.rooms)
        )

    def _unmatched(self) -> list[str]:
        """What the plant still waits for before it starts the clock, as log phrases."""
        missing = [
            f"a subscriber of {publisher.topic_name}"
            for publisher in self._outputs
            if publisher.get_subscription_count() == 0
        ]
        if self.count_publishers(topics.VALVE_COMMAND) == 0:
            missing.append(f"a publisher of {topics.VALVE_COMMAND}")
        return missing

    def on_kickoff(self) -> None:
        now_s = self._wall.now().nanoseconds * 1e-9
        if not self._announced and self.startup_wait_s > 0:
            self._announced = True
            self.get_logger().info(
                f"waiting up to {self.startup_wait_s:g} s (plant.startup_wait_s) for the graph: "
                f"{', '.join(self._unmatched()) or 'its endpoints to settle'}"
            )
        if now_s - self._started_wall_s < self.startup_wait_s:
            # Ready once the plant's own topics are matched and no endpoint of the graph has
            # appeared for STARTUP_SETTLE_S: the other nodes discover each other meanwhile.
            endpoints = self._graph_endpoints() if self._graph_ready() else -1
            if endpoints < 0 or endpoints != self._endpoints:
                self._endpoints, self._endpoints_since_s = endpoints, now_s
                return
            if now_s - self._endpoints_since_s < STARTUP_SETTLE_S:
                return
        self._kickoff.cancel()
        missing = self._unmatched()
        if missing and self.startup_wait_s > 0:
            self.get_logger().warning(
                f"starting anyway after {self.startup_wait_s:g} s without {', '.join(missing)}"
            )
        elif self.startup_wait_s > 0:
            self.get_logger().info("the graph is ready: starting the clock")
        self.publish_outputs()

    def on_command(self, message: ValveStates) -> None:
        try:
            stamp_s, valves = valves_from_msg(message, self.rooms)
        except MessageError as error:
            self.get_logger().warning(f"dropped: {error}", throttle_duration_sec=60.0)
            return
        lost = self.faults is not None and self.faults.link_lost(self.time_s)
        self.episode(
            "link",
            lost,
            "fault: valve link lost; commands do not arrive, valves hold",
            "fault over: valve commands arrive again",
        )
        if self.time_mode == "wall":
            if not lost:
                self.valves = valves
        elif self._waiting and abs(stamp_s - self.time_s) < 1e-3:
            if lost:
                self.lost_commands += 1
            else:
                self.valves = valves
            self.advance()

    def on_watchdog(self) -> None:
        if not self._waiting:
            return
        if self._wall.now().nanoseconds * 1e-9 - self._waiting_since_s > self.command_timeout_s:
            self.lost_commands += 1
            self.get_logger().warning(
                f"no valve command for {self.time_s:.0f} s within {self.command_timeout_s} s; "
                f"valves hold ({self.lost_commands} lost so far)",
                throttle_duration_sec=600.0,
            )
            self.advance()

    def advance(self) -> None:
        if self.finished:
            return
        if self.faults is not None:
            factor = self.faults.solar_factor(self.time_s)
            self.plant.solar_gain_factor = 1.0 if np.all(factor == 1.0) else factor
        self._last_step = self.plant.step(self.valves)
        self.steps += 1
        self.publish_outputs()

    def publish_outputs(self) -> None:
        time_s = self.time_s
        if time_s >= self.end_s - 1e-6:
            if not self.finished:
                self.finished = True
                self._waiting = False
                self.get_logger().info(
                    f"finished at {time_s:.0f} s: {self.steps} raw steps, "
                    f"{self.lost_commands} valve commands lost"
                )
                if self.exit_when_finished:
                    for publisher in self._outputs:
                        publisher.wait_for_all_acked(Duration(seconds=5.0))
                    self.done = True
            return
        stamp = s_to_stamp(time_s)
        if self.time_mode == "sim":
            self._clock_msg.clock = stamp
            self.clock_pub.publish(self._clock_msg)
        step = self._last_step
        measured = self.plant.measure() if step is None else step.measured_temperature_c
        noise_var = self.config.building.sensor_noise_k**2
        faults = self.faults
        reading_stamp = stamp if faults is None else s_to_stamp(faults.reported_stamp_s(time_s))
        for room, publisher, message, value in zip(
            self.rooms, self.temperature_pubs, self._temperature_msgs, measured, strict=True
        ):
            if faults is None:
                reported_c = float(value)
            else:
                reported_c = faults.reported_temperature_c(room, time_s, value)
            if reported_c is None:  # silent sensor
                continue
            message.header.stamp = reading_stamp
            message.temperature = reported_c
            message.variance = noise_var
            publisher.publish(message)
        meter_stopped = faults is not None and faults.meter_stopped(time_s)
        if not meter_stopped:
            self.meter_pub.publish(self.meter_message(time_s, step))
        if faults is not None:
            self.log_faults(time_s, meter_stopped)
        applied = self.valves if step is None else step.valve_open
        self._valves_msg.header.stamp = stamp
        self._valves_msg.open = [bool(v) for v in applied]
        self.valve_pub.publish(self._valves_msg)
        ambient, ghi = self.plant.weather_now()
        weather = self._weather_msg
        weather.header.stamp = stamp
        weather.ambient_temperature_c = float(ambient)
        weather.global_horizontal_irradiance_w_m2 = float(ghi)
        self.weather_pub.publish(weather)
        if self.time_mode == "sim":
            self._waiting = True
            self._waiting_since_s = self._wall.now().nanoseconds * 1e-9

    def log_faults(self, time_s: float, meter_stopped: bool) -> None:
        faults = self.faults
        self.episode(
            "meter", meter_stopped, "fault: heat meter stopped", "fault over: heat meter back"
        )
        jump_s = time_s - faults.reported_stamp_s(time_s)
        self.episode(
            "clock",
            jump_s > 0,
            f"fault: readings stamped {jump_s:.0f} s in the past",
            "fault over: reading stamps right again",
        )
        factor = faults.solar_factor(time_s)
        self.episode(
            "blinds",
            bool(np.any(factor != 1.0)),
            f"fault: blinds opened, solar gains x{factor.tolist()}",
            "fault over: blinds closed",
        )
        for room in self.rooms:
            sensor = [f.kind for kind in SENSOR_KINDS for f in faults.active(kind, time_s, room)]
            self.episode(
                f"sensor:{room}",
                bool(sensor),
                f"fault: sensor of {room}: {', '.join(sensor)}",
                f"fault over: sensor of {room} healthy",
            )

    def meter_message(self, time_s: float, step: PlantStep | None) -> HeatMeter:
        if step is None:  # nothing metered yet
            return HeatMeter(header=header(time_s), mode=int(self.plant.mode), valid=False)
        return HeatMeter(
            header=header(time_s),
            thermal_power_w=float(step.meter_power_w),
            period_s=self.config.raw_step_s,
            heating_energy_j=float(step.heating_energy_j),
            cooling_energy_j=float(step.cooling_energy_j),
            supply_temperature_c=float(step.supply_c),
            return_temperature_c=float(step.return_c),
            mass_flow_kg_s=float(step.mass_flow_kg_s),
            mode=int(step.mode),
            valid=True,
        )


def main(args=None) -> int:
    return run_node(PlantSimulatorNode, args, done=lambda node: node.done)
