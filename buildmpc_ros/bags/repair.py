"""Repair of bags cut off by a hard kill.

A recording stopped by SIGKILL or a power cut leaves an MCAP file without its summary and
footer, and usually a partial last chunk; readers refuse it. :func:`repair` renames every such
file to ``<file>.bak`` (``.bak1``, ``.bak2``, ... if taken; the original bytes are never lost),
reads the backup record by record with mcap's non-seeking stream reader, keeps every record up
to the truncation point (a chunk counts only if complete and its CRC matches), writes a new
indexed ``.mcap`` in place of the original and a ``metadata.yaml`` with the recovered counts
(the old one kept as ``metadata.yaml.bak``).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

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
from buildmpc_ros.bags.reader import BagReader, channel_type_name
from buildmpc_ros.bags.schema import normalize_type_name, typestore_from_definitions

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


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


class _Rebuilder:
    """The new indexed MCAP file written from the records of a damaged one, in their order.

    Channels and messages get the ids the new writer gives them; what was recovered is kept
    in :attr:`result` under those ids.
    """

    def __init__(self, sink: BinaryIO) -> None:
        self.result = _Recovered()
        self._sink = sink
        self._header: Header | None = None
        self._compression: CompressionType | None = None
        self._writer: Writer | None = None
        self._deferred: list[Metadata | Attachment] = []
        self._old_schemas: dict[int, Schema] = {}
        self._schema_ids: dict[int, int] = {}
        self._channel_ids: dict[int, int] = {}

    def writer(self) -> Writer:
        """The new file's writer, started at the first record that needs it."""
        if self._writer is None:
            self._writer = Writer(self._sink, compression=self._compression or CompressionType.ZSTD)
            profile = self._header.profile if self._header else "ros2"
            self._writer.start(profile=profile, library=f"buildmpc_ros {__version__} (repaired)")
            for record in self._deferred:
                self._write_extra(self._writer, record)
        return self._writer

    def add(self, record: Any) -> None:
        """Copy one top-level record of the original (not the end of its data section)."""
        if isinstance(record, Header):
            self._header = record
        elif isinstance(record, Chunk):
            self._add_chunk(record)
        elif isinstance(record, (Metadata, Attachment)):
            # Held back until the first chunk tells the compression to write with.
            if self._writer is None:
                self._deferred.append(record)
            else:
                self._write_extra(self._writer, record)
        else:
            self._add_indexed(record)

    def _add_chunk(self, chunk: Chunk) -> None:
        # The stream reader yields only chunks read to their end, so a chunk that fails to
        # decode or to match its CRC is damaged, not cut: skip it whole.
        try:
            inner = breakup_chunk(chunk, validate_crc=True)
        except Exception:  # noqa: BLE001 - any decoding failure marks it damaged
            self.result.damaged_chunks += 1
            return
        if self._compression is None:
            self._compression = _COMPRESSION.get(chunk.compression, CompressionType.NONE)
        for item in inner:
            self._add_indexed(item)

    def _add_indexed(self, record: Any) -> None:
        if isinstance(record, Schema):
            self._old_schemas[record.id] = record
        elif isinstance(record, Channel):
            self._add_channel(record)
        elif isinstance(record, Message):
            self._add_message(record)

    @staticmethod
    def _write_extra(out: Writer, record: Metadata | Attachment) -> None:
        if isinstance(record, Metadata):
            out.add_metadata(record.name, dict(record.metadata))
        else:
            out.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )

    def _add_channel(self, channel: Channel) -> None:
        if channel.id in self._channel_ids:
            return
        out = self.writer()
        schema_id = 0
        if channel.schema_id:
            schema = self._old_schemas.get(channel.schema_id)
            if schema is None:
                return  # schema lost: the channel's messages cannot be described
            if channel.schema_id not in self._schema_ids:
                self._schema_ids[channel.schema_id] = out.register_schema(
                    schema.name, schema.encoding, schema.data
                )
                self.result.schemas[self._schema_ids[channel.schema_id]] = schema
            schema_id = self._schema_ids[channel.schema_id]
        new_id = out.register_channel(
            channel.topic, channel.message_encoding, schema_id, dict(channel.metadata)
        )
        self._channel_ids[channel.id] = new_id
        self.result.channels[new_id] = Channel(
            new_id, channel.topic, channel.message_encoding, dict(channel.metadata), schema_id
        )

    def _add_message(self, message: Message) -> None:
        new_id = self._channel_ids.get(message.channel_id)
        if new_id is None:
            return
        self.writer().add_message(
            new_id, message.log_time, message.data, message.publish_time, message.sequence
        )
        result = self.result
        result.messages += 1
        result.counts[new_id] = result.counts.get(new_id, 0) + 1
        t = message.log_time
        result.start_ns = t if result.start_ns is None else min(result.start_ns, t)
        result.end_ns = t if result.end_ns is None else max(result.end_ns, t)


def _stop_text(error: Exception) -> str:
    """Why reading the original stopped, in one line."""
    if isinstance(error, (EndOfFile, struct.error)):
        return "the file ends inside a record (truncated)"
    if isinstance(error, CRCValidationError):
        return "chunk CRC mismatch (damaged or partial chunk)"
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


