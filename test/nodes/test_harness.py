"""The in-process harness itself: isolation, sim time, bounded waits."""

import pytest
from std_msgs.msg import String

from buildmpc_ros.nodes.base import BuildmpcNode


class EchoNode(BuildmpcNode):
    """Republishes strings with its sim-time stamp appended; a parameter sets a prefix."""

    def __init__(self, **kwargs):
        super().__init__("echo", **kwargs)
        self.prefix = self.param("prefix", "")
        self.pub = self.create_publisher(String, "/echo/out", 10)
        self.create_subscription(String, "/echo/in", self.on_message, 10)

    def on_message(self, message):
        self.pub.publish(String(data=f"{self.prefix}{message.data}@{self.now_s():.0f}"))


def test_node_sees_parameters_and_sim_time(ros):
    ros.add_node(EchoNode, parameters={"prefix": "p:"})
    out = ros.collect("/echo/out", String)
    ros.publish_clock(1234.0)
    ros.publish("/echo/in", String(data="x"))
    assert ros.wait_for(out).data == "p:x@1234"


def test_params_file(ros, tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("echo:\n  ros__parameters:\n    prefix: 'file:'\n")
    node = ros.add_node(EchoNode, params_file=params)
    assert node.prefix == "file:"
    assert node.parameters_dict() == {"prefix": "file:"}


def test_wait_for_times_out(ros):
    collector = ros.collect("/nobody/publishes", String)
    with pytest.raises(TimeoutError):
        ros.wait_for(collector, timeout_s=0.2)


def test_assert_silent_fails_on_a_message(ros):
    ros.add_node(EchoNode)
    out = ros.collect("/echo/out", String)
    ros.publish("/echo/in", String(data="y"))
    with pytest.raises(AssertionError):
        ros.assert_silent(out, duration_s=2.0)
