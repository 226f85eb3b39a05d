"""Reading rosbag2-layout MCAP bags without ROS: topics, raw CDR messages, decoded messages.

:class:`BagReader` opens a bag folder (``metadata.yaml`` and its ``.mcap`` files) or a single
``.mcap`` file, written by :class:`~buildmpc_ros.bags.writer.BagWriter`, by rosbag2 or by
rosbags. Messages are decoded with the definitions stored in the bag (a rosbags typestore built
from the channels' schemas), so neither ROS nor the message packages are needed, and a bag
stays readable after its message definitions change.

The reader only reads: files are opened read-only and nothing in the folder is touched. Every
problem with the input raises :class:`BagError` (a ``ValueError``) with a one-line message.
"""

from __future__ import annotations

import heapq
import os
import struct
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from types import TracebackType
from typing import Any, BinaryIO

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.records import Channel, Footer, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.summary import Summary
from rosbags.rosbag2 import ReaderError as RosbagsReaderError
from rosbags.rosbag2.storage_mcap import McapReader as RosbagsMcapReader
from rosbags.serde import SerdeError

from buildmpc_ros.bags.metadata import (
    METADATA_FILE,
    BagError,
    TopicMetadata,
    parse_qos,
    read_metadata_yaml,
    topics_from_metadata,
)
from buildmpc_ros.bags.schema import normalize_type_name, typestore_from_definitions

