"""The training set of model identification, extracted from bags and aligned on the control step.

Row ``k`` of the :class:`~buildmpc_ros.core.types.Dataset` is the control sample instant
``t_k``, the ``header.stamp`` of the k-th ``/rooms/state`` message (one per control step; a
missing message leaves a gap in ``time_s``, which feature builders respect). With Δt the
control step:

- ``temperature_c[k]``: ``RoomStates.temperature_c`` (the mean over ``[t_k - Δt, t_k]``);
- ``ambient_c[k]``, ``ghi_w_m2[k]``: mean of the ``/plant/weather`` observations stamped in
  ``(t_k - Δt, t_k]``; where there is none, the first sample of the ``/weather/forecast``
  whose ``start`` is ``t_k - Δt`` (the forecast issued at ``t_{k-1}``, whose first period is
  the step ending at ``t_k``);
- ``energy_j[k]``, ``duty[k]``, ``supply_c[k]``, ``mode[k]``: the ``/rooms/energy`` message
  whose ``period_start`` is ``t_k`` (it covers ``[t_k, t_k + Δt)``): ``energy_j``,
  ``valve_duty``, ``supply_temperature_c``, ``mode``.

Missing pieces are NaN: a room absent from a message, no weather in the window, no energy
message for the step, or an energy message with ``valid`` false (its energy, duty and supply
are NaN). ``mode`` is an integer and is ``MODE_OFF`` where no energy message exists.
Instants are matched within ``match_tolerance_s`` (stamps in simulation are exact).

The building's neighbours and site come from the bag's MCAP metadata record ``buildmpc``: key
``building`` holds a JSON document with ``neighbours`` (room -> list of rooms),
``latitude_deg``, ``longitude_deg`` and ``altitude_m``; the ``building`` argument overrides it.

Dataset files
-------------
:func:`save_dataset_csv` writes one CSV: a first line ``# buildmpc-dataset <JSON>`` holding
the format version, room names, step, neighbours and site, then a header line and one row per
instant with columns ``time_s, ambient_c, ghi_w_m2, supply_c, mode``, then
``temperature_c[<room>]``, ``energy_j[<room>]``, ``duty[<room>]`` for each room. Floats are
written with ``repr`` so that :func:`load_dataset_csv` gives back the same numbers.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from buildmpc_ros.bags.metadata import BagError
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.bags.topics import ROOM_ENERGY, ROOM_STATES, WEATHER_FORECAST, WEATHER_OBSERVATION
from buildmpc_ros.core.types import MODE_OFF, Dataset

BUILDING_RECORD = "buildmpc"
BUILDING_KEY = "building"
DATASET_MAGIC = "# buildmpc-dataset "
DATASET_FORMAT_VERSION = 1

_NS = 1_000_000_000


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * _NS + int(stamp.nanosec)


@dataclass
class _Streams:
    """The messages a data set is built from, as flat lists (one entry per message)."""

    state_ns: list[int] = field(default_factory=list)
    state_period_s: list[float] = field(default_factory=list)
    state_rooms: list[list[str]] = field(default_factory=list)
    state_temperature: list[np.ndarray] = field(default_factory=list)
    weather_ns: list[int] = field(default_factory=list)
    weather_ambient: list[float] = field(default_factory=list)
    weather_ghi: list[float] = field(default_factory=list)
    forecast_start_ns: list[int] = field(default_factory=list)
    forecast_issue_ns: list[int] = field(default_factory=list)
    forecast_ambient: list[float] = field(default_factory=list)
    forecast_ghi: list[float] = field(default_factory=list)
    energy_start_ns: list[int] = field(default_factory=list)
    energy_rooms: list[list[str]] = field(default_factory=list)
    energy_j: list[np.ndarray] = field(default_factory=list)
    energy_duty: list[np.ndarray] = field(default_factory=list)
    energy_supply: list[float] = field(default_factory=list)
    energy_mode: list[int] = field(default_factory=list)
    energy_valid: list[bool] = field(default_factory=list)


def _read_streams(bag: BagReader, streams: _Streams) -> None:
    present = set(bag.topic_names())
    if ROOM_STATES not in present:
        raise BagError(f"{bag.path}: no {ROOM_STATES} topic; the bag has {sorted(present)}")
    wanted = [
        t for t in (ROOM_STATES, ROOM_ENERGY, WEATHER_OBSERVATION, WEATHER_FORECAST) if t in present
    ]
    for topic, _, msg in bag.decoded(wanted):
        if topic == ROOM_STATES:
            streams.state_ns.append(_stamp_ns(msg.header.stamp))
            streams.state_period_s.append(float(msg.period_s))
            streams.state_rooms.append(list(msg.room_names))
            streams.state_temperature.append(np.asarray(msg.temperature_c, dtype=float))
        elif topic == WEATHER_OBSERVATION:
            streams.weather_ns.append(_stamp_ns(msg.header.stamp))
            streams.weather_ambient.append(float(msg.ambient_temperature_c))
            streams.weather_ghi.append(float(msg.global_horizontal_irradiance_w_m2))
        elif topic == WEATHER_FORECAST:
            ambient = np.asarray(msg.ambient_temperature_c, dtype=float)
            ghi = np.asarray(msg.global_horizontal_irradiance_w_m2, dtype=float)
            if ambient.size == 0 or ghi.size == 0:
                continue
            streams.forecast_start_ns.append(_stamp_ns(msg.start))
            streams.forecast_issue_ns.append(_stamp_ns(msg.header.stamp))
            streams.forecast_ambient.append(float(ambient[0]))
            streams.forecast_ghi.append(float(ghi[0]))
        else:
            streams.energy_start_ns.append(_stamp_ns(msg.period_start))
            streams.energy_rooms.append(list(msg.room_names))
            streams.energy_j.append(np.asarray(msg.energy_j, dtype=float))
            streams.energy_duty.append(np.asarray(msg.valve_duty, dtype=float))
            streams.energy_supply.append(float(msg.supply_temperature_c))
            streams.energy_mode.append(int(msg.mode))
            streams.energy_valid.append(bool(msg.valid))


def _building_from_record(bag: BagReader) -> dict[str, Any] | None:
    record = bag.metadata_record(BUILDING_RECORD)
    if record is None or BUILDING_KEY not in record:
        return None
    try:
        building = json.loads(record[BUILDING_KEY])
    except json.JSONDecodeError as error:
        raise BagError(
            f"{bag.path}: metadata record {BUILDING_RECORD!r} key {BUILDING_KEY!r} is not JSON "
            f"({error})"
        ) from None
    if not isinstance(building, dict):
        raise BagError(f"{bag.path}: building description must be a JSON object")
    return building


def _site(building: Mapping[str, Any], source: str) -> dict[str, Any]:
    try:
        neighbours = {
            str(room): [str(other) for other in others]
            for room, others in dict(building["neighbours"]).items()
        }
        site = {
            key: float(building[key]) for key in ("latitude_deg", "longitude_deg", "altitude_m")
        }
    except KeyError as error:
        raise ValueError(f"building description from {source} lacks key {error}") from None
    except (TypeError, ValueError) as error:
        raise ValueError(f"building description from {source} is malformed: {error}") from None
    if not all(math.isfinite(v) for v in site.values()):
        raise ValueError(f"building description from {source}: site values must be finite")
    return {"neighbours": neighbours, **site}


def _match(keys_ns: np.ndarray, targets_ns: np.ndarray, tolerance_ns: int) -> np.ndarray:
    """Index into sorted ``keys_ns`` of the key nearest each target within tolerance, else -1."""
    if keys_ns.size == 0:
        return np.full(targets_ns.shape, -1, dtype=np.int64)
    right = np.clip(np.searchsorted(keys_ns, targets_ns), 0, keys_ns.size - 1)
    left = np.clip(right - 1, 0, keys_ns.size - 1)
    pick = np.where(
        np.abs(keys_ns[left] - targets_ns) <= np.abs(keys_ns[right] - targets_ns), left, right
    )
    return np.where(np.abs(keys_ns[pick] - targets_ns) <= tolerance_ns, pick, -1)


def _last_per_key(keys_ns: np.ndarray, order_ns: np.ndarray) -> np.ndarray:
    """Indices of entries sorted by key, keeping for equal keys the one latest in ``order_ns``."""
    order = np.lexsort((order_ns, keys_ns))
    sorted_keys = keys_ns[order]
    keep = np.ones(order.size, dtype=bool)
    keep[:-1] = sorted_keys[1:] != sorted_keys[:-1]
    return order[keep]


def _window_means(
    times_ns: np.ndarray, values: np.ndarray, ends_ns: np.ndarray, width_ns: int
) -> np.ndarray:
    """Mean of the finite ``values`` stamped in ``(end - width, end]`` for each end; else NaN."""
    if times_ns.size == 0:
        return np.full(ends_ns.shape, np.nan)
    order = np.argsort(times_ns, kind="stable")
    times_ns, values = times_ns[order], values[order]
    finite = np.isfinite(values)
    sums = np.concatenate([[0.0], np.cumsum(np.where(finite, values, 0.0))])
    counts = np.concatenate([[0], np.cumsum(finite)])
    hi = np.searchsorted(times_ns, ends_ns, side="right")
    lo = np.searchsorted(times_ns, ends_ns - width_ns, side="right")
    n = counts[hi] - counts[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (sums[hi] - sums[lo]) / np.maximum(n, 1), np.nan)


def _by_room(
    rooms_per_message: Sequence[list[str]],
    values_per_message: Sequence[np.ndarray],
    room_names: list[str],
    what: str,
) -> np.ndarray:
    """Stack per-message arrays into (messages, rooms), reordering each message by name."""
    out = np.full((len(values_per_message), len(room_names)), np.nan)
    column = {room: i for i, room in enumerate(room_names)}
    for row, (rooms, values) in enumerate(zip(rooms_per_message, values_per_message, strict=True)):
        if len(rooms) != values.shape[0]:
            raise ValueError(
                f"{what} message {row}: {values.shape[0]} values for {len(rooms)} room names"
            )
        for room, value in zip(rooms, values, strict=True):
            if room in column:
                out[row, column[room]] = value
    return out


def _bag_folders(
    folder_or_folders: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
) -> list[Path]:
    if isinstance(folder_or_folders, (str, os.PathLike)):
        folders = [Path(folder_or_folders)]
    else:
        folders = [Path(f) for f in folder_or_folders]
    if not folders:
        raise ValueError("no bag given")
    return folders


def _read_bags(
    folders: Sequence[Path], with_buildings: bool
) -> tuple[_Streams, list[tuple[Path, dict[str, Any]]]]:
    """Read the messages of the bags in time order, and the building each bag describes.

    Returns
    -------
    streams : _Streams
        The messages of all bags, the earliest bag first.
    buildings : list of (path, site)
        The bags' ``buildmpc`` records, checked by :func:`_site`; empty unless
        ``with_buildings``.
    """
    streams = _Streams()
    buildings: list[tuple[Path, dict[str, Any]]] = []
    readers = []
    try:
        for folder in folders:
            readers.append(BagReader(folder))
        readers.sort(key=lambda r: (r.start_ns is None, r.start_ns or 0))
        for bag in readers:
            _read_streams(bag, streams)
            if with_buildings:
                found = _building_from_record(bag)
                if found is not None:
                    buildings.append((bag.path, _site(found, str(bag.path))))
    finally:
        for bag in readers:
            bag.close()
    return streams, buildings


def _chosen_site(
    building: Mapping[str, Any] | None,
    buildings: Sequence[tuple[Path, dict[str, Any]]],
    folders: Sequence[Path],
) -> dict[str, Any]:
    """The site of the data set: the ``building`` argument, else the one all bags agree on."""
    if building is not None:
        return _site(building, "the building argument")
    if not buildings:
        raise ValueError(
            f"no building description: the bag(s) {[str(f) for f in folders]} have no MCAP "
            f"metadata record {BUILDING_RECORD!r} with key {BUILDING_KEY!r}; pass building="
        )
    site = buildings[0][1]
    for path, other in buildings[1:]:
        if other != site:
            raise ValueError(f"bags describe different buildings: {buildings[0][0]} and {path}")
    return site


def _room_names(streams: _Streams, folders: Sequence[Path]) -> list[str]:
    """The rooms of the first ``/rooms/state`` message; later ones may list fewer, not others."""
    if not streams.state_ns:
        raise ValueError(f"no {ROOM_STATES} message in {[str(f) for f in folders]}")
    room_names = list(streams.state_rooms[0])
    for rooms in streams.state_rooms:
        extra = sorted(set(rooms) - set(room_names))
        if extra:
            raise ValueError(f"the room set changes within the data: {extra} not in {room_names}")
    return room_names


def _control_step_s(streams: _Streams, step_s: float | None) -> float:
    """The control step Δt, s: ``step_s`` if given, else the one ``period_s`` of the states."""
    if step_s is None:
        periods = np.asarray([p for p in streams.state_period_s if p > 0])
        if periods.size == 0:
            raise ValueError(f"{ROOM_STATES} messages give no period_s; pass step_s")
        step_s = float(np.median(periods))
        if not np.allclose(periods, step_s, rtol=1e-6):
            raise ValueError(
                f"{ROOM_STATES} period_s varies ({periods.min()} .. {periods.max()} s); "
                "bags of different control steps cannot be combined"
            )
    if not (isinstance(step_s, (int, float)) and math.isfinite(step_s) and step_s > 0):
        raise ValueError(f"step_s must be a positive number of seconds, got {step_s!r}")
    return float(step_s)


def _state_rows(streams: _Streams, tolerance_ns: int) -> np.ndarray:
    """Indices of the ``/rooms/state`` messages that are rows: sorted by stamp, and for an
    instant repeated within the tolerance the first message."""
    state_ns = np.asarray(streams.state_ns, dtype=np.int64)
    order = np.argsort(state_ns, kind="stable")
    keep = np.ones(order.size, dtype=bool)
    keep[1:] = np.diff(state_ns[order]) > tolerance_ns
    return order[keep]


def _weather_columns(
    streams: _Streams, t_ns: np.ndarray, step_ns: int, tolerance_ns: int
) -> tuple[np.ndarray, np.ndarray]:
    """Ambient temperature, °C, and GHI, W/m², of each row (see the module docstring).

    Returns
    -------
    ambient_c, ghi_w_m2 : ndarray, shape (K,)
        The mean observation of the step ending at the row, else the forecast for that step.
    """
    weather_ns = np.asarray(streams.weather_ns, dtype=np.int64)
    ambient = _window_means(weather_ns, np.asarray(streams.weather_ambient), t_ns, step_ns)
    ghi = _window_means(weather_ns, np.asarray(streams.weather_ghi), t_ns, step_ns)
    if streams.forecast_start_ns:
        starts = np.asarray(streams.forecast_start_ns, dtype=np.int64)
        latest = _last_per_key(starts, np.asarray(streams.forecast_issue_ns, dtype=np.int64))
        hit = _match(starts[latest], t_ns - step_ns, tolerance_ns)
        found = hit >= 0
        chosen = latest[np.where(found, hit, 0)]
        forecast_ambient = np.where(found, np.asarray(streams.forecast_ambient)[chosen], np.nan)
        forecast_ghi = np.where(found, np.asarray(streams.forecast_ghi)[chosen], np.nan)
        ambient = np.where(np.isnan(ambient), forecast_ambient, ambient)
        ghi = np.where(np.isnan(ghi), forecast_ghi, ghi)
    return ambient, ghi


def _energy_columns(
    streams: _Streams, t_ns: np.ndarray, room_names: list[str], tolerance_ns: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ``/rooms/energy`` message of the step starting at each row, as columns.

    Returns
    -------
    energy_j, duty : ndarray, shape (K, R)
        NaN where no message or an invalid one covers the step.
    supply_c : ndarray, shape (K,)
        NaN likewise.
    mode : ndarray of int, shape (K,)
        ``MODE_OFF`` where no message covers the step.
    """
    count = t_ns.size
    energy = np.full((count, len(room_names)), np.nan)
    duty = np.full((count, len(room_names)), np.nan)
    supply = np.full(count, np.nan)
    mode = np.full(count, MODE_OFF, dtype=np.int64)
    if not streams.energy_start_ns:
        return energy, duty, supply, mode
    starts = np.asarray(streams.energy_start_ns, dtype=np.int64)
    # A repeated period keeps its last message (a corrected estimate replaces the first).
    latest = _last_per_key(starts, np.arange(starts.size))
    hit = _match(starts[latest], t_ns, tolerance_ns)
    found = np.flatnonzero(hit >= 0)
    chosen = latest[hit[found]]
    rooms = [streams.energy_rooms[i] for i in chosen]
    energy_all = _by_room(rooms, [streams.energy_j[i] for i in chosen], room_names, ROOM_ENERGY)
    duty_all = _by_room(rooms, [streams.energy_duty[i] for i in chosen], room_names, ROOM_ENERGY)
    valid = np.asarray(streams.energy_valid, dtype=bool)[chosen]
    energy[found] = np.where(valid[:, None], energy_all, np.nan)
    duty[found] = np.where(valid[:, None], duty_all, np.nan)
    supply[found] = np.where(valid, np.asarray(streams.energy_supply)[chosen], np.nan)
    mode[found] = np.asarray(streams.energy_mode, dtype=np.int64)[chosen]
    return energy, duty, supply, mode


