"""rosbag2-layout MCAP bags without ROS: writing, reading, info, CSV export, repair, data sets.

A bag is a folder with ``metadata.yaml`` (rosbag2 format version 9) and ``.mcap`` files whose
channels carry CDR messages with ``ros2msg`` schemas, so ``ros2 bag``, rosbags and the mcap
tools read what :class:`BagWriter` writes, and :class:`BagReader` reads what they write.
"""

from buildmpc_ros.bags.metadata import CLOCK_QOS, DEFAULT_QOS, BagError, qos_profile
from buildmpc_ros.bags.reader import BagReader, TopicInfo
from buildmpc_ros.bags.writer import BagWriter

__all__ = [
    "CLOCK_QOS",
    "DEFAULT_QOS",
    "BagError",
    "BagReader",
    "BagWriter",
    "TopicInfo",
    "qos_profile",
]