def _rebuild(original: Path, target: Path) -> _Recovered:
    """Copy every complete record of ``original`` into a new indexed MCAP at ``target``."""
    with original.open("rb") as source, target.open("wb") as sink:
        rebuilder = _Rebuilder(sink)
        result = rebuilder.result
        try:
            for record in StreamReader(source, emit_chunks=True).records:
                if isinstance(record, (DataEnd, Footer)):
                    result.recovered_bytes = source.tell()
                    result.stop_reason = "end of data section"
                    break
                rebuilder.add(record)
                result.recovered_bytes = source.tell()
        except Exception as error:  # noqa: BLE001 - the truncation point shows as any error
            result.stop_reason = f"stopped at byte {result.recovered_bytes}: {_stop_text(error)}"
        rebuilder.writer().finish()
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


class _TopicTable:
    """The topics of the repaired bag, their counts summed over its files.

    What a file does not say (QoS, type) is taken from the old ``metadata.yaml``'s topics.
    """

    def __init__(self, declared: Mapping[str, TopicMetadata]) -> None:
        self.declared = dict(declared)
        self.topics: dict[str, TopicMetadata] = {}

    def add(
        self, name: str, type_name: str, qos: list[dict[str, Any]], digest: str, count: int
    ) -> None:
        if not qos and name in self.declared:
            qos = self.declared[name].offered_qos
        entry = self.topics.setdefault(name, TopicMetadata(name, type_name, qos, digest, 0))
        entry.message_count += count

    def add_bag(self, bag: BagReader) -> None:
        """The topics of an intact file, as its reader describes them."""
        for t in bag.topics():
            digest = t.type_description_hash
            if not digest and t.type:
                digest = _hash_of_type(bag, t.name, t.type)
            self.add(t.name, t.type, t.offered_qos, digest, t.count)

    def add_recovered(self, recovered: _Recovered) -> None:
        """The topics of a rebuilt file, from the channels and schemas it kept."""
        for channel_id, channel in recovered.channels.items():
            schema = recovered.schemas.get(channel.schema_id)
            self.add(
                channel.topic,
                channel_type_name(channel, schema, self.declared),
                parse_qos(channel.metadata.get("offered_qos_profiles", "")),
                channel.metadata.get("topic_type_hash", "") or _hash_of(schema),
                recovered.counts.get(channel_id, 0),
            )


def _old_metadata(root: Path, notes: list[str]) -> Mapping[str, Any] | None:
    """The bag's ``metadata.yaml``, or None if it is missing or unreadable (noted)."""
    try:
        return read_metadata_yaml(root)
    except BagError as error:
        if (root / METADATA_FILE).exists():
            notes.append(f"old {METADATA_FILE} unusable: {error}")
        return None


def _file_names(
    root: Path, old_information: Mapping[str, Any] | None, notes: list[str]
) -> list[str]:
    """The ``.mcap`` files to look at: those the metadata lists and that exist, else all."""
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
    return names


def _declared_topics(
    old_information: Mapping[str, Any] | None, notes: list[str]
) -> dict[str, TopicMetadata]:
    try:
        return {t.name: t for t in topics_from_metadata(old_information or {})}
    except BagError as error:
        notes.append(f"old topic list unusable: {error}")
        return {}


def _keep_intact(path: Path, size: int, topics: _TopicTable) -> tuple[FileRepair, FileMetadata]:
    with BagReader(path) as bag:
        topics.add_bag(bag)
        count = bag.message_count
        meta = FileMetadata(path.name, bag.start_ns or 0, bag.duration_ns, count)
    return FileRepair(path, "intact", None, size, size, count), meta


def _repair_file(path: Path, size: int, topics: _TopicTable) -> tuple[FileRepair, FileMetadata]:
    """Move the damaged file to a backup and rebuild it in its place from the backup."""
    backup = _backup_path(path)
    os.replace(path, backup)
    recovered = _rebuild(backup, path)
    topics.add_recovered(recovered)
    start = recovered.start_ns or 0
    duration = (recovered.end_ns - recovered.start_ns) if recovered.messages else 0
    meta = FileMetadata(path.name, start, duration, recovered.messages)
    report = FileRepair(
        path,
        "repaired",
        backup,
        size,
        recovered.recovered_bytes,
        recovered.messages,
        recovered.stop_reason,
        recovered.damaged_chunks,
    )
    return report, meta


def _replace_metadata(root: Path, information: Mapping[str, Any]) -> Path | None:
    """Write ``metadata.yaml``; return the backup of the old one, if there was one."""
    backup = None
    old = root / METADATA_FILE
    if old.exists():
        backup = _backup_path(old)
        os.replace(old, backup)
    write_metadata_yaml(root, information)
    return backup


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
    notes: list[str] = []
    old_information = _old_metadata(root, notes)
    names = _file_names(root, old_information, notes)
    topics = _TopicTable(_declared_topics(old_information, notes))

    file_reports: list[FileRepair] = []
    file_meta: list[FileMetadata] = []
    any_repaired = False
    for name in names:
        path = root / name
        size = path.stat().st_size
        intact, _ = _file_is_intact(path)
        if intact:
            report, meta = _keep_intact(path, size, topics)
        else:
            report, meta = _repair_file(path, size, topics)
            any_repaired = True
        file_reports.append(report)
        file_meta.append(meta)

    information = build_metadata(
        files=file_meta,
        topics=list(topics.topics.values()),
        custom_data=(old_information or {}).get("custom_data") or {},
        ros_distro=str((old_information or {}).get("ros_distro") or "kilted"),
    )
    rewrite = any_repaired or old_information is None or _disagrees(old_information, information)
    return RepairReport(
        folder=root,
        files=file_reports,
        messages_per_topic={t.name: t.message_count for t in topics.topics.values()},
        metadata_rewritten=rewrite,
        metadata_backup=_replace_metadata(root, information) if rewrite else None,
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
