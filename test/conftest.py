"""Shared fixtures: the in-process ROS harness on an isolated DDS domain."""

import os

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@pytest.fixture
def ros():
    from buildmpc_ros.testing import RosHarness

    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()
