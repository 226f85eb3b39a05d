"""Typed, range-checked parameters read from nested dicts (ROS 2 parameter files).

Validation errors name the parameter path and the allowed range, e.g.
``rooms.bedroom_1.design_mass_flow_kg_s must be > 0, got -0.1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

_REQUIRED = object()


@dataclass(frozen=True)
class _Spec:
    """How one scalar parameter is read and checked."""

    kind: type  # float, int, str or bool
    low: float | None = None
    high: float | None = None
    low_open: bool = False  # True: value must be > low (else >= low)
    high_open: bool = False
    default: Any = _REQUIRED
    choices: tuple[str, ...] | None = None


def _describe(spec: _Spec) -> str:
    parts = []
    if spec.low is not None:
        parts.append(f"{'>' if spec.low_open else '>='} {spec.low:g}")
    if spec.high is not None:
        parts.append(f"{'<' if spec.high_open else '<='} {spec.high:g}")
    return " and ".join(parts)


def _check(path: str, value: Any, spec: _Spec) -> Any:
    """Convert and range-check ``value``; raise ValueError naming ``path``."""
    if spec.kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{path} must be a bool, got {value!r}")
        return value
    if spec.kind is str:
        if not isinstance(value, str):
            raise ValueError(f"{path} must be a string, got {value!r}")
        if spec.choices is not None and value not in spec.choices:
            raise ValueError(f"{path} must be one of {list(spec.choices)}, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{path} must be a number, got {value!r}")
    if spec.kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"{path} must be an integer, got {value!r}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{path} must be finite, got {value!r}")
    too_low = spec.low is not None and (value <= spec.low if spec.low_open else value < spec.low)
    too_high = spec.high is not None and (
        value >= spec.high if spec.high_open else value > spec.high
    )
    if too_low or too_high:
        raise ValueError(f"{path} must be {_describe(spec)}, got {value!r}")
    return value


def _read_fields(path: str, data: Any, specs: dict[str, _Spec], nested: tuple[str, ...] = ()):
    """Read the scalar fields ``specs`` of mapping ``data``; ``nested`` keys are left alone."""
    if not isinstance(data, dict):
        raise ValueError(f"{path or 'building'} must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - set(specs) - set(nested))
    if unknown:
        where = f"{path}." if path else ""
        raise ValueError(f"unknown parameter {where}{unknown[0]} (allowed: {sorted(specs)})")
    out = {}
    for key, spec in specs.items():
        full = f"{path}.{key}" if path else key
        if key not in data:
            if spec.default is _REQUIRED:
                raise ValueError(f"missing parameter {full}")
            out[key] = spec.default
            continue
        out[key] = _check(full, data[key], spec)
    return out


def _validate_fields(obj: Any, path: str, specs: dict[str, _Spec]) -> None:
    """Check the spec'd fields of a constructed object (direct construction, not from a dict)."""
    for key, spec in specs.items():
        value = _check(f"{path}.{key}" if path else key, getattr(obj, key), spec)
        object.__setattr__(obj, key, value)


def _positive(default: Any = _REQUIRED) -> _Spec:
    return _Spec(float, 0.0, low_open=True, default=default)


def _non_negative(default: Any = _REQUIRED) -> _Spec:
    return _Spec(float, 0.0, default=default)


def _fraction(default: Any = _REQUIRED) -> _Spec:
    return _Spec(float, 0.0, 1.0, default=default)


def _hour(default: Any = _REQUIRED) -> _Spec:
    return _Spec(float, 0.0, 24.0, default=default)


def _numbers(path: str, value: Any, spec: _Spec) -> tuple[float, ...]:
    """A non-empty list of numbers, each checked by ``spec``."""
    if isinstance(value, str) or not isinstance(value, list | tuple) or not value:
        raise ValueError(f"{path} must be a non-empty list of numbers, got {value!r}")
    return tuple(_check(f"{path}[{i}]", v, spec) for i, v in enumerate(value))
