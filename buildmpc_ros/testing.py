"""Launch-free test harness: nodes spun in-process, sim time driven by the test.

Used by the project's tests (``test/conftest.py`` provides it as the ``ros`` fixture) and
usable by anyone testing nodes against buildmpc_ros topics::

    with RosHarness() as ros:
        node = ros.add_node(HysteresisControllerNode, params_file="config/apartment.yaml")
        duty = ros.collect("/control/duty_cycles", DutyCycles)
        ros.publish_clock(1_700_000_000.0)
        ros.publish("/rooms/state", msg)
        ros.wait_for(duty, count=1, timeout_s=5.0)
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from buildmpc_ros.nodes.base import RELIABLE_QOS, s_to_stamp
from buildmpc_ros.nodes.graph import InProcessGraph


def isolated_domain_id() -> int:
    """A DDS domain for this process, so that test processes can run beside each other."""
    if "BUILDMPC_TEST_DOMAIN_ID" in os.environ:
        return int(os.environ["BUILDMPC_TEST_DOMAIN_ID"])
    return 1 + os.getpid() % 100


@contextmanager
def processes_domain(offset: int = 100) -> Iterator[int]:
    """Set ``ROS_DOMAIN_ID`` for node processes started inside the block (and restore it):
    a domain of their own, apart from the in-process harness's."""
    saved = os.environ.get("ROS_DOMAIN_ID")
    domain = 1 + (os.getpid() + offset) % 100
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    try:
        yield domain
    finally:
        if saved is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = saved


class MessageCollector:
    """Keeps every message received on one topic, in arrival order."""

    def __init__(self) -> None:
        self.messages: list[Any] = []

    def __call__(self, message: Any) -> None:
        self.messages.append(message)

    def __len__(self) -> int:
        return len(self.messages)

    @property
    def last(self) -> Any:
        return self.messages[-1]


class RosHarness(InProcessGraph):
    """An :class:`InProcessGraph` on an isolated domain with a helper node for the test."""

    def __init__(self, domain_id: int | None = None) -> None:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        super().__init__(isolated_domain_id() if domain_id is None else domain_id)
        from rclpy.node import Node

        self.helper = Node("test_harness", context=self.context)
        self.executor.add_node(self.helper)
        self._clock = self.helper.create_publisher(Clock, "/clock", 10)
        self._publishers: dict[str, Any] = {}

    def publish_clock(self, time_s: float) -> None:
        """Set sim time for every node with ``use_sim_time``; spins so they see it."""
        self._clock.publish(Clock(clock=s_to_stamp(time_s)))
        for _ in range(3):
            self.spin_once(0.005)

    def publish(self, topic: str, message: Any, qos: QoSProfile = RELIABLE_QOS) -> None:
        if topic not in self._publishers:
            self._publishers[topic] = self.helper.create_publisher(type(message), topic, qos)
            if self.wait_for_subscribers(topic):
                # The writer has seen the reader; give the reader time to see the writer too,
                # or a first message can be dropped by discovery still in progress.
                self.spin_until(lambda: False, 0.3)
        self._publishers[topic].publish(message)

    def wait_for_subscribers(self, topic: str, timeout_s: float = 10.0) -> bool:
        publisher = self._publishers[topic]
        return self.spin_until(lambda: publisher.get_subscription_count() > 0, timeout_s)

    def collect(
        self, topic: str, message_type: Any, qos: QoSProfile = RELIABLE_QOS
    ) -> MessageCollector:
        collector = MessageCollector()
        self.helper.create_subscription(message_type, topic, collector, qos)
        return collector

    def wait_for(self, collector: MessageCollector, count: int = 1, timeout_s: float = 5.0) -> Any:
        """Spin until ``collector`` holds ``count`` messages; return the last; else TimeoutError."""
        if not self.spin_until(lambda: len(collector) >= count, timeout_s):
            raise TimeoutError(f"got {len(collector)} of {count} messages within {timeout_s} s")
        return collector.last

    def assert_silent(self, collector: MessageCollector, duration_s: float = 0.3) -> None:
        """Spin for ``duration_s`` and fail if ``collector`` received anything."""
        before = len(collector)
        self.spin_until(lambda: len(collector) > before, duration_s)
        if len(collector) > before:
            raise AssertionError(f"unexpected message: {collector.last}")


__all__ = ["MessageCollector", "RosHarness", "isolated_domain_id"]