def dataset_from_bag(
    folder_or_folders: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    *,
    step_s: float | None = None,
    building: Mapping[str, Any] | None = None,
    match_tolerance_s: float = 1.0,
) -> Dataset:
    """Build the aligned training set from one bag or several (concatenated in time order).

    Parameters
    ----------
    folder_or_folders : path or list of paths
        Bag folders (or ``.mcap`` files).
    step_s : float, optional
        Control step Δt, s; by default the ``period_s`` of the ``/rooms/state`` messages.
    building : dict, optional
        ``{"neighbours": {...}, "latitude_deg": ..., "longitude_deg": ..., "altitude_m": ...}``;
        overrides the bags' ``buildmpc`` metadata record.
    match_tolerance_s : float
        Largest difference, s, between instants that count as equal.

    Returns
    -------
    Dataset
        K rows (the ``/rooms/state`` instants, sorted; a repeated instant keeps its first
        message), rooms in the order of the first ``/rooms/state`` message.

    Raises
    ------
    BagError
        If a bag cannot be read or has no ``/rooms/state``.
    ValueError
        If the building description is missing or malformed, the room set changes, the step
        is inconsistent, or the bags hold no control step.
    """
    folders = _bag_folders(folder_or_folders)
    if not match_tolerance_s >= 0:
        raise ValueError(f"match_tolerance_s must be >= 0, got {match_tolerance_s}")
    streams, buildings = _read_bags(folders, with_buildings=building is None)
    site = _chosen_site(building, buildings, folders)
    room_names = _room_names(streams, folders)
    step_s = _control_step_s(streams, step_s)
    step_ns = round(step_s * _NS)
    tolerance_ns = round(match_tolerance_s * _NS)

    rows = _state_rows(streams, tolerance_ns)
    t_ns = np.asarray(streams.state_ns, dtype=np.int64)[rows]
    temperature = _by_room(
        [streams.state_rooms[i] for i in rows],
        [streams.state_temperature[i] for i in rows],
        room_names,
        ROOM_STATES,
    )
    ambient, ghi = _weather_columns(streams, t_ns, step_ns, tolerance_ns)
    energy, duty, supply, mode = _energy_columns(streams, t_ns, room_names, tolerance_ns)
    return Dataset(
        room_names=room_names,
        step_s=step_s,
        time_s=t_ns / _NS,
        temperature_c=temperature,
        ambient_c=ambient,
        ghi_w_m2=ghi,
        energy_j=energy,
        duty=duty,
        supply_c=supply,
        mode=mode,
        **site,
    )


