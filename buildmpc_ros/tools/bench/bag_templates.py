"""Serialized message templates of the graph's topics for the bag benchmark.

Fields to vary are set to marker values, serialized with rclpy, and their byte offsets
located, so messages can be made by patching bytes (fast) rather than serializing each.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Temperature
from std_msgs.msg import Header

from buildmpc_ros.bags import topics
from buildmpc_ros.msg import (
    DutyCycles,
    HeatMeter,
    RoomEnergy,
    RoomStates,
    ValveStates,
    WeatherForecast,
    WeatherObservation,
)

#: Stamp of every template (patched per message), s since the epoch.
_TEMPLATE_SEC = 1_700_000_000


@dataclass
class Template:
    """A serialized message whose stamp and some float64 fields are patched per message."""

    topic: str
    type_name: str
    data: bytes
    value_offsets: list[int]
    little: bool


def locate(data: bytes, value: float, little: bool) -> int:
    """Byte offset of the float64 ``value`` in ``data``, which must hold it exactly once."""
    needle = struct.pack("<d" if little else ">d", value)
    index = data.find(needle)
    if index < 0 or data.find(needle, index + 1) >= 0:
        raise RuntimeError(f"marker value {value} not found exactly once in the template")
    return index


class _Builder:
    """Marker values, headers and templates (one marker sequence for all topics)."""

    def __init__(self) -> None:
        self._marker = iter(1000.0 + 0.123456789 * k for k in range(1, 10_000))

    def markers(self, count: int) -> list[float]:
        return [next(self._marker) for _ in range(count)]

    @staticmethod
    def header(frame: str = "") -> Header:
        return Header(stamp=Time(sec=_TEMPLATE_SEC, nanosec=0), frame_id=frame)

    @staticmethod
    def build(topic: str, msg: Any, markers: list[float]) -> Template:
        data = bytes(serialize_message(msg))
        little = data[1] == 1
        if not little:  # the patching writes little-endian values
            raise RuntimeError(f"{topic}: expected little-endian CDR from rclpy")
        return Template(
            topic,
            topics.type_for_topic(topic),
            data,
            [locate(data, m, little) for m in markers],
            little,
        )


def _minute_templates(b: _Builder, rooms: list[str]) -> list[Template]:
    minute = []
    for room in rooms:
        (m,) = b.markers(1)
        minute.append(
            b.build(
                topics.room_temperature_topic(room),
                Temperature(header=b.header(room), temperature=m, variance=0.01),
                [m],
            )
        )
    m = b.markers(3)
    meter = HeatMeter(
        header=b.header(),
        thermal_power_w=m[0],
        period_s=60.0,
        heating_energy_j=m[1],
        cooling_energy_j=0.0,
        supply_temperature_c=m[2],
        return_temperature_c=30.0,
        mass_flow_kg_s=0.1,
        mode=1,
        valid=True,
    )
    minute.append(b.build(topics.HEAT_METER, meter, m))
    for topic in (topics.VALVE_STATES, topics.VALVE_COMMAND):
        valves = ValveStates(header=b.header(), room_names=rooms, open=[True] * len(rooms))
        minute.append(b.build(topic, valves, []))
    m = b.markers(2)
    weather = WeatherObservation(
        header=b.header(), ambient_temperature_c=m[0], global_horizontal_irradiance_w_m2=m[1]
    )
    minute.append(b.build(topics.WEATHER_OBSERVATION, weather, m))
    return minute


def _half_hour_templates(b: _Builder, rooms: list[str]) -> list[Template]:
    start = Time(sec=_TEMPLATE_SEC, nanosec=0)
    n = len(rooms)
    m = b.markers(n)
    states = RoomStates(
        header=b.header(),
        room_names=rooms,
        temperature_c=m,
        last_temperature_c=[21.0] * n,
        quality=[0] * n,
        sample_count=[30] * n,
        period_s=1800.0,
    )
    half_hour = [b.build(topics.ROOM_STATES, states, m)]
    m = b.markers(24)
    forecast = WeatherForecast(
        header=b.header(),
        start=start,
        step_s=1800.0,
        ambient_temperature_c=m[:12],
        global_horizontal_irradiance_w_m2=m[12:],
        source="file",
        error_model="none",
    )
    half_hour.append(b.build(topics.WEATHER_FORECAST, forecast, m))
    m = b.markers(n)
    energy = RoomEnergy(
        header=b.header(),
        period_start=start,
        period_s=1800.0,
        room_names=rooms,
        energy_j=m,
        mean_power_w=[500.0] * n,
        valve_duty=[0.5] * n,
        supply_temperature_c=34.0,
        mode=1,
        metered_energy_j=1e6,
        unallocated_energy_j=0.0,
        valid=True,
    )
    half_hour.append(b.build(topics.ROOM_ENERGY, energy, m))
    m = b.markers(n)
    duty = DutyCycles(
        header=b.header(),
        room_names=rooms,
        duty=m,
        period_s=1800.0,
        controller="hysteresis",
        fallback=False,
    )
    half_hour.append(b.build(topics.DUTY_CYCLES, duty, m))
    return half_hour


def templates(room_names: Sequence[str]) -> tuple[list[Template], list[Template]]:
    """1-minute and 30-minute message templates of the graph's topics."""
    builder = _Builder()
    rooms = list(room_names)
    minute = _minute_templates(builder, rooms)
    return minute, _half_hour_templates(builder, rooms)


__all__ = ["Template", "locate", "templates"]
