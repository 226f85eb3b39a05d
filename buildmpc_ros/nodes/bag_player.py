"""bag_player: replays a recorded bag's topics with their recorded timing and a /clock stream.

Parameters (``player.*``): ``bag`` (the bag folder), ``topics`` (default: all recorded),
``rate`` (1.0 = recorded speed; 0 = as fast as the subscribers keep up: each message waits
until every reliable subscriber has acknowledged the previous one), ``start_offset_s``,
``duration_s`` (0: to the end), ``loop``, ``clock`` (publish ``/clock`` from the recorded log
times; a recorded ``/clock`` topic is then not replayed). Each topic is offered with the QoS it
was recorded with. The node exits when the bag has been played (unless ``loop``).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSProfile,
    QoSReliabilityPolicy,
)
from rosgraph_msgs.msg import Clock as ClockMsg

from buildmpc_ros.bags import topics
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.nodes.bag_recorder import message_class
from buildmpc_ros.nodes.base import BuildmpcNode, ConfigError, run_node, s_to_stamp

#: Messages published per timer tick in lock-step mode before the executor runs again.
_BATCH = 50


def qos_from_recorded(profiles: list[dict]) -> QoSProfile:
    """The first offered profile of a topic as recorded, as an rclpy QoSProfile."""
    profile = profiles[0] if profiles else {}
    reliability = profile.get("reliability", "reliable")
    return QoSProfile(
        depth=max(1, int(profile.get("depth", 10))),
        history=QoSHistoryPolicy.KEEP_ALL
        if profile.get("history") == "keep_all"
        else QoSHistoryPolicy.KEEP_LAST,
        reliability=QoSReliabilityPolicy.BEST_EFFORT
        if reliability == "best_effort"
        else QoSReliabilityPolicy.RELIABLE,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL
        if profile.get("durability") == "transient_local"
        else QoSDurabilityPolicy.VOLATILE,
    )


class BagPlayerNode(BuildmpcNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("bag_player", **kwargs)
        try:
            player = self.parameters_dict().get("player", {})
            folder = player.get("bag", "")
            if not folder:
                raise ValueError("player.bag must name the bag folder to play")
            self.rate = float(player.get("rate", 1.0))
            if self.rate < 0:
                raise ValueError("player.rate must be >= 0 (0: as fast as subscribers keep up)")
            self.loop = bool(player.get("loop", False))
            self.publish_clock = bool(player.get("clock", True))
            self.reader = BagReader(Path(folder))
            recorded = {info.name: info for info in self.reader.topics()}
            wanted = player.get("topics", []) or sorted(recorded)
            self.topics = self.reader.select_topics(wanted)
            if self.publish_clock:
                self.topics = [name for name in self.topics if name != topics.CLOCK]
            offset_ns = int(float(player.get("start_offset_s", 0.0)) * 1e9)
            duration_ns = int(float(player.get("duration_s", 0.0)) * 1e9)
            self.start_ns = self.reader.start_ns + offset_ns
            self.end_ns = self.start_ns + duration_ns if duration_ns > 0 else None
        except ValueError as error:
            raise ConfigError(f"bag_player: {error}") from None
        self.publishers_by_topic = {
            name: self.create_publisher(
                message_class(recorded[name].type),
                name,
                qos_from_recorded(recorded[name].offered_qos),
            )
            for name in self.topics
        }
        self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, 10)
        self.done = False
        self.published = 0
        self._messages = self._open()
        self._pending = next(self._messages, None)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._wall_start = time.monotonic()
        self._bag_first_ns = self._pending[2] if self._pending else 0
        self.create_timer(0.001, self.on_tick, clock=self._wall)

    def _open(self) -> Iterator[tuple[str, str, int, bytes]]:
        return self.reader.messages(self.topics, start_ns=self.start_ns, end_ns=self.end_ns)

    def on_tick(self) -> None:
        if self.done:
            return
        due_ns = None
        if self.rate > 0:
            due_ns = self._bag_first_ns + int(
                (time.monotonic() - self._wall_start) * self.rate * 1e9
            )
        for _ in range(_BATCH):
            if self._pending is None:
                if not self.loop:
                    self.done = True
                    self.get_logger().info(f"played {self.published} messages")
                    return
                self._messages = self._open()
                self._pending = next(self._messages, None)
                self._wall_start = time.monotonic()
                continue
            topic, _, log_ns, cdr = self._pending
            if due_ns is not None and log_ns > due_ns:
                return
            if self.publish_clock:
                self.clock_pub.publish(ClockMsg(clock=s_to_stamp(log_ns * 1e-9)))
            publisher = self.publishers_by_topic[topic]
            publisher.publish(cdr)
            if self.rate == 0:
                publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
            self.published += 1
            self._pending = next(self._messages, None)

    def destroy_node(self) -> None:
        self.reader.close()
        super().destroy_node()


def main(args=None) -> int:
    return run_node(BagPlayerNode, args, done=lambda node: node.done)
