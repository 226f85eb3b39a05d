"""Every custom message round-trips through rclpy publish/subscribe with all fields equal."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

MSG_DIR = Path(__file__).resolve().parents[2] / "msg"
MESSAGE_NAMES = sorted(path.stem for path in MSG_DIR.glob("*.msg"))


def _value_for(field_type: str, seed: int):
    """A non-default value for a rosidl field type string."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    scalars = {
        "double": 1.25 + seed,
        "float": 0.5 + seed,
        "string": f"text-{seed}",
        "boolean": True,
        "uint8": 3 + seed % 200,
        "uint32": 70000 + seed,
        "int32": -5 - seed,
        "int64": -(2**40) - seed,
        "uint64": 2**40 + seed,
    }
    if field_type.startswith("sequence<"):
        inner = field_type[len("sequence<") : -1]
        return [_value_for(inner, seed + i) for i in range(3)]
    if field_type in scalars:
        return scalars[field_type]
    if field_type == "std_msgs/Header":
        return Header(stamp=Time(sec=1_700_000_000 + seed, nanosec=123 + seed), frame_id="room")
    if field_type == "builtin_interfaces/Time":
        return Time(sec=1_600_000_000 + seed, nanosec=456 + seed)
    raise AssertionError(f"test does not know how to fill {field_type}")


def filled_message(name: str):
    module = importlib.import_module("buildmpc_ros.msg")
    message = getattr(module, name)()
    for index, (field, field_type) in enumerate(message.get_fields_and_field_types().items()):
        setattr(message, field, _value_for(field_type, index))
    return message


def test_every_msg_file_is_compiled():
    module = importlib.import_module("buildmpc_ros.msg")
    assert len(MESSAGE_NAMES) >= 8
    for name in MESSAGE_NAMES:
        assert hasattr(module, name), name


@pytest.mark.parametrize("name", MESSAGE_NAMES)
def test_round_trip_through_rclpy(ros, name):
    sent = filled_message(name)
    received = ros.collect(f"/test/{name}", type(sent))
    ros.publish(f"/test/{name}", sent)
    got = ros.wait_for(received, timeout_s=5.0)
    for field in sent.get_fields_and_field_types():
        assert getattr(got, field) == getattr(sent, field), field
    assert got == sent


@pytest.mark.parametrize("name", MESSAGE_NAMES)
def test_every_field_is_documented_with_a_unit_or_meaning(name):
    for line in (MSG_DIR / f"{name}.msg").read_text().splitlines():
        code = line.split("#", 1)[0].strip()
        if not code or "=" in code or code.startswith("std_msgs/Header"):
            continue
        assert "#" in line, f"{name}: field without a comment: {line!r}"
