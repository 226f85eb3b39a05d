"""The rosbag2 ``metadata.yaml`` of a bag folder, offered QoS profiles and the bag error type.

The file follows rosbag2's format version 9 (ROS 2 Jazzy and later) as rosbag2 writes it and as
``rosbags.rosbag2.Reader`` checks it::

    rosbag2_bagfile_information:
      version: 9
      storage_identifier: mcap
      duration: {nanoseconds: ...}               # last minus first log time, ns
      starting_time: {nanoseconds_since_epoch: ...}
      message_count: ...
      topics_with_message_count:
        - topic_metadata:
            name: /rooms/state
            type: buildmpc_ros/msg/RoomStates
            serialization_format: cdr
            offered_qos_profiles: [ {history: keep_last, depth: 10, ...} ]
            type_description_hash: RIHS01_...
          message_count: ...
      compression_format: ''                     # chunk compression lives inside the MCAP
      compression_mode: ''
      relative_file_paths: [bag_0.mcap]
      files: [ {path: bag_0.mcap, starting_time: ..., duration: ..., message_count: ...} ]
      custom_data: {key: value}
      ros_distro: kilted

In version 9 the per-topic ``offered_qos_profiles`` is a YAML sequence of profiles with enum
values as lower-case names; inside the MCAP file the channel metadata holds the same list as a
YAML string (key ``offered_qos_profiles``) next to ``topic_type_hash``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

METADATA_FILE = "metadata.yaml"
ROSBAG2_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
ROS_DISTRO = "kilted"
SERIALIZATION_FORMAT = "cdr"

#: rosbag2's spelling of an infinite QoS duration (RMW_DURATION_INFINITE split in sec/nsec).
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}

_QOS_CHOICES = {
    "history": ("system_default", "keep_last", "keep_all", "unknown"),
    "reliability": ("system_default", "reliable", "best_effort", "unknown", "best_available"),
    "durability": (
        "system_default",
        "transient_local",
        "volatile",
        "unknown",
        "best_available",
    ),
    "liveliness": (
        "system_default",
        "automatic",
        "manual_by_node",
        "manual_by_topic",
        "unknown",
        "best_available",
    ),
}


class BagError(ValueError):
    """A bag cannot be written, read or repaired; the message says why in one line."""


def qos_profile(
    *,
    reliability: str = "reliable",
    durability: str = "volatile",
    history: str = "keep_last",
    depth: int = 10,
) -> dict[str, Any]:
    """Return one offered QoS profile in rosbag2's version-9 layout (infinite time limits)."""
    profile = {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(INFINITE_DURATION),
        "lifespan": dict(INFINITE_DURATION),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(INFINITE_DURATION),
        "avoid_ros_namespace_conventions": False,
    }
    validate_qos([profile])
    return profile


def validate_qos(profiles: Sequence[Mapping[str, Any]]) -> None:
    """Check a list of offered QoS profiles; raise :class:`BagError` naming the bad entry."""
    if not isinstance(profiles, Sequence) or isinstance(profiles, str):
        raise BagError(f"offered QoS profiles must be a list of dicts, got {type(profiles)}")
    for index, profile in enumerate(profiles):
        if not isinstance(profile, Mapping):
            raise BagError(f"offered QoS profile {index} must be a dict, got {type(profile)}")
        for key, choices in _QOS_CHOICES.items():
            value = profile.get(key)
            if value not in choices:
                raise BagError(
                    f"offered QoS profile {index}: {key} must be one of {choices}, got {value!r}"
                )
        depth = profile.get("depth")
        if not isinstance(depth, int) or isinstance(depth, bool) or depth < 0:
            raise BagError(f"offered QoS profile {index}: depth must be an int >= 0")
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            value = profile.get(key)
            if not isinstance(value, Mapping) or set(value) != {"sec", "nsec"}:
                raise BagError(f"offered QoS profile {index}: {key} must be {{sec, nsec}}")
        if not isinstance(profile.get("avoid_ros_namespace_conventions"), bool):
            raise BagError(
                f"offered QoS profile {index}: avoid_ros_namespace_conventions must be a bool"
            )


#: Data topics: reliable, volatile, keep last 10.
DEFAULT_QOS: dict[str, Any] = qos_profile()
#: ``/clock``: best effort, keep last 1, as ROS 2 publishes the clock.
CLOCK_QOS: dict[str, Any] = qos_profile(reliability="best_effort", depth=1)


def default_qos_for_topic(topic: str) -> list[dict[str, Any]]:
    """Return the offered QoS profiles assumed for ``topic`` when the recorder gives none."""
    return [dict(CLOCK_QOS if topic == "/clock" else DEFAULT_QOS)]


def qos_to_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """Serialize offered QoS profiles to the YAML string stored in MCAP channel metadata."""
    if not profiles:
        return ""
    return yaml.safe_dump(
        [dict(p) for p in profiles], default_flow_style=False, sort_keys=False
    ).strip()