# -- dataset files ------------------------------------------------------------------------------


def _columns(room_names: Sequence[str]) -> list[str]:
    columns = ["time_s", "ambient_c", "ghi_w_m2", "supply_c", "mode"]
    for name in ("temperature_c", "energy_j", "duty"):
        columns.extend(f"{name}[{room}]" for room in room_names)
    return columns


def save_dataset_csv(dataset: Dataset, path: str | os.PathLike[str]) -> Path:
    """Write ``dataset`` to a CSV file with a JSON header line (see the module docstring)."""
    out = Path(path)
    header = {
        "format_version": DATASET_FORMAT_VERSION,
        "room_names": list(dataset.room_names),
        "step_s": float(dataset.step_s),
        "neighbours": {k: list(v) for k, v in dataset.neighbours.items()},
        "latitude_deg": float(dataset.latitude_deg),
        "longitude_deg": float(dataset.longitude_deg),
        "altitude_m": float(dataset.altitude_m),
    }
    with out.open("w", newline="", encoding="utf-8") as handle:
        handle.write(DATASET_MAGIC + json.dumps(header) + "\n")
        writer = csv.writer(handle)
        writer.writerow(_columns(dataset.room_names))
        for k in range(len(dataset)):
            row = [
                repr(float(dataset.time_s[k])),
                repr(float(dataset.ambient_c[k])),
                repr(float(dataset.ghi_w_m2[k])),
                repr(float(dataset.supply_c[k])),
                str(int(dataset.mode[k])),
            ]
            for array in (dataset.temperature_c, dataset.energy_j, dataset.duty):
                row.extend(repr(float(v)) for v in array[k])
            writer.writerow(row)
    return out


