"""Sim time from ``/clock`` with one subscription per node, or one for a whole graph.

rclpy gives every node with ``use_sim_time`` a time source with a ``/clock`` subscription of
its own; a node that also acts on the ticks (the sensor node opens a control step, the
forecast node issues a forecast) needs a second one. In lock step every delivery is a callback
per raw step, and the callbacks are the graph's cost. So a :class:`~buildmpc_ros.nodes.base.
BuildmpcNode` on sim time follows ``/clock`` itself, with one subscription that sets its clock
and then tells the node (:func:`set_sim_time`), and the nodes of an in-process graph can share
one subscription (:class:`SharedClock`), which hands every tick to each of them in turn.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg

from buildmpc_ros.bags import topics

#: What follows the ticks: a node's ``on_clock(message)``.
ClockHandler = Callable[[ClockMsg], None]


def set_sim_time(clock: Clock, stamp: Any) -> bool:
    """Set the ROS clock ``clock`` to ``stamp`` (``builtin_interfaces/Time``), as rclpy's own
    time source does. A stamp before 1970 (a wrapped one) cannot be held by the clock: it is
    left unchanged and False returned."""
    if stamp.sec < 0:
        return False
    clock.set_ros_time_override(
        Time(seconds=stamp.sec, nanoseconds=stamp.nanosec, clock_type=ClockType.ROS_TIME)
    )
    return True


class SharedClock:
    """One ``/clock`` subscription for the nodes of an in-process graph.

    Each tick is handed to the followers' ``on_clock`` in the order they joined, in one
    callback instead of one per node.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (a helper of the graph) whose subscription it is.
    qos : QoSProfile
        Of the subscription; reliable, like the followers' own.
    """

    def __init__(self, node: Node, qos: QoSProfile) -> None:
        self._handlers: list[ClockHandler] = []
        self.subscription = node.create_subscription(ClockMsg, topics.CLOCK, self.on_clock, qos)

    def add(self, handler: ClockHandler) -> None:
        """Hand every tick from now on to ``handler``."""
        self._handlers.append(handler)

    def on_clock(self, message: ClockMsg) -> None:
        for handler in self._handlers:
            handler(message)


__all__ = ["ClockHandler", "SharedClock", "set_sim_time"]
