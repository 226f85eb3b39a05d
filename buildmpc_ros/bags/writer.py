"""Writing rosbag2-layout MCAP bags from serialized CDR messages, without ROS.

A bag is a folder ``<name>/`` with ``metadata.yaml`` and ``<name>_0.mcap``. The MCAP file has
the ``ros2`` profile; each topic is a channel of message encoding ``cdr`` whose schema (encoding
``ros2msg``) is the message definition, and whose metadata holds the offered QoS profiles and
the RIHS01 type hash, as rosbag2 writes them.

Memory stays flat for long recordings: messages go into the current MCAP chunk, which is
compressed and written out when it exceeds ``chunk_size_bytes``; only the small chunk indexes
are kept until :meth:`BagWriter.close` writes the summary. A recording killed before closing
loses at most the chunk in progress (call :meth:`BagWriter.flush` to bound that) and has a
``metadata.yaml`` from the start; ``buildmpc bag repair`` makes such a bag readable again.
"""

from __future__ import annotations

import operator
import os
import re
import shutil
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from buildmpc_ros import __version__
from buildmpc_ros.bags.metadata import (
    METADATA_FILE,
    SERIALIZATION_FORMAT,
    BagError,
    FileMetadata,
    TopicMetadata,
    build_metadata,
    default_qos_for_topic,
    qos_to_yaml,
    validate_qos,
    write_metadata_yaml,
)
from buildmpc_ros.bags.schema import (
    SCHEMA_ENCODING_MSG,
    message_definition,
    normalize_type_name,
    type_hash,
)

MCAP_PROFILE = "ros2"
_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
# What a bag folder holds: storage files, metadata.yaml, its temporary and the repair backups.
_BAG_FILE = re.compile(r"(\.mcap|\.yaml|\.tmp)(\.bak\d*)?$")


def _check_str_dict(name: str, data: Mapping[str, str]) -> dict[str, str]:
    if not isinstance(data, Mapping):
        raise BagError(f"{name} must be a dict of str to str, got {type(data)}")
    for key, value in data.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise BagError(f"{name} must map str to str; entry {key!r}: {type(value).__name__}")
    return dict(data)


