"""Message definitions for bags: finding ``.msg`` files, the ``ros2msg`` schema text, type hashes.

rosbag2 stores with each MCAP channel a schema of encoding ``ros2msg``: the ``.msg`` text of the
type followed, for each type it depends on (depth first, each once), by a line of 80 ``=``
characters, a line ``MSG: pkg/Type`` and that type's ``.msg`` text. Readers rebuild the types
from this text, so a bag is readable without the message packages installed.

Definitions are looked up at run time, in order, in ``<prefix>/share/<pkg>/msg/<Type>.msg`` for
each prefix of ``AMENT_PREFIX_PATH`` and then ``sys.prefix``; for this project's own package the
repository's ``msg/`` folder is the last resort (a source checkout that was not built).

The RIHS01 type hash (``type_description_hash`` in ``metadata.yaml``) is computed by rosbags
from the parsed definition, as ROS 2 computes it from the type description.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterable, Mapping
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import (
    Stores,
    TypesysError,
    get_types_from_idl,
    get_types_from_msg,
    get_typestore,
)
from rosbags.typesys.store import Typestore

import buildmpc_ros
from buildmpc_ros.bags.metadata import BagError

SEPARATOR = "=" * 80
SCHEMA_ENCODING_MSG = "ros2msg"
SCHEMA_ENCODING_IDL = "ros2idl"
PROJECT_PACKAGE = "buildmpc_ros"

PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)

_TYPE_NAME = re.compile(r"([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)")


def normalize_type_name(type_name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/msg/Type`` or ``pkg/Type``.

    Raises
    ------
    BagError
        If the name has neither form.
    """
    match = _TYPE_NAME.fullmatch(type_name.strip())
    if not match:
        raise BagError(f"message type {type_name!r} is not of the form pkg/msg/Type")
    return f"{match.group(1)}/msg/{match.group(2)}"


def short_type_name(type_name: str) -> str:
    """Return ``pkg/Type`` (the name used after ``MSG:`` in a schema) for a type name."""
    package, _, name = normalize_type_name(type_name).split("/")
    return f"{package}/{name}"


def msg_search_prefixes() -> list[Path]:
    """Return the install prefixes searched for ``share/<pkg>/msg``, in search order."""
    prefixes: list[Path] = []
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry and Path(entry) not in prefixes:
            prefixes.append(Path(entry))
    if Path(sys.prefix) not in prefixes:
        prefixes.append(Path(sys.prefix))
    return prefixes


def _repository_msg_dir() -> Path:
    return Path(buildmpc_ros.__file__).resolve().parent.parent / "msg"


@lru_cache(maxsize=256)
def _find_msg_file(type_name: str, prefixes: tuple[Path, ...]) -> Path | None:
    package, _, name = type_name.split("/")
    for prefix in prefixes:
        candidate = prefix / "share" / package / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    if package == PROJECT_PACKAGE:
        candidate = _repository_msg_dir() / f"{name}.msg"
        if candidate.is_file():
            return candidate
    return None


def find_msg_file(type_name: str) -> Path:
    """Return the ``.msg`` file that defines ``type_name``.

    Raises
    ------
    BagError
        If no searched prefix holds the definition.
    """
    normalized = normalize_type_name(type_name)
    prefixes = tuple(msg_search_prefixes())
    found = _find_msg_file(normalized, prefixes)
    if found is None:
        package, _, name = normalized.split("/")
        raise BagError(
            f"no definition of message type {normalized}: share/{package}/msg/{name}.msg not "
            f"found under AMENT_PREFIX_PATH or {sys.prefix}"
        )
    return found


def msg_text(type_name: str) -> str:
    """Return the text of the ``.msg`` file of ``type_name``."""
    return find_msg_file(type_name).read_text(encoding="utf-8")


def _field_types(text: str, package: str) -> list[str]:
    """Return the non-primitive field types of a ``.msg`` text, normalized, in order."""
    found: list[str] = []
    for line in text.splitlines():
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        token = tokens[0]
        # Constants have the form "type NAME=value"; their type is always primitive.
        base = re.sub(r"\[[^\]]*\]$", "", token).split("<=")[0]
        if base in PRIMITIVE_TYPES:
            continue
        name = base if "/" in base else f"{package}/{base}"
        normalized = normalize_type_name(name)
        if normalized not in found:
            found.append(normalized)
    return found


def dependencies(type_name: str) -> list[str]:
    """Return every type ``type_name`` depends on, depth first, each once (``pkg/msg/Type``)."""
    root = normalize_type_name(type_name)
    ordered: list[str] = []

    def visit(name: str) -> None:
        package = name.split("/")[0]
        for child in _field_types(msg_text(name), package):
            if child != root and child not in ordered:
                ordered.append(child)
                visit(child)

    visit(root)
    return ordered


def message_definition(type_name: str) -> str:
    """Return the ``ros2msg`` schema text of ``type_name`` (the rosbag2 concatenation)."""
    parts = [msg_text(type_name).rstrip("\n")]
    for dependency in dependencies(type_name):
        parts.append(f"{SEPARATOR}\nMSG: {short_type_name(dependency)}\n")
        parts[-1] += msg_text(dependency).rstrip("\n")
    return "\n".join(parts) + "\n"


def typestore_for(type_names: Iterable[str]) -> Typestore:
    """Return a rosbags typestore with ``type_names`` and their dependencies, from ``.msg`` files.

    Raises
    ------
    BagError
        If a definition is missing or does not parse.
    """
    definitions = {}
    for type_name in type_names:
        definitions[normalize_type_name(type_name)] = (
            SCHEMA_ENCODING_MSG,
            message_definition(type_name),
        )
    return typestore_from_definitions(definitions)


def typestore_from_definitions(definitions: Mapping[str, tuple[str, str]]) -> Typestore:
    """Return a rosbags typestore built from schema texts.

    Parameters
    ----------
    definitions : dict type name -> (encoding, text)
        Encoding ``"ros2msg"`` (the rosbag2 concatenation) or ``"ros2idl"``/``"omgidl"``.

    Raises
    ------
    BagError
        If a definition is empty, of an unknown encoding, or does not parse.
    """
    types: dict = {}
    for type_name, (encoding, text) in definitions.items():
        if not text.strip():
            raise BagError(f"no definition of message type {type_name} (empty schema)")
        try:
            if encoding == SCHEMA_ENCODING_MSG:
                types.update(get_types_from_msg(text, normalize_type_name(type_name)))
            elif encoding in (SCHEMA_ENCODING_IDL, "omgidl"):
                prefix = f"{SEPARATOR}\nIDL: "
                if text.startswith(prefix):
                    for section in text.split(SEPARATOR + "\n")[1:]:
                        types.update(get_types_from_idl(section.split("\n", 1)[1]))
                else:
                    types.update(get_types_from_idl(text))
            else:
                raise BagError(
                    f"schema encoding {encoding!r} of message type {type_name} is not supported"
                )
        except (TypesysError, IndexError) as error:
            raise BagError(
                f"definition of message type {type_name} does not parse: {error}"
            ) from None
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(types)
    except TypesysError as error:
        raise BagError(f"message definitions conflict: {error}") from None
    return store


def type_hash(type_name: str) -> str:
    """Return the RIHS01 type description hash of ``type_name`` (``RIHS01_<sha256 hex>``)."""
    normalized = normalize_type_name(type_name)
    return typestore_for([normalized]).hash_rihs01(normalized)
