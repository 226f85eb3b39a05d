"""Bag tools: ``info`` (like ``ros2 bag info``), CSV export and repair of killed recordings.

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

Repair
------
A recording stopped by SIGKILL or a power cut leaves an MCAP file without its summary and
footer, and usually a partial last chunk; readers refuse it. :func:`repair` renames every such
file to ``<file>.bak`` (``.bak1``, ``.bak2``, ... if taken; the original bytes are never lost),
reads the backup record by record with mcap's non-seeking stream reader, keeps every record up
to the truncation point (a chunk counts only if complete and its CRC matches), writes a new
indexed ``.mcap`` in place of the original and a ``metadata.yaml`` with the recovered counts
(the old one kept as ``metadata.yaml.bak``).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import os
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import EndOfFile
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer
from rosbags.interfaces import Nodetype

from buildmpc_ros import __version__
from buildmpc_ros.bags.metadata import (
    METADATA_FILE,
    BagError,
    FileMetadata,
    TopicMetadata,
    build_metadata,
    parse_qos,
    read_metadata_yaml,
    topics_from_metadata,
    write_metadata_yaml,
)
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.bags.schema import normalize_type_name, typestore_from_definitions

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


# -- repair -------------------------------------------------------------------------------------


@dataclass
class FileRepair:
    """What :func:`repair` did to one ``.mcap`` file.

    Attributes
    ----------
    path : Path
        The (rewritten or intact) file.
    status : {"intact", "repaired"}
    backup : Path or None
        The original bytes, for a repaired file.
    original_size_bytes : int
    recovered_bytes : int
        Length of the original's leading part whose records were kept (all, if intact).
    messages : int
        Messages in the file after repair.
    stop_reason : str
        What ended reading the original ("" if intact).
    damaged_chunks : int
        Complete chunks of the original skipped because they did not decode or match their CRC.
    """

    path: Path
    status: str
    backup: Path | None
    original_size_bytes: int
    recovered_bytes: int
    messages: int
    stop_reason: str = ""
    damaged_chunks: int = 0


@dataclass
class RepairReport:
    """Result of :func:`repair`: per-file outcome and the recovered messages per topic."""

    folder: Path
    files: list[FileRepair]
    messages_per_topic: dict[str, int]
    metadata_rewritten: bool
    metadata_backup: Path | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def repaired(self) -> bool:
        """True if any file or ``metadata.yaml`` was rewritten."""
        return self.metadata_rewritten or any(f.status == "repaired" for f in self.files)

    @property
    def total_messages(self) -> int:
        return sum(self.messages_per_topic.values())

    def __str__(self) -> str:
        lines = [f"Bag {self.folder}: {'repaired' if self.repaired else 'nothing to repair'}"]
        for f in self.files:
            line = f"  {f.path.name}: {f.status}, {f.messages} messages"
            if f.status == "repaired":
                line += (
                    f", kept {f.recovered_bytes} of {f.original_size_bytes} bytes "
                    f"({f.stop_reason}); original kept as {f.backup.name if f.backup else '-'}"
                )
                if f.damaged_chunks:
                    line += f"; {f.damaged_chunks} damaged chunk(s) skipped"
            lines.append(line)
        if self.metadata_rewritten:
            backup = (
                f" (old one kept as {self.metadata_backup.name})" if self.metadata_backup else ""
            )
            lines.append(f"  {METADATA_FILE}: rewritten{backup}")
        lines.extend(f"  note: {note}" for note in self.notes)
        lines.append("  messages per topic:")
        width = max((len(t) for t in self.messages_per_topic), default=0)
        lines.extend(f"    {t:<{width}}  {n}" for t, n in sorted(self.messages_per_topic.items()))
        return "\n".join(lines)


def _backup_path(path: Path) -> Path:
    candidate = path.with_name(path.name + ".bak")
    index = 1
    while candidate.exists():
        candidate = path.with_name(f"{path.name}.bak{index}")
        index += 1
    return candidate


def _file_is_intact(path: Path) -> tuple[bool, str]:
    """Open through the reader, then read every record once, checking chunk CRCs."""
    try:
        with BagReader(path):
            pass
        with path.open("rb") as stream:
            for record in StreamReader(stream, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    breakup_chunk(record, validate_crc=True)
        return True, ""
    except Exception as error:  # noqa: BLE001 - any failure means the file needs rebuilding
        text = str(error).strip().splitlines()
        return False, text[0] if text else type(error).__name__


@dataclass
class _Recovered:
    messages: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    counts: dict[int, int] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    recovered_bytes: int = 0
    damaged_chunks: int = 0
    stop_reason: str = "end of file"


def _rebuild(original: Path, target: Path) -> _Recovered:
    """Copy every complete record of ``original`` into a new indexed MCAP at ``target``."""
    result = _Recovered()
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    old_schemas: dict[int, Schema] = {}
    compression: CompressionType | None = None
    pending_header: Header | None = None
    writer: Writer | None = None
    deferred: list[Metadata | Attachment] = []

    with original.open("rb") as source, target.open("wb") as sink:

        def ensure_writer() -> Writer:
            nonlocal writer
            if writer is None:
                writer = Writer(sink, compression=compression or CompressionType.ZSTD)
                profile = pending_header.profile if pending_header else "ros2"
                writer.start(profile=profile, library=f"buildmpc_ros {__version__} (repaired)")
                for record in deferred:
                    add_extra(writer, record)
            return writer

        def add_extra(out: Writer, record: Metadata | Attachment) -> None:
            if isinstance(record, Metadata):
                out.add_metadata(record.name, dict(record.metadata))
            else:
                out.add_attachment(
                    record.create_time, record.log_time, record.name, record.media_type, record.data
                )

        def add_schema(schema: Schema) -> None:
            old_schemas[schema.id] = schema

        def add_channel(channel: Channel) -> None:
            if channel.id in channel_ids:
                return
            out = ensure_writer()
            schema_id = 0
            if channel.schema_id:
                schema = old_schemas.get(channel.schema_id)
                if schema is None:
                    return  # schema lost: the channel's messages cannot be described
                if channel.schema_id not in schema_ids:
                    schema_ids[channel.schema_id] = out.register_schema(
                        schema.name, schema.encoding, schema.data
                    )
                    result.schemas[schema_ids[channel.schema_id]] = schema
                schema_id = schema_ids[channel.schema_id]
            new_id = out.register_channel(
                channel.topic, channel.message_encoding, schema_id, dict(channel.metadata)
            )
            channel_ids[channel.id] = new_id
            result.channels[new_id] = Channel(
                new_id, channel.topic, channel.message_encoding, dict(channel.metadata), schema_id
            )

        def add_message(message: Message) -> None:
            new_id = channel_ids.get(message.channel_id)
            if new_id is None:
                return
            ensure_writer().add_message(
                new_id, message.log_time, message.data, message.publish_time, message.sequence
            )
            result.messages += 1
            result.counts[new_id] = result.counts.get(new_id, 0) + 1
            t = message.log_time
            result.start_ns = t if result.start_ns is None else min(result.start_ns, t)
            result.end_ns = t if result.end_ns is None else max(result.end_ns, t)

        def handle(record: Any) -> None:
            if isinstance(record, Schema):
                add_schema(record)
            elif isinstance(record, Channel):
                add_channel(record)
            elif isinstance(record, Message):
                add_message(record)

        records = StreamReader(source, emit_chunks=True).records
        try:
            for record in records:
                if isinstance(record, Header):
                    pending_header = record
                elif isinstance(record, Chunk):
                    # The stream reader yields only chunks read to their end, so a chunk that
                    # fails to decode or to match its CRC is damaged, not cut: skip it whole.
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except Exception:  # noqa: BLE001 - any decoding failure marks it damaged
                        result.damaged_chunks += 1
                        result.recovered_bytes = source.tell()
                        continue
                    if compression is None:
                        compression = {
                            "zstd": CompressionType.ZSTD,
                            "lz4": CompressionType.LZ4,
                        }.get(record.compression, CompressionType.NONE)
                    for item in inner:
                        handle(item)
                elif isinstance(record, (Metadata, Attachment)):
                    # Held back until the first chunk tells the compression to write with.
                    if writer is None:
                        deferred.append(record)
                    else:
                        add_extra(writer, record)
                elif isinstance(record, (DataEnd, Footer)):
                    result.recovered_bytes = source.tell()
                    result.stop_reason = "end of data section"
                    break
                else:
                    handle(record)
                result.recovered_bytes = source.tell()
        except Exception as error:  # noqa: BLE001 - the truncation point shows as any error
            if isinstance(error, (EndOfFile, struct.error)):
                reason = "the file ends inside a record (truncated)"
            elif isinstance(error, CRCValidationError):
                reason = "chunk CRC mismatch (damaged or partial chunk)"
            else:
                text = str(error).strip().splitlines()
                reason = text[0] if text else type(error).__name__
            result.stop_reason = f"stopped at byte {result.recovered_bytes}: {reason}"
        ensure_writer().finish()
    return result


def _hash_of(schema: Schema | None) -> str:
    if schema is None or not schema.data.strip():
        return ""
    try:
        name = normalize_type_name(schema.name)
        store = typestore_from_definitions({name: (schema.encoding, schema.data.decode())})
        return store.hash_rihs01(name)
    except (BagError, UnicodeDecodeError, KeyError):
        return ""


def _hash_of_type(bag: BagReader, topic: str, type_name: str) -> str:
    try:
        return bag.typestore([topic]).hash_rihs01(type_name)
    except (BagError, KeyError):
        return ""


def repair(folder: str | os.PathLike[str]) -> RepairReport:
    """Make a bag cut off by a hard kill readable again; see the module docstring.

    Intact files are left as they are; ``metadata.yaml`` is rewritten (with a backup) when a
    file was repaired or when it is missing, unreadable or disagrees with the files.

    Raises
    ------
    BagError
        If ``folder`` is not a folder or holds no ``.mcap`` file.
    """
    root = Path(folder)
    if not root.is_dir():
        raise BagError(f"bag folder not found: {root}")
    old_information: Mapping[str, Any] | None
    notes: list[str] = []
    try:
        old_information = read_metadata_yaml(root)
    except BagError as error:
        old_information = None
        if (root / METADATA_FILE).exists():
            notes.append(f"old {METADATA_FILE} unusable: {error}")
    if old_information is not None:
        names = [Path(str(p)).name for p in old_information["relative_file_paths"]]
        missing = [n for n in names if not (root / n).is_file()]
        if missing:
            notes.append(f"files listed but missing, dropped: {missing}")
        names = [n for n in names if (root / n).is_file()]
    else:
        names = sorted(p.name for p in root.glob("*.mcap"))
    if not names:
        raise BagError(f"{root}: no .mcap file to repair")

    file_reports: list[FileRepair] = []
    file_meta: list[FileMetadata] = []
    topics: dict[str, TopicMetadata] = {}
    try:
        declared = {t.name: t for t in topics_from_metadata(old_information or {})}
    except BagError as error:
        declared = {}
        notes.append(f"old topic list unusable: {error}")

    def add_topic(
        name: str, type_name: str, qos: list[dict[str, Any]], digest: str, count: int
    ) -> None:
        if not qos and name in declared:
            qos = declared[name].offered_qos
        entry = topics.setdefault(name, TopicMetadata(name, type_name, qos, digest, 0))
        entry.message_count += count

    def add_channels(
        channels: Mapping[int, Channel],
        schemas: Mapping[int, Schema],
        counts: Mapping[int, int],
    ) -> None:
        for channel_id, channel in channels.items():
            schema = schemas.get(channel.schema_id)
            if schema is not None and schema.name:
                type_name = normalize_type_name(schema.name)
            elif channel.topic in declared:
                type_name = declared[channel.topic].type
            else:
                type_name = ""
            add_topic(
                channel.topic,
                type_name,
                parse_qos(channel.metadata.get("offered_qos_profiles", "")),
                channel.metadata.get("topic_type_hash", "") or _hash_of(schema),
                counts.get(channel_id, 0),
            )

    any_repaired = False
    for name in names:
        path = root / name
        size = path.stat().st_size
        intact, _ = _file_is_intact(path)
        if intact:
            with BagReader(path) as bag:
                for t in bag.topics():
                    digest = t.type_description_hash
                    if not digest and t.type:
                        digest = _hash_of_type(bag, t.name, t.type)
                    add_topic(t.name, t.type, t.offered_qos, digest, t.count)
                count = bag.message_count
                start = bag.start_ns or 0
                file_meta.append(FileMetadata(name, start, bag.duration_ns, count))
            file_reports.append(FileRepair(path, "intact", None, size, size, count))
            continue
        backup = _backup_path(path)
        os.replace(path, backup)
        recovered = _rebuild(backup, path)
        any_repaired = True
        add_channels(recovered.channels, recovered.schemas, recovered.counts)
        start = recovered.start_ns or 0
        duration = (recovered.end_ns - recovered.start_ns) if recovered.messages else 0
        file_meta.append(FileMetadata(name, start, duration, recovered.messages))
        file_reports.append(
            FileRepair(
                path,
                "repaired",
                backup,
                size,
                recovered.recovered_bytes,
                recovered.messages,
                recovered.stop_reason,
                recovered.damaged_chunks,
            )
        )

    information = build_metadata(
        files=file_meta,
        topics=list(topics.values()),
        custom_data=(old_information or {}).get("custom_data") or {},
        ros_distro=str((old_information or {}).get("ros_distro") or "kilted"),
    )
    rewrite = any_repaired or old_information is None or _disagrees(old_information, information)
    metadata_backup = None
    if rewrite:
        old = root / METADATA_FILE
        if old.exists():
            metadata_backup = _backup_path(old)
            os.replace(old, metadata_backup)
        write_metadata_yaml(root, information)
    return RepairReport(
        folder=root,
        files=file_reports,
        messages_per_topic={t.name: t.message_count for t in topics.values()},
        metadata_rewritten=rewrite,
        metadata_backup=metadata_backup,
        notes=notes,
    )


def _disagrees(old: Mapping[str, Any], new: Mapping[str, Any]) -> bool:
    """True if the counts or files of an existing ``metadata.yaml`` differ from the files'."""
    if old.get("message_count") != new["message_count"]:
        return True
    if [Path(str(p)).name for p in old.get("relative_file_paths", [])] != new[
        "relative_file_paths"
    ]:
        return True
    try:
        old_counts = {t.name: t.message_count for t in topics_from_metadata(old)}
    except BagError:
        return True
    new_counts = {t.name: t.message_count for t in topics_from_metadata(new)}
    old_duration = (old.get("duration") or {}).get("nanoseconds")
    return old_counts != new_counts or old_duration != new["duration"]["nanoseconds"]