def parse_qos(value: Any) -> list[dict[str, Any]]:
    """Parse offered QoS profiles given as a YAML string (MCAP, rosbag2 < 9) or a list.

    Older rosbag2 versions stored enum values as integers; they are kept as read. A value that
    is not a list of dicts gives an empty list, since QoS is informative only.
    """
    if isinstance(value, str):
        if not value.strip():
            return []
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            return []
    if not isinstance(value, list):
        return []
    return [dict(item) for item in value if isinstance(item, dict)]


@dataclass
class TopicMetadata:
    """One entry of ``topics_with_message_count``."""

    name: str
    type: str
    offered_qos: list[dict[str, Any]]
    type_description_hash: str
    message_count: int


@dataclass
class FileMetadata:
    """One entry of ``files``: a storage file of the bag and its messages' time span."""

    path: str
    starting_time_ns: int
    duration_ns: int
    message_count: int


def build_metadata(
    *,
    files: Sequence[FileMetadata],
    topics: Sequence[TopicMetadata],
    custom_data: Mapping[str, str] | None = None,
    ros_distro: str = ROS_DISTRO,
) -> dict[str, Any]:
    """Return the ``rosbag2_bagfile_information`` mapping for the given files and topics.

    The bag's start is the earliest start of a file that holds messages and its duration runs
    to the latest message; a bag without messages starts at 0 with duration 0.
    """
    with_messages = [f for f in files if f.message_count > 0]
    if with_messages:
        start_ns = min(f.starting_time_ns for f in with_messages)
        end_ns = max(f.starting_time_ns + f.duration_ns for f in with_messages)
    else:
        start_ns = end_ns = 0
    return {
        "version": ROSBAG2_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": int(end_ns - start_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": int(sum(f.message_count for f in files)),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": SERIALIZATION_FORMAT,
                    "offered_qos_profiles": [dict(p) for p in t.offered_qos],
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": int(t.message_count),
            }
            for t in topics
        ],
        # MCAP compresses its chunks itself: rosbag2 then records no file/message compression.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": int(f.starting_time_ns)},
                "duration": {"nanoseconds": int(f.duration_ns)},
                "message_count": int(f.message_count),
            }
            for f in files
        ],
        "custom_data": {str(k): str(v) for k, v in (custom_data or {}).items()},
        "ros_distro": ros_distro,
    }


def metadata_to_yaml(information: Mapping[str, Any]) -> str:
    """Serialize a ``rosbag2_bagfile_information`` mapping as the text of ``metadata.yaml``."""
    return yaml.safe_dump(
        {"rosbag2_bagfile_information": dict(information)},
        default_flow_style=False,
        sort_keys=False,
        allow_unicode=True,
    )


def write_metadata_yaml(folder: str | os.PathLike[str], information: Mapping[str, Any]) -> Path:
    """Write ``<folder>/metadata.yaml`` atomically (a reader never sees a half-written file)."""
    path = Path(folder) / METADATA_FILE
    tmp = path.with_name(METADATA_FILE + ".tmp")
    tmp.write_text(metadata_to_yaml(information), encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_metadata_yaml(folder: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and check ``<folder>/metadata.yaml``; return its ``rosbag2_bagfile_information``.

    Raises
    ------
    BagError
        If the file is missing, not YAML, not rosbag2 metadata, of an unsupported version or
        storage, or lacks a required key.
    """
    path = Path(folder) / METADATA_FILE
    if not path.is_file():
        raise BagError(f"{folder}: no {METADATA_FILE} (not a rosbag2 bag folder)")
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise BagError(f"{path}: not valid YAML ({first_line})") from None
    if not isinstance(document, dict) or not isinstance(
        document.get("rosbag2_bagfile_information"), dict
    ):
        raise BagError(f"{path}: no rosbag2_bagfile_information mapping")
    information = document["rosbag2_bagfile_information"]
    version = information.get("version")
    if not isinstance(version, int) or not 4 <= version <= ROSBAG2_VERSION:
        raise BagError(f"{path}: unsupported rosbag2 metadata version {version!r}")
    storage = information.get("storage_identifier")
    if storage != STORAGE_IDENTIFIER:
        raise BagError(f"{path}: storage {storage!r} is not supported (only mcap)")
    for key in ("relative_file_paths", "topics_with_message_count"):
        if not isinstance(information.get(key), list):
            raise BagError(f"{path}: key {key!r} is missing or not a list")
    mode = str(information.get("compression_mode") or "").lower()
    if mode not in ("", "none"):
        raise BagError(f"{path}: compression mode {mode!r} is not supported")
    return information


def topics_from_metadata(information: Mapping[str, Any]) -> list[TopicMetadata]:
    """Return the topic entries of a ``rosbag2_bagfile_information`` mapping."""
    topics = []
    for entry in information.get("topics_with_message_count", []):
        try:
            meta = entry["topic_metadata"]
            topics.append(
                TopicMetadata(
                    name=str(meta["name"]),
                    type=str(meta["type"]),
                    offered_qos=parse_qos(meta.get("offered_qos_profiles", [])),
                    type_description_hash=str(meta.get("type_description_hash", "") or ""),
                    message_count=int(entry.get("message_count", 0)),
                )
            )
        except (KeyError, TypeError, ValueError):
            raise BagError(f"malformed topic entry in {METADATA_FILE}: {entry!r}") from None
    return topics
