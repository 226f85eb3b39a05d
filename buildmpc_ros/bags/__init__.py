"""rosbag2-layout MCAP bags without ROS: writing, reading, info, CSV export, repair, data sets.

A bag is a folder with ``metadata.yaml`` (rosbag2 format version 9) and ``.mcap`` files whose
channels carry CDR messages with ``ros2msg`` schemas, so ``ros2 bag``, rosbags and the mcap
tools read what :class:`BagWriter` writes, and :class:`BagReader` reads what they write.

The names below are loaded on first use: every node imports :mod:`.topics` (which runs this
file), and the reader and writer libraries would add about 14 MB to each node process.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "CLOCK_QOS": "buildmpc_ros.bags.metadata",
    "DEFAULT_QOS": "buildmpc_ros.bags.metadata",
    "BagError": "buildmpc_ros.bags.metadata",
    "qos_profile": "buildmpc_ros.bags.metadata",
    "BagReader": "buildmpc_ros.bags.reader",
    "TopicInfo": "buildmpc_ros.bags.reader",
    "BagWriter": "buildmpc_ros.bags.writer",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
