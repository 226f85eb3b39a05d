"""Helpers the tools share: artefact digests, JSON cleaning, worker threads, tables.

Each exists once here; a tool that needs one imports it from this module.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def digest(payload: Any, length: int = 12) -> str:
    """A short, stable SHA-256 digest of ``payload`` as canonical JSON (sorted keys; values
    JSON does not know are written with ``str``): the key of a cached artefact."""
    text = json.dumps(jsonable(payload), sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:length]


@functools.cache
def code_digest(length: int = 12) -> str:
    """A short SHA-256 digest of this package's Python source (every ``.py`` file under
    ``buildmpc_ros``, by relative path and bytes): the part of a stored result's key that says
    which code computed it, so that ``--resume`` never hands back a result of other code."""
    package = Path(__file__).resolve().parents[1]
    hasher = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        hasher.update(path.relative_to(package).as_posix().encode("utf-8"))
        hasher.update(path.read_bytes())
    return hasher.hexdigest()[:length]


def data_digest(value: Any, length: int = 12) -> str:
    """A short SHA-256 digest of a data set's content: of every array's dtype, shape and bytes
    (a dataclass through its fields, in order; other values as canonical JSON). The part of a
    unit's key that says which data it ran on, without writing the arrays out as text."""
    hasher = hashlib.sha256()

    def feed(item: Any) -> None:
        if dataclasses.is_dataclass(item) and not isinstance(item, type):
            for spec in dataclasses.fields(item):
                hasher.update(spec.name.encode("utf-8"))
                feed(getattr(item, spec.name))
        elif isinstance(item, np.ndarray):
            hasher.update(f"{item.dtype.str}{item.shape}".encode())
            hasher.update(np.ascontiguousarray(item).tobytes())
        else:
            hasher.update(json.dumps(jsonable(item), sort_keys=True, default=str).encode())

    feed(value)
    return hasher.hexdigest()[:length]


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON types: NumPy scalars and arrays as Python numbers and lists,
    paths as strings, dataclasses through their ``to_json()`` (or their fields), and NaN or
    infinities as ``None``, since JSON has neither."""
    if hasattr(value, "to_json") and callable(value.to_json):
        return jsonable(value.to_json())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: Path | str, payload: Any, indent: int = 1) -> Path:
    """Write ``jsonable(payload)`` to ``path`` (strict JSON: no NaN) and return the path."""
    path = Path(path)
    path.write_text(json.dumps(jsonable(payload), indent=indent, allow_nan=False) + "\n")
    return path


@contextmanager
def torch_threads(count: int = 1, needed: bool = True) -> Iterator[None]:
    """Run the block with ``count`` torch intra-op threads (then restore the setting).

    One thread makes torch's reductions the same in every process, so ``--jobs 1`` and
    ``--jobs N`` give the same numbers. With ``needed=False`` torch is not even imported.
    """
    if not needed:
        yield
        return
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def limit_worker_threads(uses_torch: bool = False, threads: int = 1) -> None:
    """Worker-process set-up: ``threads`` BLAS threads, and as many torch threads if the work
    uses torch (1, the default, gives the same numbers in every process)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=threads)
    if uses_torch:
        import torch

        torch.set_num_threads(threads)


def is_tty() -> bool:
    """Whether stderr is a terminal (progress bars are drawn only there)."""
    return sys.stderr.isatty()


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown pipe table with aligned columns; ``None`` and NaN cells print as "–"."""
    cells = [[format_cell(v) for v in row] for row in rows]
    widths = [len(h) for h in headers]
    for row in cells:
        widths = [max(w, len(c)) for w, c in zip(widths, row, strict=True)]

    def line(values: Sequence[str]) -> str:
        return "| " + " | ".join(v.ljust(w) for v, w in zip(values, widths, strict=True)) + " |"

    return "\n".join(
        [line(headers), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
        + [line(r) for r in cells]
    )


def format_cell(value: Any) -> str:
    """One table cell: numbers with as many digits as their size needs."""
    if value is None:
        return "–"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        return format_number(value)
    return str(value)


def format_number(value: float) -> str:
    magnitude = abs(value)
    if magnitude == 0:
        return "0"
    if magnitude >= 1e5:
        return f"{value:,.0f}"
    if magnitude >= 100 or value == round(value):
        return f"{value:.0f}"
    if magnitude >= 1:
        return f"{value:.2f}"
    if magnitude >= 1e-3:
        return f"{value:.3g}"
    return f"{value:.1e}"


__all__ = [
    "data_digest",
    "digest",
    "format_cell",
    "format_number",
    "is_tty",
    "jsonable",
    "limit_worker_threads",
    "markdown_table",
    "torch_threads",
    "write_json",
]
