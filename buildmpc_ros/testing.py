"""Launch-free test harness: nodes spun in-process, sim time driven by the test.

Used by the project's tests (``test/conftest.py`` provides it as the ``ros`` fixture) and
usable by anyone testing nodes against buildmpc_ros topics::

    with RosHarness() as ros:
        node = ros.add_node(HysteresisControllerNode, params_file="config/apartment.yaml")
        duty = ros.collect("/control/duty_cycles", DutyCycles)
        ros.publish_clock(1_700_000_000.0)
        ros.publish("/rooms/state", msg)
        ros.wait_for(duty, count=1, timeout_s=5.0)

The graph and its probe node are :mod:`buildmpc_ros.nodes.graph`'s; this module adds what
tests need on top: the test domain variable, the local-discovery default and a domain for
node processes.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rclpy.qos import QoSProfile

from buildmpc_ros.nodes.base import RELIABLE_QOS
from buildmpc_ros.nodes.graph import (
    DOMAIN_SPAN,
    GraphProbe,
    InProcessGraph,
    MessageCollector,
    free_domain_id,
)

#: Environment variable that fixes the tests' DDS domain (one per checkout running tests).
TEST_DOMAIN_VARIABLE = "BUILDMPC_TEST_DOMAIN_ID"
#: Name of the harness's probe node on the graph.
HARNESS_NODE = "test_harness"


def isolated_domain_id() -> int:
    """A DDS domain for this test process, so that test processes can run beside each other:
    ``BUILDMPC_TEST_DOMAIN_ID`` if set, else :func:`~buildmpc_ros.nodes.graph.free_domain_id`."""
    if TEST_DOMAIN_VARIABLE in os.environ:
        return int(os.environ[TEST_DOMAIN_VARIABLE])
    return free_domain_id()


@contextmanager
def processes_domain(offset: int = 50) -> Iterator[int]:
    """Set ``ROS_DOMAIN_ID`` for node processes started inside the block (and restore it):
    a domain of their own, ``offset`` away from the in-process harness's
    (:func:`isolated_domain_id`), so that the two never meet."""
    saved = os.environ.get("ROS_DOMAIN_ID")
    domain = 1 + (isolated_domain_id() - 1 + offset) % DOMAIN_SPAN
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    try:
        yield domain
    finally:
        if saved is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = saved


class RosHarness(InProcessGraph):
    """An :class:`InProcessGraph` on an isolated domain with a probe node for the test.

    ``helper`` is the probe's node (named ``test_harness``); publish, collect, wait_for and
    publish_clock are the probe's (:class:`~buildmpc_ros.nodes.graph.GraphProbe`).
    """

    def __init__(self, domain_id: int | None = None) -> None:
        # Tests discover on this machine only (set before the context reads it).
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        super().__init__(isolated_domain_id() if domain_id is None else domain_id)
        self.probe = GraphProbe(self, HARNESS_NODE)
        self.helper = self.probe.node

    def publish_clock(self, time_s: float) -> None:
        """Set sim time for every node with ``use_sim_time``; spins so they see it."""
        self.probe.publish_clock(time_s)

    def publish(self, topic: str, message: Any, qos: QoSProfile = RELIABLE_QOS) -> None:
        self.probe.publish(topic, message, qos)

    def wait_for_subscribers(self, topic: str, timeout_s: float = 10.0) -> bool:
        return self.probe.wait_for_subscribers(topic, timeout_s)

    def collect(
        self, topic: str, message_type: Any, qos: QoSProfile = RELIABLE_QOS
    ) -> MessageCollector:
        return self.probe.collect(topic, message_type, qos)

    def wait_for(self, collector: MessageCollector, count: int = 1, timeout_s: float = 5.0) -> Any:
        """Spin until ``collector`` holds ``count`` messages; return the last; else TimeoutError."""
        return self.probe.wait_for(collector, count, timeout_s)

    def assert_silent(self, collector: MessageCollector, duration_s: float = 0.3) -> None:
        """Spin for ``duration_s`` and fail if ``collector`` received anything."""
        before = len(collector)
        self.spin_until(lambda: len(collector) > before, duration_s)
        if len(collector) > before:
            raise AssertionError(f"unexpected message: {collector.last}")


__all__ = [
    "HARNESS_NODE",
    "TEST_DOMAIN_VARIABLE",
    "MessageCollector",
    "RosHarness",
    "isolated_domain_id",
    "processes_domain",
]
