"""Several nodes in one process: one rclpy context, one executor, real topics between them.

:class:`InProcessGraph` runs the nodes; :class:`GraphProbe` is a plain node on it that
publishes, collects and waits (for tools that drive a graph, such as ``buildmpc bag
replay-check``, and for the tests' harness); :func:`free_domain_id` picks a DDS domain for
the process, and :func:`default_domain` makes it the domain of graphs built without one.

The executor is rclpy's EventsExecutor by default: about three times fewer wall seconds per
callback than the SingleThreadedExecutor in this graph. In rclpy 9.1.2 it dispatches nothing
while it waits without a timeout (``spin()``, ``spin_once()``,
``spin_until_future_complete(future)``: timers and subscriptions stay silent, and ``spin()``
does not even let other Python threads run), so every wait here has a finite timeout
(:func:`spin_until_done`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from buildmpc_ros.nodes.base import RELIABLE_QOS, WAIT_SLICE_S, make_executor, s_to_stamp
from buildmpc_ros.nodes.clock import SharedClock

#: DDS domains :func:`free_domain_id` picks from: 1 .. DOMAIN_SPAN (0 is everyone's default).
DOMAIN_SPAN = 100
#: Domain of graphs built without one while :func:`default_domain` is active.
_default_domain_id: int | None = None


def free_domain_id() -> int:
    """A DDS domain for this process: 1-100, from the process id, so that processes on one
    machine running graphs at the same time (benchmarks, replay checks) use different domains.

    Reads no environment variable and sets none.
    """
    return 1 + os.getpid() % DOMAIN_SPAN


@contextmanager
def default_domain(domain_id: int) -> Iterator[int]:
    """Graphs built in the block without a ``domain_id`` (and with no ``ROS_DOMAIN_ID`` in the
    environment) use ``domain_id``: a domain for code, such as ``run_loop``, that builds its
    own :class:`InProcessGraph`."""
    global _default_domain_id
    saved, _default_domain_id = _default_domain_id, domain_id
    try:
        yield domain_id
    finally:
        _default_domain_id = saved


def parameter_overrides(parameters: dict[str, Any] | None) -> list[Parameter]:
    """Nested dict → ``Parameter`` list with dotted names, as a params file would give."""
    overrides: list[Parameter] = []

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, child in value.items():
                walk(f"{prefix}.{key}" if prefix else str(key), child)
        else:
            overrides.append(Parameter(prefix, value=value))

    walk("", parameters or {})
    return overrides


def spin_until_done(executor: Executor, done: Callable[[], bool]) -> None:
    """Spin ``executor`` until ``done()`` is true, in finite waits."""
    while not done() and executor.context.ok():
        executor.spin_once(timeout_sec=WAIT_SLICE_S)


def spin_until_future(executor: Executor, future: Future) -> None:
    """Spin ``executor`` until ``future`` is done, in finite waits.

    Unlike :func:`spin_until_done`, the executor dispatches callback after callback within
    each wait without coming back here: the EventsExecutor then stays in its own loop (in
    C++) for up to :data:`WAIT_SLICE_S`, instead of one Python round trip per callback.
    """
    while not future.done() and executor.context.ok():
        executor.spin_until_future_complete(future, timeout_sec=WAIT_SLICE_S)


class InProcessGraph:
    """An rclpy context of its own with one executor for all its nodes.

    Parameters
    ----------
    domain_id : int, optional
        DDS domain; ``None`` takes ``ROS_DOMAIN_ID`` if set, else the domain of an enclosing
        :func:`default_domain`, else 0.
    executor : {"events", "single"}
        rclpy's EventsExecutor (faster) or SingleThreadedExecutor.
    share_clock : bool
        Nodes on sim time that follow ``/clock`` themselves (every
        :class:`~buildmpc_ros.nodes.base.BuildmpcNode`) take it from one subscription of the
        graph instead (:class:`~buildmpc_ros.nodes.clock.SharedClock`): one callback per tick
        instead of one per node. Off, each node keeps its own, as in a process of its own.
    """

    def __init__(
        self, domain_id: int | None = None, executor: str = "events", share_clock: bool = False
    ) -> None:
        if domain_id is None and "ROS_DOMAIN_ID" not in os.environ:
            domain_id = _default_domain_id
        self.context = Context()
        init_kwargs: dict[str, Any] = {"context": self.context}
        if domain_id is not None:
            init_kwargs["domain_id"] = domain_id
        rclpy.init(**init_kwargs)
        self.executor = make_executor(executor, self.context)
        self.nodes: list[Node] = []
        self._helpers: list[Node] = []
        self.shared_clock: SharedClock | None = None
        if share_clock:
            clock_node = self.add_helper(Node("graph_clock", context=self.context))
            self.shared_clock = SharedClock(clock_node, RELIABLE_QOS)

    def add_node(
        self,
        node_class: Callable[..., Node],
        *,
        parameters: dict[str, Any] | None = None,
        params_file: str | Path | None = None,
        name: str | None = None,
        use_sim_time: bool = True,
    ) -> Any:
        """Build ``node_class`` in this context with a params file and/or overrides."""
        cli_args = ["--ros-args"]
        if params_file is not None:
            cli_args += ["--params-file", str(params_file)]
        if name is not None:
            cli_args += ["-r", f"__node:={name}"]
        overrides = parameter_overrides(parameters)
        overrides.append(Parameter("use_sim_time", value=use_sim_time))
        node = node_class(context=self.context, cli_args=cli_args, parameter_overrides=overrides)
        if self.shared_clock is not None and hasattr(node, "share_clock"):
            node.share_clock(self.shared_clock)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_once(self, timeout_s: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, done: Callable[[], bool], timeout_s: float, step_s: float = 0.01) -> bool:
        """Spin until ``done()`` is true or ``timeout_s`` of wall time passed; return ``done()``."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                return done()
            self.executor.spin_once(timeout_sec=step_s)
        return True

    def add_helper(self, node: Node) -> Node:
        """Spin ``node`` (built in this context) with the graph and destroy it on close; it is
        not one of :attr:`nodes`, the graph's own."""
        self._helpers.append(node)
        self.executor.add_node(node)
        return node

    def close(self) -> None:
        for node in self.nodes + self._helpers:
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes.clear()
        self._helpers.clear()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> InProcessGraph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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


