"""Messages for the bag tests, built and serialised without ROS.

The typestore is rosbags' own Kilted types plus the project's types parsed from the
repository's ``.msg`` files, so the tests check the bags against the definitions themselves.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

REPO = Path(__file__).resolve().parents[2]


def reference_typestore():
    """rosbags' own Kilted types plus the project's types parsed from the repository's .msg."""
    store = get_typestore(Stores.ROS2_KILTED)
    types = {}
    for path in sorted((REPO / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"buildmpc_ros/msg/{path.stem}"))
    store.register(types)
    return store


STORE = reference_typestore()
T = STORE.types


def stamp(sec: int, nanosec: int = 0):
    """A ``builtin_interfaces/Time``."""
    return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def header(sec: int, nanosec: int = 0):
    """A ``std_msgs/Header`` stamped ``sec`` s + ``nanosec`` ns, with no frame."""
    return T["std_msgs/msg/Header"](stamp=stamp(sec, nanosec), frame_id="")


def serialize(msg) -> bytes:
    """The CDR bytes of a message of the reference typestore."""
    return STORE.serialize_cdr(msg, msg.__msgtype__)
