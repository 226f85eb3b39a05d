"""Messages ↔ core objects. Every check of a message's shape lives here, in one place."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from std_msgs.msg import Header

from buildmpc_ros.core.estimator import StepEnergy
from buildmpc_ros.core.sensing import RoomStateSample
from buildmpc_ros.msg import DutyCycles, RoomEnergy, RoomStates, ValveStates
from buildmpc_ros.nodes.base import s_to_stamp, stamp_to_s


class MessageError(ValueError):
    """A message does not fit the configured rooms or carries invalid values."""


#: Orders already worked out, by (message rooms, configured rooms): a graph's messages name
#: the same rooms in the same order every step. Bounded: a flood of odd orders cannot grow it.
_ORDERS: dict[tuple[tuple[str, ...], tuple[str, ...]], np.ndarray] = {}
_MAX_ORDERS = 64


def room_order(message_rooms: list[str], rooms: list[str], what: str) -> np.ndarray:
    """Index array that maps the message's room order onto ``rooms`` (read-only).

    Raises
    ------
    MessageError
        If the message names unknown rooms, misses rooms or repeats one.
    """
    key = (tuple(message_rooms), tuple(rooms))
    order = _ORDERS.get(key)
    if order is not None:
        return order
    message_rooms = list(message_rooms)
    if sorted(message_rooms) != sorted(rooms) or len(set(message_rooms)) != len(message_rooms):
        raise MessageError(f"{what}: rooms {message_rooms} do not match the configured {rooms}")
    order = np.array([message_rooms.index(room) for room in rooms], dtype=int)
    order.flags.writeable = False
    if len(_ORDERS) < _MAX_ORDERS:
        _ORDERS[key] = order
    return order


def vector(values: Any, length: int, what: str, finite: bool = True) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (length,):
        raise MessageError(f"{what}: expected {length} values, got {array.shape[0]}")
    if finite and not np.all(np.isfinite(array)):
        raise MessageError(f"{what}: values must be finite")
    return array


def room_states_msg(sample: RoomStateSample, rooms: list[str], period_s: float) -> RoomStates:
    return RoomStates(
        header=header(sample.time_s),
        room_names=list(rooms),
        temperature_c=[float(v) for v in sample.temperature_c],
        last_temperature_c=[float(v) for v in sample.last_temperature_c],
        quality=[int(q) for q in sample.quality],
        sample_count=[int(c) for c in sample.sample_count],
        period_s=float(period_s),
    )


def room_states_from_msg(message: RoomStates, rooms: list[str]) -> tuple[float, np.ndarray]:
    """(time_s, temperature_c (R,)) in the configured room order.

    Non-finite temperatures (rooms never measured, flagged MISSING) become NaN; the held
    values of STALE or FROZEN rooms are passed on as the sensor node published them (their
    quality flags stay in the message for whoever wants to gate on them).
    """
    order = room_order(message.room_names, rooms, "RoomStates")
    count = len(message.room_names)
    temperature = vector(message.temperature_c, count, "RoomStates.temperature_c", finite=False)
    quality = np.asarray(message.quality, dtype=int)
    if quality.shape != (count,):
        raise MessageError(f"RoomStates.quality: expected {count} values")
    temperature = np.where(np.isfinite(temperature), temperature, math.nan)[order]
    return stamp_to_s(message.header.stamp), temperature


def duty_msg(
    time_s: float,
    rooms: list[str],
    duty: np.ndarray,
    period_s: float,
    controller: str,
    fallback: bool = False,
) -> DutyCycles:
    return DutyCycles(
        header=header(time_s),
        room_names=list(rooms),
        duty=[float(d) for d in duty],
        period_s=float(period_s),
        controller=controller,
        fallback=bool(fallback),
    )


def duty_from_msg(message: DutyCycles, rooms: list[str]) -> tuple[float, np.ndarray]:
    order = room_order(message.room_names, rooms, "DutyCycles")
    duty = vector(message.duty, len(message.room_names), "DutyCycles.duty")[order]
    if np.any(duty < 0.0) or np.any(duty > 1.0):
        raise MessageError(f"DutyCycles.duty must be within [0, 1], got {duty.tolist()}")
    return stamp_to_s(message.header.stamp), duty


def valves_msg(time_s: float, rooms: list[str], valve_open: np.ndarray) -> ValveStates:
    return ValveStates(
        header=header(time_s), room_names=list(rooms), open=[bool(v) for v in valve_open]
    )


def valves_from_msg(message: ValveStates, rooms: list[str]) -> tuple[float, np.ndarray]:
    order = room_order(message.room_names, rooms, "ValveStates")
    states = np.asarray(message.open, dtype=bool)
    if states.shape != (len(message.room_names),):
        raise MessageError("ValveStates.open: one entry per room expected")
    return stamp_to_s(message.header.stamp), states[order]


def room_energy_msg(
    time_s: float,
    rooms: list[str],
    energy: StepEnergy,
    supply_c: float,
    mode: int,
    valid: bool,
    step_s: float,
) -> RoomEnergy:
    """The energy of the control step ``[time_s - step_s, time_s)``; ``energy.period_s`` is
    the metered time within it (shorter when meter samples are missing)."""
    return RoomEnergy(
        header=header(time_s),
        period_start=s_to_stamp(time_s - step_s),
        period_s=float(energy.period_s),
        room_names=list(rooms),
        energy_j=[float(v) for v in energy.energy_j],
        mean_power_w=[float(v) for v in energy.mean_power_w],
        valve_duty=[float(v) for v in energy.valve_duty],
        supply_temperature_c=float(supply_c),
        mode=int(mode),
        metered_energy_j=float(energy.metered_energy_j),
        unallocated_energy_j=float(energy.unallocated_energy_j),
        valid=bool(valid),
    )


def header(time_s: float, frame_id: str = "") -> Header:
    return Header(stamp=s_to_stamp(time_s), frame_id=frame_id)
