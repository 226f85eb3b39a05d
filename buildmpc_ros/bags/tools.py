"""Bag tools: ``info`` (like ``ros2 bag info``) and CSV export.

CSV export
----------
:func:`export_csv` writes one tidy CSV per topic, one row per message, named after the topic
with ``/`` replaced by ``.`` (``/rooms/state`` -> ``rooms.state.csv``; ROS names cannot hold a
dot, so names never collide). Columns:

- ``log_time_s``: the bag's receive time, s, written exactly (``<sec>.<9-digit ns>``);
- ``stamp_s``: ``header.stamp``, s, exactly; empty for messages without a header (``/clock``);
- then every field, flattened in definition order:

  - a scalar field is one column named by its path (``header.frame_id`` -> ``frame_id``,
    nested messages as ``outer.inner``); booleans are ``1``/``0``, floats are written with
    ``repr`` (round trip exact, ``nan``/``inf`` as such);
  - a ``builtin_interfaces/Time`` or ``Duration`` field ``x`` is one column ``x_s``, seconds;
  - in a message with ``room_names`` (R rooms), an array of length R is one column per room,
    ``temperature_c[bedroom_1]``; ``room_names`` itself gives no column;
  - in a message with ``room_names`` and ``horizon`` N (``MpcPlan``), an array of length N*R,
    row-major, is ``predicted_temperature_c[k][room]`` for k = 0..N-1;
  - any other array is ``name[i]`` for i = 0, 1, ...

The columns of a file are the union over its messages in first-seen order; a message that
lacks a column (fewer rooms, shorter forecast) leaves the cell empty.

Repair of recordings cut off by a hard kill is :mod:`buildmpc_ros.bags.repair`'s.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import os
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype

from buildmpc_ros.bags.metadata import (
    BagError,
)
from buildmpc_ros.bags.reader import BagReader

_TIME_TYPES = ("builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration")

# -- info ---------------------------------------------------------------------------------------


def _format_size(size: int) -> str:
    value = float(size)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    raise AssertionError("unreachable")


def ns_to_text(ns: int) -> str:
    """Return ``<sec>.<9-digit ns>``, the exact decimal seconds of an ns count."""
    sign = "-" if ns < 0 else ""
    ns = abs(int(ns))
    return f"{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def _format_instant(ns: int) -> str:
    moment = datetime.fromtimestamp(ns // 1_000_000_000, tz=UTC)
    return f"{moment:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} UTC ({ns_to_text(ns)})"


def info(folder: str | os.PathLike[str]) -> str:
    """Describe a bag as ``ros2 bag info`` does: files, size, time span, topics with counts.

    Times are printed in UTC and as seconds since the epoch (in simulation the epoch of the
    simulated clock).
    """
    with BagReader(folder) as bag:
        label = 19
        lines = [
            f"{'Files:':<{label}}{bag.files[0].name}",
            *[f"{'':<{label}}{p.name}" for p in bag.files[1:]],
            f"{'Bag size:':<{label}}{_format_size(bag.size_bytes)}",
            f"{'Storage id:':<{label}}mcap",
            f"{'ROS Distro:':<{label}}{bag.ros_distro or 'unknown'}",
            f"{'Duration:':<{label}}{ns_to_text(bag.duration_ns)}s",
        ]
        if bag.start_ns is not None:
            lines.append(f"{'Start:':<{label}}{_format_instant(bag.start_ns)}")
            lines.append(f"{'End:':<{label}}{_format_instant(bag.end_ns)}")
        lines.append(f"{'Messages:':<{label}}{bag.message_count}")
        lines.append(f"{'Compression:':<{label}}{', '.join(bag.compression) or 'none'} (chunks)")
        records = sorted({name for name, _ in bag.metadata_records()})
        lines.append(f"{'Metadata records:':<{label}}{', '.join(records) or 'none'}")
        topics = bag.topics()
        width = max((len(t.name) for t in topics), default=0)
        type_width = max((len(t.type) for t in topics), default=0)
        prefix = "Topic information:"
        if not topics:
            lines.append(f"{prefix:<{label}}none")
        for index, topic in enumerate(topics):
            lead = f"{prefix:<{label}}" if index == 0 else " " * label
            lines.append(
                f"{lead}Topic: {topic.name:<{width}} | Type: {topic.type:<{type_width}} | "
                f"Count: {topic.count} | Serialization Format: cdr"
            )
        return "\n".join(lines)


# -- export -------------------------------------------------------------------------------------


def topic_file_name(topic: str) -> str:
    """Return the CSV file name of a topic: ``/rooms/state`` -> ``rooms.state.csv``."""
    return topic.strip("/").replace("/", ".") + ".csv"


def _scalar_text(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return str(value)


def _is_message(value: Any) -> bool:
    return hasattr(value, "__msgtype__")


def _time_text(value: Any) -> str:
    return ns_to_text(int(value.sec) * 1_000_000_000 + int(value.nanosec))


@functools.lru_cache(maxsize=512)
def _class_fields(cls: type) -> tuple[str, ...]:
    # rosbags message classes are dataclasses whose constants (and ``__msgtype__``) are fields
    # with defaults; the message's own fields have none.
    return tuple(
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    )


def _fields(msg: Any) -> tuple[str, ...]:
    return _class_fields(type(msg))


def _fixed_shape(store: Any, type_name: str) -> bool:
    """True if no field of the type (or its nested types) is a variable-length sequence."""
    for _, (node, args) in store.fielddefs[type_name][1]:
        if node == Nodetype.SEQUENCE:
            return False
        if node == Nodetype.NAME and not _fixed_shape(store, args):
            return False
        nested = node == Nodetype.ARRAY and args[0][0] == Nodetype.NAME
        if nested and not _fixed_shape(store, args[0][1]):
            return False
    return True


def flatten_message(msg: Any, prefix: str = "") -> dict[str, str]:
    """Flatten a decoded message into ``{column: text}`` by the scheme of this module."""
    out: dict[str, str] = {}
    names = _fields(msg)
    rooms = list(msg.room_names) if "room_names" in names else None
    horizon = int(msg.horizon) if "horizon" in names else None
    for name in names:
        value = getattr(msg, name)
        column = f"{prefix}{name}"
        if name == "room_names" and rooms is not None:
            continue
        if not prefix and name == "header" and _is_message(value):
            out["stamp_s"] = _time_text(value.stamp)
            out["frame_id"] = str(value.frame_id)
        elif _is_message(value) and value.__msgtype__ in _TIME_TYPES:
            out[f"{column}_s"] = _time_text(value)
        elif _is_message(value):
            out.update(flatten_message(value, prefix=f"{column}."))
        elif isinstance(value, (list, tuple, np.ndarray, bytes)):
            items = list(value)
            if rooms and len(items) == len(rooms):
                for room, item in zip(rooms, items, strict=True):
                    out[f"{column}[{room}]"] = _scalar_text(item)
            elif rooms and horizon and len(items) == horizon * len(rooms):
                for index, item in enumerate(items):
                    k, i = divmod(index, len(rooms))
                    out[f"{column}[{k}][{rooms[i]}]"] = _scalar_text(item)
            else:
                for index, item in enumerate(items):
                    if _is_message(item):
                        out.update(flatten_message(item, prefix=f"{column}[{index}]."))
                    else:
                        out[f"{column}[{index}]"] = _scalar_text(item)
        else:
            out[column] = _scalar_text(value)
    return out


def export_csv(
    folder: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
) -> list[Path]:
    """Export the bag's topics to one CSV per topic in ``out_dir``; return the files written.

    Two passes over the bag (columns, then rows) keep memory flat for long recordings.
    Existing CSVs of the same names are replaced; ``out_dir`` may not be the bag folder.
    """
    out = Path(out_dir)
    with BagReader(folder) as bag:
        if out.resolve() == bag.folder.resolve():
            raise BagError(f"{out}: export into the bag folder itself is refused")
        selected = bag.select_topics(bag.topic_names() if topics is None else list(topics))
        store = bag.typestore(selected)
        types = {t.name: t.type for t in bag.topics()}
        fixed = {topic for topic in selected if _fixed_shape(store, types[topic])}
        # Pass 1: the columns. A type without sequences has the columns of its first message,
        # so only messages of the other types are decoded here.
        columns: dict[str, dict[str, None]] = {
            topic: {"log_time_s": None, "stamp_s": None} for topic in selected
        }
        seen_fixed: set[str] = set()
        for topic, type_name, _, data in bag.messages(selected):
            if topic in seen_fixed:
                continue
            known = columns[topic]
            for column in flatten_message(store.deserialize_cdr(data, type_name)):
                known.setdefault(column, None)
            if topic in fixed:
                seen_fixed.add(topic)
        out.mkdir(parents=True, exist_ok=True)
        paths = {topic: out / topic_file_name(topic) for topic in selected}
        handles = {
            topic: path.open("w", newline="", encoding="utf-8") for topic, path in paths.items()
        }
        try:
            writers = {}
            for topic, handle in handles.items():
                writers[topic] = csv.DictWriter(handle, fieldnames=list(columns[topic]), restval="")
                writers[topic].writeheader()
            for topic, log_time, msg in bag.decoded(selected):
                row = flatten_message(msg)
                row["log_time_s"] = ns_to_text(log_time)
                writers[topic].writerow(row)
        finally:
            for handle in handles.values():
                handle.close()
    return sorted(paths.values())
