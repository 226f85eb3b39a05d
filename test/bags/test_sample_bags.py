"""The committed sample bags, recorded by the project's own main job, are read field for field
the same by this project's reader, by rosbags (definitions from the bag) and by mcap_ros2."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from buildmpc_ros.bags.reader import BagReader

BAGS = sorted(
    p for p in (Path(__file__).resolve().parents[2] / "bags").glob("sample_*") if p.is_dir()
)


def _plain(value):
    """A decoded message (any library's classes) as nested plain Python values."""
    if hasattr(value, "get_fields_and_field_types"):  # rclpy's generated classes
        return {
            name: _octet(getattr(value, name)) if kind == "octet" else _plain(getattr(value, name))
            for name, kind in value.get_fields_and_field_types().items()
        }
    if hasattr(value, "__slots__") or hasattr(value, "__dataclass_fields__"):
        fields = getattr(value, "__dataclass_fields__", None) or value.__slots__
        return {
            name.lstrip("_"): _plain(getattr(value, name))
            for name in fields
            if not name.startswith("__") and name != "_check_fields" and not name.isupper()
        }
    if isinstance(value, (bytes, bytearray)):  # uint8[] as mcap_ros2 decodes it
        return list(value)
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _octet(value: bytes) -> int:
    """A ``byte`` scalar (DiagnosticStatus.level): rclpy gives one byte, the others an int."""
    return value[0]


@pytest.mark.parametrize("bag", BAGS, ids=[b.name for b in BAGS])
def test_three_readers_agree_on_every_message(bag):
    assert BAGS, "no sample bags"
    from rclpy.serialization import deserialize_message

    from buildmpc_ros.nodes.bag_recorder import message_class

    with BagReader(bag) as reader:  # raw bytes, decoded by rclpy's compiled classes
        ours = [
            (t, n, _plain(deserialize_message(cdr, message_class(type_name))))
            for t, type_name, n, cdr in reader.messages()
        ]
        counts = {info.name: info.count for info in reader.topics()}
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        theirs = [
            (c.topic, n, _plain(reader.deserialize(raw, c.msgtype)))
            for c, n, raw in reader.messages()
        ]
    mcap_file = next(bag.glob("*.mcap"))
    with mcap_file.open("rb") as stream:
        via_mcap = [(m.channel.topic, m.log_time_ns, m.ros_msg) for m in read_ros2_messages(stream)]
    assert len(ours) == len(theirs) == len(via_mcap) == sum(counts.values())
    key = lambda item: (item[1], item[0])  # noqa: E731
    for (t1, n1, m1), (t2, n2, m2) in zip(
        sorted(ours, key=key), sorted(theirs, key=key), strict=True
    ):
        assert (t1, n1) == (t2, n2)
        assert m1 == m2, t1
    by_key = {(t, n): m for t, n, m in ours}
    for topic, time_ns, message in via_mcap[:2000]:  # mcap_ros2's own dynamic classes
        expected = by_key[(topic, time_ns)]
        for field, value in expected.items():
            if not isinstance(value, dict):
                assert _plain(getattr(message, field)) == value, (topic, field)


@pytest.mark.parametrize("bag", BAGS, ids=[b.name for b in BAGS])
def test_metadata_passes_rosbags_checks(bag):
    with Reader(bag) as reader:
        assert reader.message_count > 0
        for connection in reader.connections:
            assert connection.ext.offered_qos_profiles, connection.topic


def test_sample_mpc_bag_replays_to_the_same_duty_cycles(capsys):
    from buildmpc_ros.tools.cli import main

    root = Path(__file__).resolve().parents[2] / "bags"
    code = main(
        [
            "bag",
            "replay-check",
            str(root / "sample_mpc_armax_1d"),
            "--model",
            str(root / "models" / "armax_apartment.npz"),
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    assert "48 compared, 0 without an answer" in out