class GraphProbe:
    """A node on an :class:`InProcessGraph` that publishes, collects and waits.

    Parameters
    ----------
    graph : InProcessGraph
        The graph it spins with (and is destroyed with).
    name : str
        Its node name on the graph.
    """

    def __init__(self, graph: InProcessGraph, name: str = "graph_probe") -> None:
        self.graph = graph
        self.node = graph.add_helper(Node(name, context=graph.context))
        self._clock = self.node.create_publisher(Clock, "/clock", 10)
        self._publishers: dict[str, Any] = {}

    def publish_clock(self, time_s: float) -> None:
        """Set sim time for every node with ``use_sim_time``; spins so they see it."""
        self._clock.publish(Clock(clock=s_to_stamp(time_s)))
        for _ in range(3):
            self.graph.spin_once(0.005)

    def publisher(
        self, topic: str, message_type: Any, qos: QoSProfile = RELIABLE_QOS, wait_s: float = 0.0
    ) -> Any:
        """The probe's publisher of ``topic``, made on first use; a new one waits up to
        ``wait_s`` for a subscriber."""
        if topic not in self._publishers:
            self._publishers[topic] = self.node.create_publisher(message_type, topic, qos)
            if wait_s > 0:
                self.wait_for_subscribers(topic, wait_s)
        return self._publishers[topic]

    def publish(self, topic: str, message: Any, qos: QoSProfile = RELIABLE_QOS) -> None:
        """Publish ``message``; the first message on a topic waits for a subscriber first."""
        if topic not in self._publishers:
            self.publisher(topic, type(message), qos)
            if self.wait_for_subscribers(topic):
                # The writer has seen the reader; give the reader time to see the writer too,
                # or a first message can be dropped by discovery still in progress.
                self.graph.spin_until(lambda: False, 0.3)
        self._publishers[topic].publish(message)

    def wait_for_subscribers(self, topic: str, timeout_s: float = 10.0) -> bool:
        publisher = self._publishers[topic]
        return self.graph.spin_until(lambda: publisher.get_subscription_count() > 0, timeout_s)

    def collect(
        self, topic: str, message_type: Any, qos: QoSProfile = RELIABLE_QOS
    ) -> MessageCollector:
        collector = MessageCollector()
        self.node.create_subscription(message_type, topic, collector, qos)
        return collector

    def wait_for(self, collector: MessageCollector, count: int = 1, timeout_s: float = 5.0) -> Any:
        """Spin until ``collector`` holds ``count`` messages; return the last; else TimeoutError."""
        if not self.graph.spin_until(lambda: len(collector) >= count, timeout_s):
            raise TimeoutError(f"got {len(collector)} of {count} messages within {timeout_s} s")
        return collector.last


__all__ = [
    "GraphProbe",
    "InProcessGraph",
    "MessageCollector",
    "default_domain",
    "free_domain_id",
    "parameter_overrides",
    "spin_until_done",
    "spin_until_future",
]