__all__ = ["BagError", "BagReader", "TopicInfo"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, record length, summary start, summary offset, crc
_FOOTER_OPCODE = 0x02


def channel_type_name(
    channel: Channel, schema: Schema | None, declared: Mapping[str, TopicMetadata]
) -> str:
    """The message type of an MCAP channel: its schema's name, else the type ``metadata.yaml``
    declares for its topic (``declared``, by topic name), else ""."""
    if schema is not None and schema.name:
        return normalize_type_name(schema.name)
    if channel.topic in declared:
        return declared[channel.topic].type
    return ""


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    Attributes
    ----------
    name : str
    type : str
        Message type ``pkg/msg/Type`` ("" if the bag does not say).
    count : int
        Messages on the topic.
    offered_qos : list of dict
        Offered QoS profiles as recorded (rosbag2 version-9 layout).
    type_description_hash : str
        RIHS01 hash as recorded ("" if none).
    """

    name: str
    type: str
    count: int
    offered_qos: list[dict[str, Any]] = field(default_factory=list, compare=False)
    type_description_hash: str = ""


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


# What mcap and its decompressors raise on damaged data (zstandard.ZstdError is an Exception
# subclass of its own, hence the catch-all in the callers restricted by this check).
_DAMAGE_ERRORS = (McapError, ValueError, KeyError, IndexError, EOFError, OSError, struct.error)


def _is_mcap_error(error: BaseException) -> bool:
    return isinstance(error, _DAMAGE_ERRORS) or type(error).__name__ == "ZstdError"


class _McapFile:
    """One open MCAP file: its summary (or a scan of it) and message access."""

    def __init__(self, path: Path, repair_hint: str) -> None:
        self.path = path
        self._hint = repair_hint
        self._fast: Any = None  # None: not tried yet, False: not usable
        try:
            self._stream: BinaryIO = path.open("rb")
        except OSError as error:
            raise BagError(f"cannot open {path}: {error.strerror}") from None
        try:
            self._load()
        except BaseException:
            self._stream.close()
            raise

    def close(self) -> None:
        if self._fast not in (None, False):
            self._fast.close()
        self._fast = False
        self._stream.close()

    def _damaged(self, why: str) -> BagError:
        return BagError(f"{self.path}: {why}; {self._hint}")

    def _load(self) -> None:
        size = self.path.stat().st_size
        head = self._stream.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            raise BagError(f"{self.path}: not an MCAP file (bad magic)")
        if size < 2 * len(MCAP_MAGIC) + _FOOTER_SIZE:
            raise self._damaged("truncated MCAP file (no footer)")
        self._stream.seek(size - _FOOTER_SIZE - len(MCAP_MAGIC))
        tail = self._stream.read(_FOOTER_SIZE + len(MCAP_MAGIC))
        if (
            tail[-len(MCAP_MAGIC) :] != MCAP_MAGIC
            or tail[0] != _FOOTER_OPCODE
            or int.from_bytes(tail[1:9], "little") != _FOOTER_SIZE - 9
        ):
            raise self._damaged("truncated or corrupted MCAP file (no valid footer)")
        self._stream.seek(0)
        try:
            self._reader = SeekingReader(self._stream)
            header = self._reader.get_header()
            summary = self._reader.get_summary()
        except Exception as error:
            if not _is_mcap_error(error):
                raise
            raise self._damaged(f"corrupted MCAP summary ({_first_line(error)})") from None
        self.profile = header.profile
        # A summary without channels cannot resolve the chunks' messages: read linearly then.
        self.indexed = bool(summary is not None and summary.chunk_indexes and summary.channels)
        if summary is None or (summary.chunk_indexes and not summary.channels):
            summary = self._scan()
        self.summary: Summary = summary
        self.schemas: dict[int, Schema] = dict(summary.schemas)
        self.channels: dict[int, Channel] = dict(summary.channels)
        if summary.statistics is not None:
            self.counts = dict(summary.statistics.channel_message_counts)
            self.start_ns = summary.statistics.message_start_time
            self.end_ns = summary.statistics.message_end_time
            self.message_count = summary.statistics.message_count
        else:
            self._count_messages()
        self.compressions = sorted({c.compression or "none" for c in summary.chunk_indexes})

    def _scan(self) -> Summary:
        """Build a summary by reading the whole file (files written without one)."""
        summary = Summary()
        self._stream.seek(0)
        try:
            for record in StreamReader(self._stream).records:
                if isinstance(record, Schema):
                    summary.schemas[record.id] = record
                elif isinstance(record, Channel):
                    summary.channels[record.id] = record
                elif isinstance(record, Footer):
                    break
        except Exception as error:
            if not _is_mcap_error(error):
                raise
            raise self._damaged(f"corrupted MCAP data ({_first_line(error)})") from None
        return summary

    def _count_messages(self) -> None:
        counts: dict[int, int] = {}
        start, end, total = None, None, 0
        for _, channel, message in self._iter(None, None, None, log_time_order=False):
            counts[channel.id] = counts.get(channel.id, 0) + 1
            start = message.log_time if start is None else min(start, message.log_time)
            end = message.log_time if end is None else max(end, message.log_time)
            total += 1
        self.counts, self.message_count = counts, total
        self.start_ns, self.end_ns = start or 0, end or 0

    def _iter(
        self,
        topics: Sequence[str] | None,
        start_ns: int | None,
        end_ns: int | None,
        *,
        log_time_order: bool = True,
    ) -> Iterator[tuple[Schema | None, Channel, Any]]:
        try:
            if self.indexed:
                self._stream.seek(0)
                yield from self._reader.iter_messages(
                    topics,
                    log_time_order=log_time_order,
                    starting_at=start_ns,
                    ending_before=end_ns,
                )
            else:
                # Linear read in file order; MCAP writers append in time order in practice.
                self._stream.seek(0)
                yield from NonSeekingReader(self._stream).iter_messages(
                    topics, log_time_order=False, starting_at=start_ns, ending_before=end_ns
                )
        except Exception as error:
            if not _is_mcap_error(error):
                raise
            raise self._damaged(f"corrupted MCAP data ({_first_line(error)})") from None

    def messages(
        self, topics: Sequence[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[int, str, bytes]]:
        fast = self._fast_reader()
        if fast is None:
            for _, channel, message in self._iter(topics, start_ns, end_ns):
                yield message.log_time, channel.topic, message.data
            return
        wanted = [c for c in fast.connections if topics is None or c.topic in topics]
        if not wanted:
            return
        try:
            for connection, log_time, data in fast.messages(wanted, start_ns, end_ns):
                yield log_time, connection.topic, data
        except Exception as error:
            if not (_is_mcap_error(error) or isinstance(error, RosbagsReaderError)):
                raise
            raise self._damaged(f"corrupted MCAP data ({_first_line(error)})") from None

    def _fast_reader(self) -> Any:
        """rosbags' MCAP storage reader, for indexed ``ros2``-profile files, else None.

        It picks the wanted channels' messages out of each chunk with ``struct`` instead of
        building a record object for every message, which makes reading a few topics of a long
        recording an order of magnitude faster than mcap's reader.
        """
        if self._fast is False:
            return None
        if self._fast is None:
            self._fast = False
            if self.indexed and self.profile == "ros2":
                reader = RosbagsMcapReader(self.path)
                try:
                    reader.open()
                except Exception as error:
                    if not (_is_mcap_error(error) or isinstance(error, RosbagsReaderError)):
                        raise
                    return None
                self._fast = reader
        return self._fast or None

    def metadata_records(self) -> list[Metadata]:
        try:
            if self.summary.metadata_indexes:
                self._stream.seek(0)
                return list(self._reader.iter_metadata())
            statistics = self.summary.statistics
            if statistics is not None and statistics.metadata_count == 0:
                return []
            # No index: scan, leaving chunks compressed since metadata lives outside them.
            self._stream.seek(0)
            records = StreamReader(self._stream, emit_chunks=True).records
            return [r for r in records if isinstance(r, Metadata)]
        except Exception as error:
            if not _is_mcap_error(error):
                raise
            raise self._damaged(f"corrupted MCAP metadata ({_first_line(error)})") from None


class BagReader:
    """Read a rosbag2 MCAP bag folder or a single ``.mcap`` file.

    Parameters
    ----------
    path : path
        A bag folder with ``metadata.yaml``, or one ``.mcap`` file.

    Raises
    ------
    BagError
        If the path is missing, a folder has no ``metadata.yaml`` or no ``.mcap`` file, a file
        is truncated (a killed recording: run ``buildmpc bag repair``) or corrupted.

    Examples
    --------
    >>> with BagReader("run_1") as bag:                                    # doctest: +SKIP
    ...     for topic, t_ns, msg in bag.decoded(["/rooms/state"]):
    ...         print(t_ns, msg.temperature_c)
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.information: dict[str, Any] | None = None
        if not self.path.exists():
            raise BagError(f"bag not found: {self.path}")
        if self.path.is_dir():
            self.folder = self.path
            if not (self.path / METADATA_FILE).is_file():
                mcaps = sorted(p.name for p in self.path.glob("*.mcap"))
                extra = (
                    f" (it has {mcaps}: run `buildmpc bag repair` to rebuild it)" if mcaps else ""
                )
                raise BagError(f"{self.path}: no {METADATA_FILE}, not a bag folder{extra}")
            self.information = read_metadata_yaml(self.path)
            names = [PurePath(str(p)).name for p in self.information["relative_file_paths"]]
            if not names:
                raise BagError(f"{self.path}: {METADATA_FILE} lists no .mcap file")
            self.files = [self.path / name for name in names]
            missing = [p.name for p in self.files if not p.is_file()]
            if missing:
                raise BagError(f"{self.path}: missing .mcap file(s) {missing}")
            if not all(p.suffix == ".mcap" for p in self.files):
                raise BagError(f"{self.path}: storage files {names} are not .mcap files")
        else:
            if self.path.suffix != ".mcap":
                raise BagError(f"{self.path}: not a bag folder or .mcap file")
            self.folder = self.path.parent
            self.files = [self.path]
        hint = f"run `buildmpc bag repair {self.folder}`"
        self._files: list[_McapFile] = []
        try:
            for file in self.files:
                self._files.append(_McapFile(file, hint))
        except BaseException:
            self.close()
            raise
        self._typestore: Any = None
        self._topics = self._collect_topics()

    # -- description ----------------------------------------------------------------------------

    def _collect_topics(self) -> dict[str, TopicInfo]:
        declared = (
            {t.name: t for t in topics_from_metadata(self.information)}
            if self.information is not None
            else {}
        )
        found: dict[str, TopicInfo] = {}
        for file in self._files:
            for channel_id, channel in file.channels.items():
                type_name = channel_type_name(
                    channel, file.schemas.get(channel.schema_id), declared
                )
                meta = declared.get(channel.topic)
                qos = (
                    meta.offered_qos
                    if meta and meta.offered_qos
                    else parse_qos(channel.metadata.get("offered_qos_profiles", ""))
                )
                digest = (meta.type_description_hash if meta else "") or channel.metadata.get(
                    "topic_type_hash", ""
                )
                count = file.counts.get(channel_id, 0)
                previous = found.get(channel.topic)
                if previous is not None:
                    if previous.type != type_name:
                        raise BagError(
                            f"{self.path}: topic {channel.topic} has two types, "
                            f"{previous.type} and {type_name}"
                        )
                    count += previous.count
                found[channel.topic] = TopicInfo(channel.topic, type_name, count, qos, digest)
        return dict(sorted(found.items()))

    def topics(self) -> list[TopicInfo]:
        """Return the bag's topics, sorted by name."""
        return list(self._topics.values())

    def topic_names(self) -> list[str]:
        return list(self._topics)

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self._files)

    @property
    def start_ns(self) -> int | None:
        """Log time of the first message, ns (None for an empty bag)."""
        starts = [f.start_ns for f in self._files if f.message_count]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        """Log time of the last message, ns (None for an empty bag)."""
        ends = [f.end_ns for f in self._files if f.message_count]
        return max(ends) if ends else None

    @property
    def duration_ns(self) -> int:
        """Last minus first log time, ns (0 for an empty bag)."""
        return 0 if self.start_ns is None else self.end_ns - self.start_ns

    def time_range(self) -> tuple[int, int] | None:
        """``(first, last)`` log time, ns, or None for an empty bag."""
        return None if self.start_ns is None else (self.start_ns, self.end_ns)

    @property
    def size_bytes(self) -> int:
        return sum(p.stat().st_size for p in self.files)

    @property
    def compression(self) -> list[str]:
        """Chunk compressions found in the files (``"zstd"``, ``"lz4"``, ``"none"``)."""
        return sorted({c for f in self._files for c in f.compressions})

    @property
    def custom_data(self) -> dict[str, str]:
        """``custom_data`` of ``metadata.yaml`` (empty for a bare ``.mcap``)."""
        custom = (self.information or {}).get("custom_data") or {}
        return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}

    @property
    def ros_distro(self) -> str:
        return str((self.information or {}).get("ros_distro") or "")

    def metadata_records(self) -> list[tuple[str, dict[str, str]]]:
        """Return the MCAP metadata records ``(name, {key: value})`` of all files, in order."""
        return [(r.name, dict(r.metadata)) for f in self._files for r in f.metadata_records()]

    def metadata_record(self, name: str) -> dict[str, str] | None:
        """Return the last MCAP metadata record called ``name``, or None."""
        found = None
        for record_name, data in self.metadata_records():
            if record_name == name:
                found = data
        return found

    # -- messages -------------------------------------------------------------------------------

    def select_topics(self, topics: Iterable[str] | str | None) -> list[str] | None:
        """Return the bag's topics among ``topics`` (None: all, returned as None).

        Raises
        ------
        BagError
            If ``topics`` matches no topic of the bag; the message lists the bag's topics.
        """
        if topics is None:
            return None
        wanted = [topics] if isinstance(topics, str) else list(topics)
        selected = [t for t in wanted if t in self._topics]
        if not selected:
            raise BagError(
                f"{self.path}: no topic matches {wanted}; the bag has {list(self._topics)}"
            )
        return selected

    def messages(
        self,
        topics: Iterable[str] | str | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield ``(topic, type_name, log_time_ns, cdr_bytes)`` in log-time order.

        Parameters
        ----------
        topics : str or list of str, optional
            Only these topics (all if None). Names absent from the bag are ignored, but a
            filter that matches no topic raises :class:`BagError` naming the bag's topics.
        start_ns, end_ns : int, optional
            Half-open log-time window ``[start_ns, end_ns)``, ns.
        """
        selected = self.select_topics(topics)
        sources = [f.messages(selected, start_ns, end_ns) for f in self._files]
        stream = sources[0] if len(sources) == 1 else heapq.merge(*sources, key=lambda m: m[0])
        for log_time, topic, data in stream:
            yield topic, self._topics[topic].type, log_time, data

    def typestore(self, topics: Iterable[str] | None = None) -> Any:
        """Return a rosbags typestore of the definitions stored in the bag.

        Raises
        ------
        BagError
            If a (selected) topic's type has no definition in the bag.
        """
        wanted = set(self._topics) if topics is None else set(topics)
        definitions: dict[str, tuple[str, str]] = {}
        for file in self._files:
            for channel in file.channels.values():
                if channel.topic not in wanted:
                    continue
                schema = file.schemas.get(channel.schema_id)
                type_name = self._topics[channel.topic].type or "(unknown type)"
                if schema is None or not schema.data.strip():
                    raise BagError(
                        f"{self.path}: topic {channel.topic}: no definition of message type "
                        f"{type_name} in the bag"
                    )
                text = schema.data.decode("utf-8", errors="replace")
                definitions[normalize_type_name(schema.name)] = (schema.encoding, text)
        return typestore_from_definitions(definitions)

    def decoded(
        self,
        topics: Iterable[str] | str | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(topic, log_time_ns, msg)`` with messages decoded by the bag's definitions.

        Messages are rosbags dataclasses: fields by name, numeric arrays as NumPy arrays,
        ``builtin_interfaces/Time`` as objects with ``sec`` and ``nanosec``. Same filters as
        :meth:`messages`.
        """
        selected = self.select_topics(topics)
        store = self.typestore(selected)
        for topic, type_name, log_time, data in self.messages(selected, start_ns, end_ns):
            try:
                msg = store.deserialize_cdr(data, type_name)
            except (SerdeError, ValueError, IndexError, KeyError) as error:
                raise BagError(
                    f"{self.path}: message on {topic} at {log_time} ns does not decode as "
                    f"{type_name} ({_first_line(error)})"
                ) from None
            yield topic, log_time, msg

    # -- lifetime -------------------------------------------------------------------------------

    def close(self) -> None:
        for file in getattr(self, "_files", []):
            file.close()
        self._files = []

    def __enter__(self) -> BagReader:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
