"""Sim time from ``/clock`` with one subscription per node, or one for a whole graph.

rclpy gives every node with ``use_sim_time`` a time source with a ``/clock`` subscription of
its own; a node that also acts on the ticks (the sensor node opens a control step, the
forecast node issues a forecast) needs a second one. In lock step every delivery is a callback
per raw step, and the callbacks are the graph's cost. So a :class:`~buildmpc_ros.nodes.base.
BuildmpcNode` on sim time follows ``/clock`` itself, with one subscription that sets its clock
and then tells the node (``apply_tick``), and the nodes of an in-process graph can share
one subscription (:class:`SharedClock`), which hands every tick to each of them in turn.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg

from buildmpc_ros.bags import topics


class Tick(NamedTuple):
    """One ``/clock`` message, read once for every node that follows it."""

    #: The tick as a ROS time for the node clocks; None for a stamp before 1970 (a wrapped
    #: one), which a clock cannot hold.
    time: Time | None
    #: The tick, s (``stamp.sec + 1e-9 stamp.nanosec``, as every stamp is read).
    time_s: float


#: What follows the ticks: a node's ``apply_tick``.
TickHandler = Callable[[Tick], None]


def read_tick(stamp: Any) -> Tick:
    """The :class:`Tick` of a ``/clock`` stamp (``builtin_interfaces/Time``)."""
    time_s = float(stamp.sec) + 1e-9 * float(stamp.nanosec)
    if stamp.sec < 0:
        return Tick(None, time_s)
    return Tick(
        Time(seconds=stamp.sec, nanoseconds=stamp.nanosec, clock_type=ClockType.ROS_TIME), time_s
    )


class SharedClock:
    """One ``/clock`` subscription for the nodes of an in-process graph.

    Each tick is read once and handed to the followers in the order they joined, in one
    callback instead of one per node.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (a helper of the graph) whose subscription it is.
    qos : QoSProfile
        Of the subscription; reliable, like the followers' own.
    """

    def __init__(self, node: Node, qos: QoSProfile) -> None:
        self._handlers: list[TickHandler] = []
        self.subscription = node.create_subscription(ClockMsg, topics.CLOCK, self.on_clock, qos)

    def add(self, handler: TickHandler) -> None:
        """Hand every tick from now on to ``handler``."""
        self._handlers.append(handler)

    def on_clock(self, message: ClockMsg) -> None:
        tick = read_tick(message.clock)
        for handler in self._handlers:
            handler(tick)


__all__ = ["SharedClock", "Tick", "TickHandler", "read_tick"]
