"""Topic names of the node graph and the message type each one carries.

A bag records these topics; the recorder registers each with :func:`type_for_topic`, and the
tools use the table to find the message type of a topic when a bag does not say.
"""

from __future__ import annotations

import re

CLOCK = "/clock"
HEAT_METER = "/plant/heat_meter"
VALVE_STATES = "/plant/valves/state"
WEATHER_OBSERVATION = "/plant/weather"
ROOM_STATES = "/rooms/state"
WEATHER_FORECAST = "/weather/forecast"
ROOM_ENERGY = "/rooms/energy"
DUTY_CYCLES = "/control/duty_cycles"
VALVE_COMMAND = "/valves/command"
MPC_PLAN = "/mpc/plan"
#: Fault onsets and recoveries of every node (``diagnostic_msgs/DiagnosticArray``).
DIAGNOSTICS = "/diagnostics"

#: Raw 1-min temperature reading of one room; ``header.frame_id`` is the room name.
ROOM_TEMPERATURE_PATTERN = "/plant/rooms/{room}/temperature"
ROOM_TEMPERATURE_TYPE = "sensor_msgs/msg/Temperature"

#: Fixed topic name -> message type ("pkg/msg/Type").
TOPIC_TYPES: dict[str, str] = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    HEAT_METER: "buildmpc_ros/msg/HeatMeter",
    VALVE_STATES: "buildmpc_ros/msg/ValveStates",
    WEATHER_OBSERVATION: "buildmpc_ros/msg/WeatherObservation",
    ROOM_STATES: "buildmpc_ros/msg/RoomStates",
    WEATHER_FORECAST: "buildmpc_ros/msg/WeatherForecast",
    ROOM_ENERGY: "buildmpc_ros/msg/RoomEnergy",
    DUTY_CYCLES: "buildmpc_ros/msg/DutyCycles",
    VALVE_COMMAND: "buildmpc_ros/msg/ValveStates",
    MPC_PLAN: "buildmpc_ros/msg/MpcPlan",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}

# A room name is one ROS name token: letters, digits and underscores, not starting with a digit.
_ROOM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_ROOM_TOPIC = re.compile(r"/plant/rooms/([A-Za-z_][A-Za-z0-9_]*)/temperature")


def room_temperature_topic(room: str) -> str:
    """Return the raw-temperature topic of ``room``, e.g. ``/plant/rooms/bedroom_1/temperature``.

    Raises
    ------
    ValueError
        If ``room`` is not a valid ROS name token.
    """
    if not _ROOM_NAME.fullmatch(room):
        raise ValueError(
            f"room name {room!r} is not a valid ROS name token (letters, digits, underscores, "
            "not starting with a digit)"
        )
    return ROOM_TEMPERATURE_PATTERN.format(room=room)


def room_of_topic(topic: str) -> str | None:
    """Return the room of a raw-temperature topic, or None for any other topic."""
    match = _ROOM_TOPIC.fullmatch(topic)
    return match.group(1) if match else None


def type_for_topic(topic: str) -> str:
    """Return the message type of a topic of the node graph.

    Raises
    ------
    ValueError
        If the topic is not one of the graph's topics.
    """
    if topic in TOPIC_TYPES:
        return TOPIC_TYPES[topic]
    if room_of_topic(topic) is not None:
        return ROOM_TEMPERATURE_TYPE
    raise ValueError(
        f"unknown topic {topic!r}; known topics are {sorted(TOPIC_TYPES)} and "
        f"{ROOM_TEMPERATURE_PATTERN}"
    )


def graph_topics(room_names: list[str]) -> dict[str, str]:
    """Return every topic of the graph for the given rooms, mapped to its message type."""
    topics = dict(TOPIC_TYPES)
    for room in room_names:
        topics[room_temperature_topic(room)] = ROOM_TEMPERATURE_TYPE
    return topics