def load_dataset_csv(path: str | os.PathLike[str]) -> Dataset:
    """Read a data set written by :func:`save_dataset_csv`.

    Raises
    ------
    ValueError
        If the file is not such a data set, or its columns or values are malformed.
    """
    source = Path(path)
    if not source.is_file():
        raise ValueError(f"dataset file not found: {source}")
    with source.open(newline="", encoding="utf-8") as handle:
        first = handle.readline()
        if not first.startswith(DATASET_MAGIC):
            raise ValueError(
                f"{source}: not a buildmpc dataset file (no {DATASET_MAGIC.strip()!r} line)"
            )
        try:
            header = json.loads(first[len(DATASET_MAGIC) :])
        except json.JSONDecodeError as error:
            raise ValueError(f"{source}: header line is not JSON ({error})") from None
        if header.get("format_version") != DATASET_FORMAT_VERSION:
            raise ValueError(
                f"{source}: dataset format version {header.get('format_version')!r} is not "
                f"{DATASET_FORMAT_VERSION}"
            )
        try:
            room_names = [str(r) for r in header["room_names"]]
            step_s = float(header["step_s"])
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{source}: header lacks room_names/step_s ({error})") from None
        reader = csv.reader(handle)
        try:
            columns = next(reader)
        except StopIteration:
            raise ValueError(f"{source}: no column header line") from None
        expected = _columns(room_names)
        if columns != expected:
            raise ValueError(f"{source}: columns {columns} differ from the expected {expected}")
        try:
            values = np.asarray([[float(v) for v in row] for row in reader], dtype=float)
        except ValueError as error:
            raise ValueError(f"{source}: non-numeric value ({error})") from None
    values = values.reshape(-1, len(expected))
    rooms = len(room_names)
    mode = values[:, 4]
    if not np.all(np.isfinite(mode)) or not np.all(mode == np.round(mode)):
        raise ValueError(f"{source}: mode must be integers")
    site = _site(
        {
            "neighbours": header.get("neighbours", {}),
            **{k: header.get(k) for k in ("latitude_deg", "longitude_deg", "altitude_m")},
        },
        str(source),
    )
    return Dataset(
        room_names=room_names,
        step_s=step_s,
        time_s=values[:, 0],
        ambient_c=values[:, 1],
        ghi_w_m2=values[:, 2],
        supply_c=values[:, 3],
        mode=mode.astype(np.int64),
        temperature_c=values[:, 5 : 5 + rooms],
        energy_j=values[:, 5 + rooms : 5 + 2 * rooms],
        duty=values[:, 5 + 2 * rooms : 5 + 3 * rooms],
        **site,
    )