class BagWriter:
    """Write a rosbag2 bag folder with one MCAP file.

    Parameters
    ----------
    folder : path
        The bag folder; created. It may exist only if empty, unless ``overwrite``.
    chunk_size_bytes : int
        Uncompressed size at which an MCAP chunk is closed and written, bytes.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    metadata : dict str -> str, optional
        ``custom_data`` of ``metadata.yaml``.
    overwrite : bool
        Replace an existing bag in ``folder``. Only a folder that holds nothing but bag files
        (``metadata.yaml``, ``.mcap``, backups) is replaced, never one with other contents.

    Raises
    ------
    BagError
        If the folder is not empty (and not a bag to overwrite), or an argument is invalid.
    """

    def __init__(
        self,
        folder: str | os.PathLike[str],
        *,
        chunk_size_bytes: int = 1 << 20,
        compression: str = "zstd",
        metadata: Mapping[str, str] | None = None,
        overwrite: bool = False,
    ) -> None:
        if compression not in _COMPRESSION:
            raise BagError(
                f"compression must be one of {sorted(_COMPRESSION)}, got {compression!r}"
            )
        if not isinstance(chunk_size_bytes, int) or chunk_size_bytes <= 0:
            raise BagError(f"chunk_size_bytes must be a positive int, got {chunk_size_bytes!r}")
        self.folder = Path(folder)
        self._custom_data = _check_str_dict("metadata", metadata or {})
        self._prepare_folder(overwrite)
        self.path = self.folder / f"{self.folder.name}_0.mcap"
        self._stream = self.path.open("wb")
        self._writer = Writer(
            self._stream,
            chunk_size=chunk_size_bytes,
            compression=_COMPRESSION[compression],
        )
        self._writer.start(profile=MCAP_PROFILE, library=f"buildmpc_ros {__version__}")
        self._schemas: dict[str, int] = {}
        self._hashes: dict[str, str] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, TopicMetadata] = {}
        self._sequence: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._count = 0
        self._closed = False
        self._write_metadata()

    def _prepare_folder(self, overwrite: bool) -> None:
        if self.folder.exists() and not self.folder.is_dir():
            raise BagError(f"{self.folder} exists and is not a folder")
        if self.folder.is_dir() and any(self.folder.iterdir()):
            if not overwrite:
                raise BagError(f"{self.folder} exists and is not empty (pass overwrite=True)")
            foreign = [
                p.name
                for p in self.folder.iterdir()
                if not p.is_file() or not _BAG_FILE.search(p.name)
            ]
            if foreign or not (self.folder / METADATA_FILE).exists():
                raise BagError(
                    f"{self.folder} is not a bag folder (it holds {sorted(foreign)[:5]} "
                    f"or no {METADATA_FILE}); refusing to overwrite it"
                )
            shutil.rmtree(self.folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    # -- topics and messages --------------------------------------------------------------------

    def add_topic(
        self,
        topic: str,
        type_name: str,
        offered_qos: list[dict[str, Any]] | None = None,
    ) -> None:
        """Register ``topic`` with message type ``type_name`` (``pkg/msg/Type``).

        The schema is the type's definition found on disk (see :mod:`buildmpc_ros.bags.schema`).
        ``offered_qos`` defaults to reliable/volatile/keep-last-10 (best effort, keep last 1 for
        ``/clock``). Registering a topic again with the same type does nothing.

        Raises
        ------
        BagError
            If the topic exists with another type, the type has no definition, or the QoS
            profiles are malformed.
        """
        self._check_open()
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise BagError(f"topic must be an absolute name starting with '/', got {topic!r}")
        normalized = normalize_type_name(type_name)
        if topic in self._topics:
            if self._topics[topic].type != normalized:
                raise BagError(
                    f"topic {topic} is already registered with type {self._topics[topic].type}, "
                    f"not {normalized}"
                )
            return
        profiles = default_qos_for_topic(topic) if offered_qos is None else list(offered_qos)
        validate_qos(profiles)
        if normalized not in self._schemas:
            definition = message_definition(normalized)
            self._hashes[normalized] = type_hash(normalized)
            self._schemas[normalized] = self._writer.register_schema(
                name=normalized, encoding=SCHEMA_ENCODING_MSG, data=definition.encode("utf-8")
            )
        self._channels[topic] = self._writer.register_channel(
            topic=topic,
            message_encoding=SERIALIZATION_FORMAT,
            schema_id=self._schemas[normalized],
            metadata={
                "offered_qos_profiles": qos_to_yaml(profiles),
                "topic_type_hash": self._hashes[normalized],
            },
        )
        self._topics[topic] = TopicMetadata(
            name=topic,
            type=normalized,
            offered_qos=profiles,
            type_description_hash=self._hashes[normalized],
            message_count=0,
        )
        self._sequence[topic] = 0
        self._write_metadata()

    def write(
        self,
        topic: str,
        cdr_bytes: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one serialized message.

        Parameters
        ----------
        topic : str
            A topic registered with :meth:`add_topic`.
        cdr_bytes : bytes
            The CDR serialization (with its 4-byte encapsulation header), as rclpy gives it.
        log_time_ns : int
            Receive time, ns since the epoch of the recording clock (sim time in simulation).
        publish_time_ns : int, optional
            Publish time, ns; defaults to ``log_time_ns``.
        """
        self._check_open()
        channel = self._channels.get(topic)
        if channel is None:
            raise BagError(f"topic {topic} is not registered; call add_topic first")
        if not isinstance(cdr_bytes, (bytes, bytearray, memoryview)):
            raise BagError(f"cdr_bytes must be bytes, got {type(cdr_bytes).__name__}")
        log_time_ns = self._check_time("log_time_ns", log_time_ns)
        publish_time_ns = (
            log_time_ns
            if publish_time_ns is None
            else self._check_time("publish_time_ns", publish_time_ns)
        )
        self._writer.add_message(
            channel_id=channel,
            log_time=log_time_ns,
            data=bytes(cdr_bytes),
            publish_time=publish_time_ns,
            sequence=self._sequence[topic],
        )
        self._sequence[topic] += 1
        self._topics[topic].message_count += 1
        self._count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)

    @staticmethod
    def _check_time(name: str, value: int) -> int:
        try:
            if isinstance(value, bool):
                raise TypeError
            value = operator.index(value)  # int or NumPy integer, never a float
        except TypeError:
            raise BagError(f"{name} must be an int (ns), got {type(value).__name__}") from None
        if not 0 <= value < 2**64:
            raise BagError(f"{name} must be in [0, 2**64) ns, got {value}")
        return value

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Store an MCAP metadata record ``name`` with string values (e.g. a JSON document)."""
        self._check_open()
        if not isinstance(name, str) or not name:
            raise BagError(f"metadata name must be a non-empty str, got {name!r}")
        self._writer.add_metadata(name, _check_str_dict(f"metadata record {name!r}", data))

    # -- progress, closing ----------------------------------------------------------------------

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._count

    @property
    def closed(self) -> bool:
        return self._closed

    def flush(self) -> None:
        """Write out the chunk in progress and refresh ``metadata.yaml``.

        Bounds what a hard kill can lose; each call ends a chunk, so calling it often costs
        compression ratio.
        """
        self._check_open()
        self._writer.flush()
        self._write_metadata()

    def close(self) -> None:
        """Finish the MCAP file (summary and indexes) and write the final ``metadata.yaml``.

        Calling it again does nothing.
        """
        if self._closed:
            return
        self._closed = True
        try:
            information = self._information()
            # rosbag2's MCAP storage keeps a copy of metadata.yaml in the file itself.
            self._writer.add_metadata(
                "rosbag2",
                {"serialized_metadata": yaml.safe_dump(information, sort_keys=False)},
            )
            self._writer.finish()
        finally:
            self._stream.close()
        write_metadata_yaml(self.folder, self._information())

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.folder} is closed")

    def _information(self) -> dict[str, Any]:
        start = self._start_ns or 0
        duration = (self._end_ns - self._start_ns) if self._count else 0
        files = [FileMetadata(self.path.name, start, duration, self._count)]
        return build_metadata(
            files=files, topics=list(self._topics.values()), custom_data=self._custom_data
        )

    def _write_metadata(self) -> None:
        write_metadata_yaml(self.folder, self._information())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        # Finishing the file keeps what was recorded readable, whatever stopped the recording.
        self.close()
