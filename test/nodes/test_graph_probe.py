"""The graph probe of user commands: real topics, its own node name, no environment changes."""

from __future__ import annotations

import os
import threading
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from std_msgs.msg import String

from buildmpc_ros.nodes.graph import (
    GraphProbe,
    InProcessGraph,
    default_domain,
    free_domain_id,
)
from buildmpc_ros.tools.cli import main


def test_probe_publishes_and_collects_on_a_free_domain():
    before = dict(os.environ)
    with InProcessGraph(free_domain_id()) as graph:
        probe = GraphProbe(graph, "probe_a")
        other = GraphProbe(graph, "probe_b")
        inbox = other.collect("/probe/test", String)
        probe.publish("/probe/test", String(data="hello"))
        assert probe.wait_for(inbox).data == "hello"
        assert graph.context.get_domain_id() == free_domain_id()
        names = probe.node.get_node_names()
        assert "probe_a" in names and "probe_b" in names and "test_harness" not in names
        assert graph.nodes == []  # probes are helpers, not the graph's own nodes
    assert dict(os.environ) == before


def test_default_domain_applies_to_graphs_built_without_one(monkeypatch):
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    with default_domain(free_domain_id()), InProcessGraph() as graph:
        assert graph.context.get_domain_id() == free_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")
    with default_domain(free_domain_id()), InProcessGraph() as graph:
        assert graph.context.get_domain_id() == 17  # the user's choice wins


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("probe") / "run"
    assert main(["run", "--days", "0.25", "--output", str(bag), "--no-progress"]) == 0
    return bag


def test_replay_check_names_its_own_node_and_leaves_the_environment(short_bag, capsys):
    """Watch the replay's domain from another context while ``bag replay-check`` runs."""
    context = Context()
    rclpy.init(context=context, domain_id=free_domain_id())
    observer = Node("observer", context=context)
    seen: set[str] = set()
    environments: list[dict[str, str]] = []
    before = dict(os.environ)
    codes: list[int] = []
    worker = threading.Thread(
        target=lambda: codes.append(main(["bag", "replay-check", str(short_bag)]))
    )
    try:
        worker.start()
        while worker.is_alive():
            seen.update(observer.get_node_names())
            environments.append(dict(os.environ))
            time.sleep(0.05)
        worker.join()
    finally:
        observer.destroy_node()
        rclpy.try_shutdown(context=context)
    assert codes == [0], capsys.readouterr()
    assert "identical" in capsys.readouterr().out
    # The observer saw the replay's graph: the controller and the replay's own probe.
    assert {"hysteresis_controller", "replay_check"} <= seen
    assert "test_harness" not in seen
    assert all(env == before for env in environments)
    assert dict(os.environ) == before
